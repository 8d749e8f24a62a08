"""The progress bar: steps done, steps/s and the recent mean return (rich, on stderr)."""

from __future__ import annotations

import time
from types import TracebackType

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn, TimeRemainingColumn


class ProgressDisplay:
    def __init__(self, total: int, start: int, enabled: bool = True, refresh_s: float = 0.25) -> None:
        self.enabled = enabled
        self.total = total
        self.start = start
        self.refresh_s = refresh_s
        self._last = 0.0
        self._t0 = time.perf_counter()
        self._progress: Progress | None = None
        self._task: TaskID | None = None

    def __enter__(self) -> ProgressDisplay:
        if self.enabled:
            self._progress = Progress(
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

    def show(self, step: int, recent_return: float | None, force: bool = False) -> None:
        if self._progress is None or self._task is None:
            return
        now = time.perf_counter()
        if not force and now - self._last < self.refresh_s:
            return
        self._last = now
        sps = (step - self.start) / max(now - self._t0, 1e-9)
        ret = "-" if recent_return is None else f"{recent_return:.1f}"
        self._progress.update(self._task, completed=min(step, self.total), sps=f"{sps:,.0f}", ret=ret)

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._progress is not None:
            self._progress.stop()
