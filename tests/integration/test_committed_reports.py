"""Committed study reports can be regenerated: each study under docs/studies/ that ships its small
per-cell data (cells.json, config, status, CSV logs, evaluation JSON; ``study/export.py``) gives, run
through ``rlstudy report`` again, the very numbers of its committed report.json."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import pytest

from rlstudy.study.export import export_study
from rlstudy.study.report import write_report

pytest.importorskip("rliable", reason="the report needs rliable")

ROOT = Path(__file__).resolve().parents[2]
COMMITTED = sorted(d for d in (ROOT / "docs" / "studies").iterdir() if (d / "cells.json").is_file())
QUICK = "algorithms_walkers_cartpole"
"""The one regenerated in CI (the smallest); the others run with ``-m slow``."""


def same(a: Any, b: Any, where: str = "") -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        assert sorted(a) == sorted(b), where
        for k in a:
            same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list) and isinstance(b, list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            same(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and isinstance(b, float) and not (math.isnan(a) and math.isnan(b)):
        assert a == pytest.approx(b, rel=1e-9, abs=1e-12), where
    else:
        assert a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)), where


def regenerate(folder: Path, tmp_path: Path) -> None:
    data = tmp_path / folder.name
    export_study(folder, data)  # only the exported files: the report must need nothing else
    write_report(data, tmp_path / "report")
    same(
        json.loads((tmp_path / "report" / "report.json").read_text()),
        json.loads((folder / "report.json").read_text()),
    )


def test_a_committed_study_ships_its_data() -> None:
    assert QUICK in [d.name for d in COMMITTED], "docs/studies/algorithms_walkers_cartpole lost its cell data"


@pytest.mark.parametrize(
    "folder",
    [pytest.param(d, marks=[] if d.name == QUICK else [pytest.mark.slow], id=d.name) for d in COMMITTED],
)
def test_committed_report_regenerates_number_for_number(folder: Path, tmp_path: Path) -> None:
    regenerate(folder, tmp_path)


def test_export_copies_what_the_report_reads_and_no_checkpoint(tmp_path: Path) -> None:
    folder = ROOT / "docs" / "studies" / QUICK
    out = tmp_path / "copy"
    written = export_study(folder, out)
    assert (out / "cells.json").is_file() and (out / "study.yaml").is_file()
    cells = json.loads((out / "cells.json").read_text())["cells"]
    for c in cells:
        assert (out / c["id"] / "status.json").is_file() and (out / c["id"] / "episodes.csv").is_file()
    assert not [p for p in written if "checkpoints" in p.parts or p.suffix in (".pt", ".mp4")]
    shutil.rmtree(out)
    # a study in several sittings commits its finished cells only
    unfinished = tmp_path / "partial"
    shutil.copytree(folder, unfinished)
    first = json.loads((unfinished / "cells.json").read_text())["cells"][0]["id"]
    status = json.loads((unfinished / first / "status.json").read_text())
    (unfinished / first / "status.json").write_text(json.dumps({**status, "state": "running"}))
    export_study(unfinished, out, done_only=True)
    assert not (out / first).exists() and len(list(out.glob("*/*/s*"))) == len(cells) - 1
