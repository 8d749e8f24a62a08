"""Checkpoints as plain data: ``state.pt`` (tensors and plain containers, read back with
``torch.load(weights_only=True)``, which refuses to run code) and ``meta.json``.

A checkpoint is written into a temporary folder, fsynced, renamed into place, and only then does the
``latest`` pointer move (itself written to a temp file and renamed). A folder without ``meta.json``
or whose state fails to load is incomplete and never chosen; the newest complete one wins.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import warnings
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import torch

from rlstudy.errors import RLStudyError

FORMAT_VERSION = 1
STATE_FILE = "state.pt"
META_FILE = "meta.json"


class CheckpointWriteError(RLStudyError):
    """A checkpoint could not be written (disk full, folder not writable); the previous one is intact."""


def encode(x: Any) -> Any:
    """Plain data that ``torch.load(weights_only=True)`` reads back: numpy arrays, bytes, tuples and
    deques become tagged tensors and lists. ``decode`` inverts it."""
    if isinstance(x, np.ndarray):
        return {"__ndarray__": torch.from_numpy(np.array(x, order="C"))}  # a copy; 0-d stays 0-d
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, bytes | bytearray):
        return {"__bytes__": torch.frombuffer(bytearray(x), dtype=torch.uint8).clone()}
    if isinstance(x, dict):
        return {k: encode(v) for k, v in x.items()}
    if isinstance(x, tuple):
        return {"__tuple__": [encode(v) for v in x]}
    if isinstance(x, deque):
        return {"__deque__": [encode(v) for v in x], "maxlen": x.maxlen}
    if isinstance(x, list):
        return [encode(v) for v in x]
    return x


def decode(x: Any) -> Any:
    if isinstance(x, dict):
        if "__ndarray__" in x:
            return x["__ndarray__"].numpy().copy()
        if "__bytes__" in x:
            return bytes(x["__bytes__"].numpy().tobytes())
        if "__tuple__" in x:
            return tuple(decode(v) for v in x["__tuple__"])
        if "__deque__" in x:
            return deque((decode(v) for v in x["__deque__"]), maxlen=x["maxlen"])
        return {k: decode(v) for k, v in x.items()}
    if isinstance(x, list):
        return [decode(v) for v in x]
    return x


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_file(path: Path, data: bytes) -> None:
    with path.open("wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def save_checkpoint(
    folder: Path,
    tag: str,
    state: dict[str, Any],
    meta: dict[str, Any],
    arrays: dict[str, np.ndarray] | None = None,
) -> Path:
    """Write checkpoint ``folder/tag`` atomically and point ``folder/latest`` at it.

    ``arrays`` (e.g. the replay buffer) go to ``<name>.npy`` files beside ``state.pt``. On any write
    error the temporary folder is removed, the previous checkpoints and ``latest`` stay as they were,
    and CheckpointWriteError says what happened.
    """
    tmp = folder / f".tmp-{tag}-{os.getpid()}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir()
        torch.save(state, tmp / STATE_FILE)
        with (tmp / STATE_FILE).open("rb+") as f:
            os.fsync(f.fileno())
        for name, arr in (arrays or {}).items():
            with (tmp / f"{name}.npy").open("wb") as f:
                np.save(f, arr, allow_pickle=False)
                f.flush()
                os.fsync(f.fileno())
        _write_file(
            tmp / META_FILE, json.dumps({"format_version": FORMAT_VERSION, **meta}, indent=2).encode()
        )
        _fsync_dir(tmp)
        final = folder / tag
        if final.exists():
            old = folder / f".old-{tag}-{os.getpid()}"
            final.rename(old)
            tmp.rename(final)
            shutil.rmtree(old)
        else:
            tmp.rename(final)
        _fsync_dir(folder)
        pointer = folder / f".latest-{os.getpid()}"
        _write_file(pointer, tag.encode())
        os.replace(pointer, folder / "latest")
        _fsync_dir(folder)
    except OSError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        reason = "disk full" if e.errno == errno.ENOSPC else (e.strerror or str(e))
        raise CheckpointWriteError(
            f"could not write checkpoint {tag} in {folder} ({reason}); training stopped, the previous "
            "checkpoint is intact: free space or fix permissions, then run `rlstudy resume`"
        ) from None
    return final


def load_arrays(path: Path) -> dict[str, np.ndarray]:
    """The ``.npy`` files of a checkpoint, read without pickle."""
    return {p.stem: np.load(p, allow_pickle=False) for p in sorted(path.glob("*.npy"))}


def read_meta(path: Path) -> dict[str, Any]:
    try:
        meta = json.loads((path / META_FILE).read_text())
    except (OSError, ValueError) as e:
        raise RLStudyError(f"checkpoint {path} is incomplete or corrupt ({e.__class__.__name__})") from None
    if meta.get("format_version") != FORMAT_VERSION:
        raise RLStudyError(
            f"checkpoint {path} has format version {meta.get('format_version')}, this rlstudy reads {FORMAT_VERSION}"
        )
    return meta


def load_checkpoint(
    path: Path, map_location: str | torch.device = "cpu"
) -> tuple[dict[str, Any], dict[str, Any]]:
    """(state, meta) of one checkpoint folder. Never unpickles code: weights_only=True."""
    meta = read_meta(path)
    try:
        state = torch.load(path / STATE_FILE, map_location=map_location, weights_only=True)
    except Exception as e:  # truncated file, garbage, or a payload weights_only refuses
        raise RLStudyError(f"checkpoint {path} cannot be loaded safely ({e.__class__.__name__})") from None
    return state, meta


def _step_of(path: Path) -> int:
    try:
        return int(json.loads((path / META_FILE).read_text()).get("global_step", -1))
    except (OSError, ValueError):
        return -1


def complete_checkpoints(folder: Path) -> list[Path]:
    """Checkpoint folders with a readable meta.json, newest (highest global step) first."""
    if not folder.is_dir():
        return []
    found = [p for p in folder.iterdir() if p.is_dir() and not p.name.startswith(".") and _step_of(p) >= 0]
    return sorted(found, key=lambda p: (_step_of(p), p.stat().st_mtime), reverse=True)


def find_checkpoint(run_dir: Path) -> Path:
    """The checkpoint ``latest`` points at, or the newest complete one (with a warning) if that is broken."""
    return _ordered_candidates(run_dir)[0]


def _ordered_candidates(run_dir: Path) -> list[Path]:
    folder = run_dir / "checkpoints"
    pointer = folder / "latest"
    candidates = complete_checkpoints(folder)
    if not candidates:
        raise RLStudyError(f"no complete checkpoint in {folder}; train the run first (rlstudy train)")
    if pointer.exists():
        target = folder / pointer.read_text().strip()
        if target in candidates:
            return [target] + [c for c in candidates if c != target]
        warnings.warn(f"latest checkpoint is missing or incomplete; using {candidates[0].name}", stacklevel=3)
    return candidates


def load_newest(
    run_dir: Path, map_location: str | torch.device = "cpu"
) -> tuple[Path, dict[str, Any], dict[str, Any]]:
    """(path, state, meta) of the newest checkpoint that loads; broken ones are skipped with a warning."""
    errors = []
    for path in _ordered_candidates(run_dir):
        try:
            state, meta = load_checkpoint(path, map_location)
        except RLStudyError as e:
            errors.append(str(e))
            warnings.warn(f"{e}; falling back to an older checkpoint", stacklevel=2)
            continue
        return path, state, meta
    raise RLStudyError(f"no checkpoint of {run_dir} loads: {'; '.join(errors)}")


def prune(folder: Path, keep: int, protect: tuple[str, ...] = ("final", "best")) -> None:
    """Keep the newest ``keep`` periodic checkpoints (``step_*``) besides the protected ones."""
    periodic = [
        p for p in complete_checkpoints(folder) if p.name.startswith("step_") and p.name not in protect
    ]
    for old in periodic[keep:]:
        shutil.rmtree(old, ignore_errors=True)
