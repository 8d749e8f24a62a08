"""Run directories: RUN_DIR/{config.yaml, episodes.csv, updates.csv, evals.csv, tb/, checkpoints/,
eval/, videos/, plots/}."""

from __future__ import annotations

import re
import shutil
import time
from pathlib import Path

from rlstudy.errors import RLStudyError

SUBDIRS = ("checkpoints", "eval", "videos", "plots")


def default_run_dir(algo: str, env_id: str, seed: int, root: Path = Path("runs")) -> Path:
    slug = re.sub(r"[^A-Za-z0-9_.-]+", "-", env_id).strip("-")
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = root / f"{algo}-{slug}-s{seed}-{stamp}"
    path, k = base, 1
    while path.exists():
        k += 1
        path = base.with_name(f"{base.name}-{k}")
    return path


def prepare_run_dir(path: Path, overwrite: bool = False) -> Path:
    """Create a fresh run directory; refuse to write into a used one unless ``overwrite``."""
    if path.exists() and any(path.iterdir()):
        if not overwrite:
            raise RLStudyError(
                f"run directory {path} already holds a run; pass --overwrite to replace it "
                "or choose another --run-dir"
            )
        shutil.rmtree(path)
    path.mkdir(parents=True, exist_ok=True)
    for sub in SUBDIRS:
        (path / sub).mkdir(exist_ok=True)
    return path
