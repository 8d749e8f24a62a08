"""The smoke study on the Ray backend against a real local Ray instance: a Ray worker killed mid-cell,
and the cell finishing through its retry, equal bit for bit to the same cell run uninterrupted."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rlstudy.io.logging import read_csv
from rlstudy.study.runner import read_status, run_cell, write_study_files
from rlstudy.study.spec import load_study

pytest.importorskip("ray", reason="the Ray backend needs Ray: pip install -c constraints.txt -e '.[ray]'")

SMOKE = Path(__file__).resolve().parents[2] / "studies" / "smoke.yaml"


def computed(run_dir: Path) -> dict[str, object]:
    """Everything a cell computed, less wall-clock columns."""

    def rows(name: str) -> list[dict[str, str]]:
        return [
            {k: v for k, v in r.items() if k not in ("wall_time_s", "sps")} for r in read_csv(run_dir / name)
        ]

    final = json.loads((run_dir / read_status(run_dir)["final_eval"]["path"]).read_text())
    return {
        "updates": rows("updates.csv"),
        "episodes": rows("episodes.csv"),
        "final": {k: final[k] for k in ("returns", "lengths", "action_counts", "global_step")},
    }


def test_ray_backend_retries_a_killed_worker(tmp_path) -> None:
    out = tmp_path / "ray"
    cmd = [sys.executable, "-m", "rlstudy", "study", str(SMOKE), "--out", str(out), "--backend", "ray"]
    proc = subprocess.Popen(
        [*cmd, "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    killed = None
    deadline = time.time() + 300  # Ray starts slowly on a loaded 2-core machine
    while killed is None and time.time() < deadline and proc.poll() is None:
        for c in (
            json.loads((out / "cells.json").read_text())["cells"] if (out / "cells.json").exists() else []
        ):
            d = out / c["id"]
            status = read_status(d)
            ckpts = list((d / "checkpoints").glob("step_*")) if (d / "checkpoints").exists() else []
            if status.get("state") == "running" and ckpts and not (d / "checkpoints" / "final").exists():
                os.kill(int(status["pid"]), signal.SIGKILL)  # the Ray worker process dies mid-cell
                killed = c
                break
        time.sleep(0.02)
    assert killed is not None, "no cell was caught mid-run"
    _, err = proc.communicate(timeout=600)  # generous: a loaded 2-core machine starts Ray slowly
    assert proc.returncode == 0, err
    assert f"{killed['id']} failed (the worker was lost); retry 1 of 2" in err
    status = read_status(out / killed["id"])
    assert status["state"] == "done" and status["attempt"] == 2 and status["steps"] == 2048
    for c in json.loads((out / "cells.json").read_text())["cells"]:
        assert read_status(out / c["id"])["state"] == "done"
    # the same cell, uninterrupted, in this process
    ref = tmp_path / "ref"
    study = load_study(SMOKE)
    write_study_files(study, ref, 1.0)
    cell = study.find(killed["id"])
    assert run_cell(cell.as_dict(), str(ref), study.base, study.spec.eval.model_dump(), 1) == 0
    a, b = computed(ref / cell.id), computed(out / cell.id)
    assert a["updates"] and a == b
