"""Leases: one process at a time owns a study folder (the driver) and each cell (the worker).

A lease is a small JSON file (owner pid, host, the driver's pid, a token, when it was taken) created
atomically: written to a temp file, then hard-linked to its name, which fails when the name exists
(atomic on local file systems and on NFS alike). Its owner touches the file every ``HEARTBEAT_S``
seconds, so another host can tell a live owner (a fresh heartbeat) from a dead one.

A lease found in place is read as one of:

| state | meaning | what a newcomer does |
|---|---|---|
| ``live`` | its owner runs, and so does the driver that started it | refuses (or waits) |
| ``orphan`` | its owner runs but its driver is gone: it is stopping (it dies with its driver) | waits |
| ``stale`` | its owner is gone (dead pid on this host, or no heartbeat for ``STALE_S`` elsewhere) | takes it over |
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import threading
import time
import uuid
from pathlib import Path
from typing import Any

HEARTBEAT_S = 5.0
"""How often an owner touches its lease."""
STALE_S = 60.0
"""A lease of another host whose heartbeat is older than this is taken over."""


class LeaseHeld(Exception):
    """The lease is held by a live (or stopping) owner; ``info`` is its file's content plus ``state``."""

    def __init__(self, info: dict[str, Any]) -> None:
        self.info = info
        super().__init__(describe(info))


def describe(info: dict[str, Any]) -> str:
    who = f"pid {info.get('pid')} on {info.get('host')}"
    if info.get("state") == "orphan":
        return f"{who} (its study driver is gone; it is saving a checkpoint and stopping)"
    return who


def _pid_alive(pid: Any) -> bool:
    try:
        os.kill(int(pid), 0)
    except (OSError, TypeError, ValueError):
        return False
    return True


def read_lease(path: Path) -> dict[str, Any] | None:
    """The lease's content with ``state`` and ``age_s`` (seconds since its last heartbeat), or None."""
    try:
        info = dict(json.loads(path.read_text()))
        age = time.time() - path.stat().st_mtime
    except FileNotFoundError:
        return None
    except (OSError, ValueError):  # half-written by a process that died: older than a heartbeat is stale
        try:
            age = time.time() - path.stat().st_mtime
        except OSError:
            return None
        return {"state": "stale" if age > 2 * HEARTBEAT_S else "live", "age_s": age}
    info["age_s"] = age
    if info.get("host") == socket.gethostname():
        if not _pid_alive(info.get("pid")):
            info["state"] = "stale"
        elif (
            info.get("driver_pid")
            and info.get("driver_host", info.get("host")) == socket.gethostname()
            and not _pid_alive(info["driver_pid"])
        ):
            info["state"] = "orphan"
        else:
            info["state"] = "live"
    else:
        info["state"] = "stale" if age > STALE_S else "live"
    return info


class Lease:
    """A lease this process holds; ``release`` (or leaving the ``with`` block) gives it back."""

    def __init__(self, path: Path, token: str) -> None:
        self.path = path
        self.token = token
        self._stop = threading.Event()
        self._beat = threading.Thread(target=self._heartbeat, daemon=True, name=f"lease-{path.name}")
        self._beat.start()

    def _heartbeat(self) -> None:
        while not self._stop.wait(HEARTBEAT_S):
            with contextlib.suppress(OSError):
                os.utime(self.path)

    def release(self) -> None:
        self._stop.set()
        with contextlib.suppress(OSError, ValueError):
            if json.loads(self.path.read_text()).get("token") == self.token:
                self.path.unlink()

    def __enter__(self) -> Lease:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.release()


def acquire(
    path: Path,
    driver_pid: int | None = None,
    driver_host: str | None = None,
    wait_remote_s: float = 0.0,
    **extra: Any,
) -> Lease:
    """Take the lease at ``path`` (taking over a stale one); raises LeaseHeld when a live or orphaned
    owner holds it. ``driver_pid`` / ``driver_host``: the study driver this owner works for (None: it
    is the driver). ``wait_remote_s``: how long to wait for a lease of another host to go stale (a
    worker there that died, whose heartbeat stops), for a retry that may land on another node."""
    deadline = time.time() + wait_remote_s
    while True:
        try:
            return _acquire(path, driver_pid, driver_host, extra)
        except LeaseHeld as e:
            remote = e.info.get("host") not in (None, socket.gethostname())
            if not remote or time.time() > deadline:
                raise
            time.sleep(min(HEARTBEAT_S, max(0.1, deadline - time.time())))


def _acquire(path: Path, driver_pid: int | None, driver_host: str | None, extra: dict[str, Any]) -> Lease:
    path.parent.mkdir(parents=True, exist_ok=True)
    token = uuid.uuid4().hex
    payload = {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "driver_pid": driver_pid,
        "driver_host": driver_host or (socket.gethostname() if driver_pid else None),
        "token": token,
        "since": time.time(),
        **extra,
    }
    tmp = path.with_name(f".{path.name}.{token}.tmp")
    tmp.write_text(json.dumps(payload))
    try:
        for _ in range(3):
            try:
                os.link(tmp, path)
                return Lease(path, token)
            except FileExistsError:
                info = read_lease(path)
                if info is None:
                    continue  # released meanwhile: try again
                if info["state"] != "stale":
                    raise LeaseHeld(info) from None
                # move the stale lease aside under a name of our own, so that of two newcomers only
                # one takes it over; the other then finds the winner's live lease
                aside = path.with_name(f".{path.name}.{token}.stale")
                try:
                    os.rename(path, aside)
                except FileNotFoundError:
                    continue
                moved = read_lease(aside) or {}
                if moved.get("token") != info.get("token"):  # another newcomer's fresh lease: put it back
                    with contextlib.suppress(FileExistsError):
                        os.link(aside, path)
                    aside.unlink(missing_ok=True)
                    raise LeaseHeld(read_lease(path) or {"state": "live"}) from None
                aside.unlink(missing_ok=True)
        info = read_lease(path) or {"state": "live"}
        raise LeaseHeld(info)
    finally:
        tmp.unlink(missing_ok=True)


def wait_or_raise(path: Path, wait_s: float) -> None:
    """Wait up to ``wait_s`` seconds while an orphaned owner (one whose driver is gone, so it is
    stopping) still holds the lease; raise LeaseHeld for a live owner, or an orphan that outlives
    the wait. Returns when the lease is free or stale."""
    deadline = time.time() + wait_s
    while True:
        info = read_lease(path)
        if info is None or info["state"] == "stale":
            return
        if info["state"] == "live" or time.time() > deadline:
            raise LeaseHeld(info)
        time.sleep(0.2)
