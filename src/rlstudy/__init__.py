"""rlstudy: train, compare and analyse deep reinforcement-learning agents.

The public API: ``create``, ``load``, ``evaluate``, ``plot`` and ``__version__``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rlstudy.agent import Agent, __version__, create, load
from rlstudy.analysis.plots import plot


def evaluate(
    run_dir: str | Path,
    episodes: int = 10,
    deterministic: bool = True,
    seed: int | None = None,
    save: bool = False,
    progress: bool = False,
) -> dict[str, Any]:
    """Load a run's newest checkpoint (or the checkpoint folder given) and evaluate it on raw scores;
    ``save`` writes RUN_DIR/eval/eval_step<N>.json and .csv, as ``rlstudy evaluate`` does."""
    agent = load(run_dir)
    try:
        return agent.evaluate(episodes, deterministic, seed, save=save, progress=progress)
    finally:
        agent.close()


__all__ = ["Agent", "__version__", "create", "evaluate", "load", "plot"]
