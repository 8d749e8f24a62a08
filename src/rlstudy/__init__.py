"""rlstudy: train, compare and analyse deep reinforcement-learning agents.

The public API: ``create``, ``load``, ``evaluate``, ``plot`` and ``__version__``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rlstudy.agent import Agent, __version__, create, load
from rlstudy.analysis.plots import plot


def evaluate(
    run_dir: str | Path, episodes: int = 10, deterministic: bool = True, seed: int | None = None
) -> dict[str, Any]:
    """Load a run's newest checkpoint and evaluate it (raw scores)."""
    agent = load(run_dir)
    try:
        return agent.evaluate(episodes, deterministic, seed)
    finally:
        agent.close()


__all__ = ["Agent", "__version__", "create", "evaluate", "load", "plot"]
