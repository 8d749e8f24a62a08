"""Leases: taken atomically, refused while their owner lives, taken over once it is gone."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time

import pytest

from rlstudy.study import lease


def dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_one_owner_at_a_time_and_release(tmp_path) -> None:
    path = tmp_path / "cell" / "lease.json"
    held = lease.acquire(path, cell="x")
    info = lease.read_lease(path)
    assert info["pid"] == os.getpid() and info["state"] == "live" and info["cell"] == "x"
    with pytest.raises(lease.LeaseHeld, match=f"pid {os.getpid()}"):
        lease.acquire(path)
    held.release()
    assert not path.exists()
    with lease.acquire(path):
        assert path.exists()
    assert not path.exists()


def test_dead_owner_is_taken_over_and_a_gone_driver_makes_an_orphan(tmp_path) -> None:
    path = tmp_path / "lease.json"
    here = socket.gethostname()
    path.write_text(json.dumps({"pid": dead_pid(), "host": here, "token": "old"}))
    assert lease.read_lease(path)["state"] == "stale"
    with lease.acquire(path) as held:
        assert json.loads(path.read_text())["token"] == held.token
    # a live owner whose driver died is stopping: a newcomer waits for it, then refuses
    path.write_text(
        json.dumps({"pid": os.getpid(), "host": here, "driver_pid": dead_pid(), "driver_host": here})
    )
    assert lease.read_lease(path)["state"] == "orphan"
    t0 = time.time()
    with pytest.raises(lease.LeaseHeld, match="stopping"):
        lease.wait_or_raise(path, 0.5)
    assert time.time() - t0 >= 0.5


def test_another_hosts_lease_is_live_until_its_heartbeat_stops(tmp_path) -> None:
    path = tmp_path / "lease.json"
    path.write_text(json.dumps({"pid": 1, "host": "another-node", "token": "t"}))
    assert lease.read_lease(path)["state"] == "live"
    old = time.time() - lease.STALE_S - 1
    os.utime(path, (old, old))
    assert lease.read_lease(path)["state"] == "stale"
    with lease.acquire(path):
        assert lease.read_lease(path)["host"] == socket.gethostname()
