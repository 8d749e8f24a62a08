"""rlstudy: train, compare and analyse deep reinforcement-learning agents.

The public API: ``create``, ``load``, ``evaluate``, ``plot``, ``run_study``, ``report``, ``tune`` and
``__version__``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rlstudy.agent import Agent, __version__, create, load
from rlstudy.analysis.plots import plot
from rlstudy.study.report import write_report
from rlstudy.study.runner import run_study as _run_study
from rlstudy.tuning.search import run_tune as _run_tune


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


def run_study(study_file: str | Path | dict[str, Any], **kwargs: Any) -> dict[str, Any]:
    """Train every cell of a study file that is not done yet (``rlstudy study``); keyword arguments:
    out, backend ("local" or "ray"), workers, ray_address, scale, dry_run, retries, log, rerun_changed,
    grow, gpus_per_cell, only, cells_per_worker."""
    return _run_study(study_file, **kwargs)


def report(study_dir: str | Path, out: str | Path | None = None) -> list[Path]:
    """Write report.md (PNGs beside it) and a self-contained report.html for a study folder
    (default into STUDY_DIR/report/); returns the paths written."""
    return write_report(study_dir, out)


def tune(tune_file: str | Path | dict[str, Any], **kwargs: Any) -> dict[str, Any]:
    """Search a tune file's space with Optuna (``rlstudy tune``), resuming what a killed search left;
    then write the best config, re-evaluate it on held-out seeds and write the report. Keyword
    arguments: out, trials, workers, backend ("local" or "ray"), timeout (seconds after which no new
    trial starts), ray_address, storage (an Optuna storage URL), dry_run, retries, log. Returns
    ``{"out", "target", "finished", "trials": {state: count}, "best", "holdout", "interrupted",
    "timed_out"}``."""
    return _run_tune(tune_file, **kwargs)


__all__ = ["Agent", "__version__", "create", "evaluate", "load", "plot", "report", "run_study", "tune"]
