"""How far a run is: its counters (``Progress``) and the progress bar that shows them (rich, on stderr)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, TaskID, TextColumn, TimeRemainingColumn
from rich.progress import Progress as RichProgress


@dataclass
class Progress:
    """The run's counters, in one object (ARCHITECTURE.md, Where state lives): the Agent builds it,
    holds it and checkpoints it; the Trainer is handed it and is the only one to advance it while it
    runs; everything else reads it. The learner hears the step and episode counts from the trainer
    through ``Algorithm.set_progress``, once per vector step.

    ``evals_done`` / ``checkpoints_done`` / ``episode_checkpoints_done`` count the ``eval_every`` /
    ``checkpoint.every_steps`` / ``checkpoint.every_episodes`` boundaries passed; ``train_seconds``
    is the training time so far (evaluation excluded), which the trainer banks before each checkpoint
    it writes and when it returns; ``best_eval`` the best mean evaluation return so far."""

    global_step: int = 0
    """Environment steps, counted over all envs."""
    episodes: int = 0
    """Finished episodes, over all envs."""
    updates: int = 0
    """Rows of updates.csv: one per rollout (on-policy) or per vector step that trained (off-policy)."""
    evals_done: int = 0
    checkpoints_done: int = 0
    episode_checkpoints_done: int = 0
    train_seconds: float = 0.0
    best_eval: float | None = None

    def state_dict(self) -> dict[str, Any]:
        """A checkpoint's ``counters`` (``train_seconds`` is stored as ``elapsed_s``)."""
        return {
            "global_step": self.global_step,
            "episodes": self.episodes,
            "updates": self.updates,
            "evals_done": self.evals_done,
            "checkpoints_done": self.checkpoints_done,
            "episode_checkpoints_done": self.episode_checkpoints_done,
            "elapsed_s": self.train_seconds,
            "best_eval": self.best_eval,
        }

    def load_state_dict(self, c: dict[str, Any]) -> None:
        self.global_step = int(c["global_step"])
        self.episodes = int(c["episodes"])
        self.updates = int(c["updates"])
        self.evals_done = int(c["evals_done"])
        self.checkpoints_done = int(c["checkpoints_done"])
        self.episode_checkpoints_done = int(c.get("episode_checkpoints_done", 0))
        self.train_seconds = float(c["elapsed_s"])
        self.best_eval = None if c.get("best_eval") is None else float(c["best_eval"])


class ProgressDisplay:
    def __init__(self, total: int, start: int, enabled: bool = True, refresh_s: float = 0.25) -> None:
        self.enabled = enabled
        self.total = total
        self.start = start
        self.refresh_s = refresh_s
        self._last = 0.0
        self._t0 = time.perf_counter()
        self._progress: RichProgress | None = None
        self._task: TaskID | None = None

    def __enter__(self) -> ProgressDisplay:
        if self.enabled:
            self._progress = RichProgress(
                TextColumn("[bold]train"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[sps]} steps/s"),
                TextColumn("return {task.fields[ret]}"),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=False,
            )
            self._progress.start()
            self._task = self._progress.add_task(
                "train", total=self.total, completed=self.start, sps="-", ret="-"
            )
        return self

    def show(self, step: int, recent_return: Callable[[], float | None], force: bool = False) -> None:
        """Redraw at most every ``refresh_s``; ``recent_return`` is called only then (it is called
        once per env step otherwise)."""
        if self._progress is None or self._task is None:
            return
        now = time.perf_counter()
        if not force and now - self._last < self.refresh_s:
            return
        self._last = now
        sps = (step - self.start) / max(now - self._t0, 1e-9)
        mean = recent_return()
        ret = "-" if mean is None else f"{mean:.1f}"
        self._progress.update(self._task, completed=min(step, self.total), sps=f"{sps:,.0f}", ret=ret)

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._progress is not None:
            self._progress.stop()
