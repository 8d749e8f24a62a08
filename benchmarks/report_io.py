"""What every benchmark's JSON carries besides its figures: package versions and the machine, and
the one way results are written (the exit code says whether any run failed)."""

from __future__ import annotations

import json
import os
import platform
import sys
from pathlib import Path
from typing import Any

PACKAGES = ("rlstudy", "stable-baselines3", "tianshou", "torch", "gymnasium", "numpy")


def versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for pkg in PACKAGES:
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def machine() -> dict[str, Any]:
    return {"platform": platform.platform(), "processor": platform.processor(), "cpus": os.cpu_count()}


def write_report(path: Path, report: dict[str, Any], runs: list[dict[str, Any]]) -> int:
    """Write ``report`` as JSON to ``path``; 1 if any run recorded an error, else 0."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2) + "\n")
    print(f"\nwrote {path}", file=sys.stderr)
    return 1 if any("error" in r for r in runs) else 0
