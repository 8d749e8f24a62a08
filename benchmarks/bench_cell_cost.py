"""Where a study's wall time goes: the fixed cost it pays per cell against the time its learners train.

Runs a study file into a fresh folder (or reads a study folder that ran already, ``--read``) and sums
what each finished cell's ``status.json`` records under ``timing`` (the runner writes it):

- ``spawn_s``: from the driver handing the cell over to the cell's code running (a fresh process:
  interpreter start and imports);
- ``setup_s``: making the agent (config, envs, networks; or loading it to resume);
- ``train_s``: the learner's own training seconds (``Agent.train_seconds``: collection, updates, IM);
- ``loop_s - train_s``: what the training loop spends besides: periodic evaluations, checkpoints, logs;
- ``final_eval_s``: the study's final evaluation of the saved checkpoint.

The figure the study-cost target is about is the training share: the sum of ``train_s`` over the
study's wall time times its workers (so time between cells, the driver's start and the report count
against it), and cells per hour.

Usage: python benchmarks/bench_cell_cost.py studies/smoke.yaml [--workers 1] [--only KEY=V ...]
           [--cells-per-worker N] [--out JSON] [--keep DIR]
       python benchmarks/bench_cell_cost.py --read DIR [--wall SECONDS --workers N]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

PARTS = ("spawn_s", "setup_s", "train_s", "loop_other_s", "final_eval_s")


def cell_timings(folder: Path) -> dict[str, dict[str, float]]:
    """{cell id: its timing parts} for the done cells of a study folder."""
    out: dict[str, dict[str, float]] = {}
    for path in sorted(folder.glob("**/status.json")):
        status = json.loads(path.read_text())
        timing = status.get("timing")
        if status.get("state") != "done" or not timing:
            continue
        parts = {k: float(timing.get(k, 0.0)) for k in ("spawn_s", "setup_s", "train_s", "final_eval_s")}
        parts["loop_other_s"] = float(timing.get("loop_s", 0.0)) - parts["train_s"]
        out[str(status.get("id", path.parent.relative_to(folder)))] = parts
    return out


def summary(cells: dict[str, dict[str, float]], wall: float | None, workers: int) -> dict[str, Any]:
    total = {k: sum(c[k] for c in cells.values()) for k in PARTS}
    in_cells = sum(total.values())
    result: dict[str, Any] = {
        "cells": len(cells),
        "seconds": {k: round(v, 2) for k, v in total.items()},
        "per_cell_fixed_s": round((in_cells - total["train_s"]) / max(1, len(cells)), 2),
        "train_share_of_cell_time": round(total["train_s"] / in_cells, 4) if in_cells else None,
    }
    if wall:
        result["wall_s"] = round(wall, 2)
        result["workers"] = workers
        result["train_share_of_wall"] = round(total["train_s"] / (wall * workers), 4)
        result["cells_per_hour"] = round(len(cells) / wall * 3600, 1)
        result["cpu_hours"] = round(wall * workers / 3600, 3)
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("study", nargs="?", help="study file to run")
    ap.add_argument("--read", help="a study folder that ran already")
    ap.add_argument("--wall", type=float, help="with --read: the study's wall seconds")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--only", action="append", default=[], help="passed to rlstudy study --only")
    ap.add_argument("--cells-per-worker", type=int, help="passed to rlstudy study (1: a process per cell)")
    ap.add_argument("--keep", help="run the study into this folder (kept) instead of a temporary one")
    ap.add_argument("--out", help="write the summary here as JSON")
    args = ap.parse_args(argv)
    if args.read:
        folder, wall = Path(args.read), args.wall
    elif args.study:
        folder = Path(args.keep or tempfile.mkdtemp(prefix="cell-cost-")) / "study"
        cmd = [sys.executable, "-m", "rlstudy", "study", args.study, "--out", str(folder)]
        cmd += ["--workers", str(args.workers)] + [f"--only={o}" for o in args.only]
        if args.cells_per_worker:
            cmd += ["--cells-per-worker", str(args.cells_per_worker)]
        t0 = time.time()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        wall = time.time() - t0
    else:
        ap.error("give a study file or --read DIR")
    result = {
        "study": args.study or args.read,
        "cells_per_worker": args.cells_per_worker,
        **summary(cell_timings(folder), wall, args.workers),
    }
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
