"""The run's logs: episodes.csv, updates.csv, evals.csv and TensorBoard events in tb/."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

EPISODE_FIELDS = ["global_step", "episode", "env", "wall_time_s", "return", "length"]
UPDATE_FIELDS = ["global_step", "update", "wall_time_s", "sps"]  # then the algorithm's named terms
EVAL_FIELDS = [
    "global_step",
    "wall_time_s",
    "mean_return",
    "std_return",
    "min_return",
    "max_return",
    "episodes",
]


class CsvLog:
    """Append rows to a CSV. The header is fixed by ``fields`` or by the first row written."""

    def __init__(self, path: Path, fields: list[str] | None = None) -> None:
        self.path = path
        self.fields = fields
        self._file: Any = None
        self._writer: csv.DictWriter | None = None
        if path.exists() and path.stat().st_size > 0:
            with path.open(newline="") as f:
                header = next(csv.reader(f), None)
            if header:
                self.fields = header

    def write(self, row: dict[str, Any]) -> None:
        if self._writer is None:
            fresh = not self.path.exists() or self.path.stat().st_size == 0
            if self.fields is None:
                self.fields = list(row)
            self._file = self.path.open("a", newline="")
            self._writer = csv.DictWriter(self._file, fieldnames=self.fields, extrasaction="ignore")
            if fresh:
                self._writer.writeheader()
        self._writer.writerow({k: _fmt(v) for k, v in row.items()})

    def flush(self) -> None:
        if self._file is not None:
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
            self._writer = None


def _fmt(v: Any) -> Any:
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)
    return v


def read_csv(path: Path) -> list[dict[str, str]]:
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


LOG_FILES = ("episodes.csv", "updates.csv", "evals.csv", "actions.csv")


def truncate_logs(run_dir: Path, step: int) -> None:
    """Drop rows logged after ``step`` (and any half-written last row), so a resumed run neither
    duplicates nor orphans a row. Each file is rewritten to a temp file and renamed."""
    for name in LOG_FILES:
        path = run_dir / name
        if not path.exists():
            continue
        with path.open(newline="") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            rows = []
            for row in reader:
                if header is None or len(row) != len(header):
                    continue
                try:
                    if int(row[0]) <= step:
                        rows.append(row)
                except ValueError:
                    continue
        tmp = path.with_suffix(".csv.tmp")
        with tmp.open("w", newline="") as f:
            w = csv.writer(f)
            if header:
                w.writerow(header)
            w.writerows(rows)
        tmp.replace(path)


class RunLogger:
    """All of a run's logs; TensorBoard is optional (``log.tensorboard``). ``purge_step`` (on resume)
    drops TensorBoard events from that step on."""

    def __init__(
        self,
        run_dir: Path,
        tensorboard: bool,
        purge_step: int | None = None,
        episode_extra: tuple[str, ...] = (),
    ) -> None:
        self.episodes = CsvLog(run_dir / "episodes.csv", EPISODE_FIELDS + list(episode_extra))
        self.updates = CsvLog(run_dir / "updates.csv", None)
        self.evals = CsvLog(run_dir / "evals.csv", EVAL_FIELDS)
        self.actions = CsvLog(run_dir / "actions.csv", None)  # global_step, action_0..: counts per update
        self.tb: Any = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(str(run_dir / "tb"), purge_step=purge_step)

    def episode(self, row: dict[str, Any]) -> None:
        self.episodes.write(row)
        if self.tb is not None:
            self.tb.add_scalar("episode/return", row["return"], row["global_step"])
            self.tb.add_scalar("episode/length", row["length"], row["global_step"])
            if "intrinsic_return" in row:
                self.tb.add_scalar("episode/intrinsic_return", row["intrinsic_return"], row["global_step"])

    def update(self, row: dict[str, Any]) -> None:
        self.updates.write(row)
        if self.tb is not None:
            step = row["global_step"]
            for k, v in row.items():
                if k not in ("global_step", "update", "wall_time_s") and isinstance(v, int | float):
                    self.tb.add_scalar(f"train/{k}", v, step)

    def evaluation(self, row: dict[str, Any]) -> None:
        self.evals.write(row)
        if self.tb is not None:
            self.tb.add_scalar("eval/mean_return", row["mean_return"], row["global_step"])

    def flush(self) -> None:
        for log in (self.episodes, self.updates, self.evals, self.actions):
            log.flush()
        if self.tb is not None:
            self.tb.flush()

    def close(self) -> None:
        for log in (self.episodes, self.updates, self.evals, self.actions):
            log.close()
        if self.tb is not None:
            self.tb.close()
            self.tb = None
