"""The Ray backend on a real multi-node Ray cluster in this machine (``ray.cluster_utils.Cluster``, as
Ray tests itself): a head with no CPU and two one-CPU nodes, started once for the module.

A relative ``--out`` reaches the tasks as an absolute path; a task never asks more CPUs than the
largest node has (nor more than its cell's threads); GPUs are declared for CUDA cells; a node that
cannot see the study folder is named before any cell starts; the exit code is 0 only when every cell
is done; and a Ray worker killed mid-cell, or a whole node removed mid-cell, ends with the cell
finished through its retry, equal bit for bit to the same cell run uninterrupted."""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import socket
import threading
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
import yaml

import rlstudy
from rlstudy.cli import main
from rlstudy.errors import RLStudyError
from rlstudy.io.logging import read_csv
from rlstudy.study import lease, runner
from rlstudy.study.runner import cell_threads, ray_resources, read_status, run_cell, write_study_files
from rlstudy.study.spec import load_study

SMOKE = Path(__file__).resolve().parents[2] / "studies" / "smoke.yaml"
CELL = "CartPole-v1/ppo-none/s0"


def one_cell_study(folder: Path, steps: int, checkpoints: int = 4, **top: Any) -> Path:
    """The smoke study cut to one PPO cell of ``steps`` environment steps."""
    data = yaml.safe_load(SMOKE.read_text())
    data["grid"].update(algo=["ppo"], seeds=1)
    data["budget"]["steps"] = steps
    data["checkpoints"] = checkpoints
    data.update(top)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "study.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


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
        "evals": rows("evals.csv"),
        "final": {k: final[k] for k in ("returns", "lengths", "action_counts", "global_step")},
    }


# --- without Ray ---------------------------------------------------------------------------------
def nodes(*resources: dict[str, float], dead: dict[str, float] | None = None) -> list[dict[str, Any]]:
    out = [{"NodeID": f"{i:056x}", "Alive": True, "Resources": r} for i, r in enumerate(resources)]
    if dead is not None:
        out.append({"NodeID": "f" * 56, "Alive": False, "Resources": dead})
    return out


def test_task_cpus_from_the_largest_node_capacity_from_all() -> None:
    two = nodes({"CPU": 8.0}, {"CPU": 8.0}, dead={"CPU": 64.0})
    # (cells in flight, threads of an image cell, GPUs per cell)
    assert ray_resources(two, 1, "cpu", None) == (1, 8, 0.0)  # was 16 CPUs a task: fits no node
    assert ray_resources(two, None, "cpu", None) == (16, 1, 0.0)
    assert ray_resources(two, 3, "cpu", None) == (3, 5, 0.0)
    assert ray_resources(nodes({"CPU": 0.0}, {"CPU": 64.0}), 1, "cpu", None) == (1, 8, 0.0)  # MAX_THREADS
    with pytest.raises(RLStudyError, match="no node with a whole CPU"):
        ray_resources(nodes({"CPU": 0.0}, dead={"CPU": 8.0}), None, "cpu", None)
    # a vector-observation cell uses one thread whatever the pool's share, and its task declares it
    assert cell_threads(load_study(SMOKE), 8) == dict.fromkeys(load_study(SMOKE).ids(), 1)


def test_gpus_per_cell_follow_the_device_and_are_validated(tmp_path, capsys) -> None:
    gpu = nodes({"CPU": 4.0, "GPU": 2.0}, {"CPU": 4.0})
    assert ray_resources(gpu, None, "cuda", None)[2] == 1.0
    assert ray_resources(gpu, None, "cuda", 0.25)[2] == 0.25  # four cells share a GPU
    assert ray_resources(gpu, None, "cuda", 2)[2] == 2.0
    assert ray_resources(gpu, None, "auto", None)[2] == 1.0  # auto on a cluster with GPUs
    assert ray_resources(nodes({"CPU": 4.0}), None, "auto", None)[2] == 0.0
    assert ray_resources(gpu, None, "cpu", None)[2] == 0.0
    for cluster, device, value, words in [
        (nodes({"CPU": 4.0}), "cuda", None, "no node of the Ray cluster has a CPU and 1 GPU"),
        (nodes({"CPU": 4.0}), "auto", 0.5, "no node of the Ray cluster has a CPU and 0.5 GPU"),
        (nodes({"CPU": 4.0, "GPU": 1.0}), "cuda", 2, "has a CPU and 2 GPU"),
        (nodes({"CPU": 0.0, "GPU": 8.0}, {"CPU": 4.0}), "cuda", None, "has a CPU and 1 GPU"),
        (gpu, "cpu", 0.5, "run on the CPU (device cpu)"),
    ]:
        with pytest.raises(RLStudyError, match=re.escape(words)):
            ray_resources(cluster, None, device, value)
    study = one_cell_study(tmp_path, 512)
    for flags, words in [
        (["--backend", "ray", "--gpus-per-cell", "1.5"], "a fraction in (0, 1] or a whole number"),
        (["--backend", "ray", "--gpus-per-cell", "0"], "a fraction in (0, 1] or a whole number"),
        (["--gpus-per-cell", "0.5"], "is for the ray backend"),
    ]:
        assert main(["study", str(study), "--out", str(tmp_path / "out"), *flags]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and words in err, err
    assert not (tmp_path / "out").exists()


def test_exit_code_is_0_only_when_every_cell_is_done(tmp_path, monkeypatch, capsys) -> None:
    states: dict[str, str] = {}
    monkeypatch.setattr(
        rlstudy, "run_study", lambda *a, **k: {"out": "o", "states": dict(states), "interrupted": False}
    )
    args = ["study", str(SMOKE), "--out", str(tmp_path / "out")]
    states.update({"a": "done", "b": "done"})
    assert main(args) == 0
    capsys.readouterr()
    for state in ("pending", "interrupted", "failed", "running"):
        states.update({"b": state})
        assert main(args) == 1
        label = "held by another process" if state == "running" else state
        assert f"1 of 2 cells not done: 1 {label} (b)" in capsys.readouterr().err
    states.update({"a": "pending", "c": "pending", "d": "failed"})
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "4 of 4 cells not done: 1 failed (d); 2 pending (a, c); 1 held by another process (b)" in err


def test_a_retry_waits_for_the_attempt_its_driver_wrote_off(tmp_path) -> None:
    """A retry finding the cell's lease held on this host by a worker of its own driver (an attempt
    the driver gave up on, still stopping) waits for it; a holder of another driver is left to
    ``run_cell``, which refuses it."""
    path = tmp_path / "lease.json"
    me = {"driver_pid": os.getpid(), "driver_host": socket.gethostname()}
    held = lease.acquire(path, driver_pid=os.getpid(), driver_host=socket.gethostname())
    threading.Timer(0.5, held.release).start()
    start = time.time()
    runner._wait_for_earlier_attempt(path, me, wait_s=30)
    assert 0.4 < time.time() - start < 10 and not path.exists()
    other = lease.acquire(path, driver_pid=os.getppid(), driver_host=socket.gethostname())
    try:
        start = time.time()
        runner._wait_for_earlier_attempt(path, me, wait_s=30)
        assert time.time() - start < 5 and lease.read_lease(path)["state"] == "live"
    finally:
        other.release()


# --- on a local multi-node Ray cluster -------------------------------------------------------------
@pytest.fixture(scope="module")
def ray_cluster(tmp_path_factory):
    """A head with no CPU (it runs no cell) and two one-CPU nodes, started from a folder of their own:
    the workers' current directory, which is not the driver's."""
    pytest.importorskip("ray", reason="the Ray backend needs Ray: pip install -c constraints.txt -e '.[ray]'")
    from ray.cluster_utils import Cluster

    cwd = tmp_path_factory.mktemp("ray-nodes-cwd")
    here = os.getcwd()
    os.chdir(cwd)
    try:
        cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0, "include_dashboard": False})
        workers = [cluster.add_node(num_cpus=1) for _ in range(2)]
        cluster.wait_for_nodes()
    finally:
        os.chdir(here)
    yield SimpleNamespace(cluster=cluster, address=cluster.address, workers=workers, cwd=cwd)
    cluster.shutdown()


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The 2,048-step cell of the two mid-cell failure tests, run uninterrupted in this process."""
    folder = tmp_path_factory.mktemp("reference")
    study = load_study(one_cell_study(folder, 2048, checkpoints=8))
    write_study_files(study, folder / "out", 1.0)
    cell = study.find(CELL)
    assert run_cell(cell.as_dict(), str(folder / "out"), study.base, study.spec.eval.model_dump(), 1) == 0
    return folder / "out" / CELL


@pytest.mark.timeout(300)
def test_relative_out_one_cpu_tasks_and_every_node_sees_the_folder(
    ray_cluster, tmp_path, monkeypatch, capsys
) -> None:
    """``--workers 1`` on two one-CPU nodes asked two CPUs a task before (it waited forever); a
    relative --out went to each worker's own directory."""
    study = one_cell_study(tmp_path, 512)
    monkeypatch.chdir(tmp_path)
    args = ["study", str(study), "--out", "rel/out", "--backend", "ray", "--ray-address", ray_cluster.address]
    assert main([*args, "--workers", "1"]) == 0, capsys.readouterr().err
    out = tmp_path / "rel" / "out"
    assert capsys.readouterr().out.strip().splitlines()[-1] == str(out)
    status = read_status(out / CELL)
    assert status["state"] == "done" and status["steps"] == 512 and status["attempt"] == 1
    assert not (ray_cluster.cwd / "rel").exists()
    assert not list(out.glob(".nodes-see-*"))  # the node check's marker is gone


@pytest.mark.timeout(300)
def test_the_pool_declares_the_cells_threads_and_gpus(ray_cluster, monkeypatch) -> None:
    import ray

    pool = runner._RayPool(ray_cluster.address, 1, "cpu")
    try:
        assert (pool.capacity, pool.threads, pool.gpus) == (1, 1, 0.0)  # the largest node has 1 CPU
        assert pool.remote._default_options["num_gpus"] == 0.0
        assert pool.remote._default_options["max_calls"] == 1
        assert pool.task_options(1) == {"num_cpus": 1, "num_gpus": 0.0}
        real = ray.nodes
        with_gpus = [dict(n, Resources={**n["Resources"], "GPU": 1.0}) for n in real()]
        monkeypatch.setattr(ray, "nodes", lambda: with_gpus)  # no GPU here: the cluster says it has
        for device, value, expected in [("cuda", None, 1.0), ("cuda", 0.25, 0.25), ("auto", None, 1.0)]:
            gpu_pool = runner._RayPool(ray_cluster.address, None, device, value)
            assert gpu_pool.remote._default_options["num_gpus"] == expected
            assert gpu_pool.task_options(1) == {"num_cpus": 1, "num_gpus": expected}
        monkeypatch.setattr(ray, "nodes", real)
        assert runner._RayPool(ray_cluster.address, None, "auto").gpus == 0.0
    finally:
        pool.shut_down()


@pytest.mark.timeout(300)
def test_a_node_that_cannot_see_the_study_folder_is_named(ray_cluster, tmp_path, monkeypatch, capsys) -> None:
    import ray

    check = runner._RayPool.check_folder
    monkeypatch.setattr(
        runner._RayPool,
        "check_folder",
        lambda self, folder: check(self, folder, read_as=tmp_path / "not-mounted-here"),
    )
    out = tmp_path / "out"
    study = one_cell_study(tmp_path, 512)
    args = ["study", str(study), "--out", str(out), "--backend", "ray", "--ray-address", ray_cluster.address]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert f"study folder {out} is not visible from Ray node " in err
    assert "must be on storage every node mounts at the same path" in err
    ray.init(address=ray_cluster.address, include_dashboard=False, log_to_driver=False)
    try:
        alive = [n for n in ray.nodes() if n["Alive"]]
    finally:
        ray.shutdown()
    assert any(f"{n['NodeManagerAddress']} (node {n['NodeID'][:12]})" in err for n in alive), err
    assert f"and {len(alive) - 1} other node(s)" in err
    assert not (out / CELL).exists()  # no cell started
    assert not list(out.glob(".nodes-see-*"))


def worker_node(pid: int, workers: list[Any]) -> Any:
    """The cluster node whose raylet started the Ray worker process ``pid``."""
    with open(f"/proc/{pid}/stat") as f:
        parent = int(f.read().rsplit(")", 1)[1].split()[1])
    return next(n for n in workers if n.all_processes["raylet"][0].process.pid == parent)


def fail_mid_cell(out: Path, act: Any, caught: dict[str, Any], deadline_s: float = 240.0) -> threading.Thread:
    """A thread that waits for the cell to run with a checkpoint saved and before its final one,
    then calls ``act(status)`` once."""

    def watch() -> None:
        d, deadline = out / CELL, time.time() + deadline_s
        while time.time() < deadline:
            status = read_status(d)
            if status.get("state") == "done":
                return
            ckpts = list((d / "checkpoints").glob("step_*")) if (d / "checkpoints").exists() else []
            if status.get("state") == "running" and ckpts and not (d / "checkpoints" / "final").exists():
                caught["status"] = status
                act(status)
                return
            time.sleep(0.01)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


@pytest.mark.timeout(400)
def test_a_killed_worker_is_retried_bit_for_bit(ray_cluster, reference, tmp_path, capsys) -> None:
    out = tmp_path / "out"
    study = one_cell_study(tmp_path, 2048, checkpoints=8)
    caught: dict[str, Any] = {}
    watcher = fail_mid_cell(out, lambda status: os.kill(int(status["pid"]), signal.SIGKILL), caught)
    args = ["study", str(study), "--out", str(out), "--backend", "ray", "--ray-address", ray_cluster.address]
    code = main(args)
    watcher.join()
    err = capsys.readouterr().err
    assert caught, "the cell was not caught mid-run"
    assert code == 0, err
    assert f"{CELL} failed (the worker was lost); retry 1 of 2" in err
    status = read_status(out / CELL)
    assert status["state"] == "done" and status["attempt"] == 2 and status["steps"] == 2048
    a, b = computed(reference), computed(out / CELL)
    assert a["updates"] and a["evals"] and a == b


@pytest.mark.timeout(400)
def test_a_node_removed_mid_cell_the_cell_finishes_on_another_bit_for_bit(
    ray_cluster, reference, tmp_path, capsys
) -> None:
    """The removed node's worker dies (or stops, saving a checkpoint) with its raylet; the study's
    retry takes the cell over on the other node from its newest checkpoint. Every node here has this
    machine's hostname, so a lease left behind by a dead worker reads stale at once, and one still
    held by the stopping worker is waited for (it works for the same driver)."""
    out = tmp_path / "out"
    study = one_cell_study(tmp_path, 2048, checkpoints=8)
    caught: dict[str, Any] = {}

    def remove(status: dict[str, Any]) -> None:
        node = worker_node(int(status["pid"]), ray_cluster.workers)
        ray_cluster.cluster.remove_node(node)
        ray_cluster.workers.remove(node)
        caught["left"] = ray_cluster.workers[0]
        deadline = time.time() + 120
        while read_status(out / CELL).get("pid") == status["pid"] and time.time() < deadline:
            time.sleep(0.01)  # until the retry's worker writes its status
        with contextlib.suppress(OSError, StopIteration):  # unless it finished first
            caught["retry_node"] = worker_node(int(read_status(out / CELL)["pid"]), [caught["left"]])

    watcher = fail_mid_cell(out, remove, caught)
    args = ["study", str(study), "--out", str(out), "--backend", "ray", "--ray-address", ray_cluster.address]
    code = main(args)
    watcher.join(timeout=60)
    err = capsys.readouterr().err
    assert "status" in caught, "the cell was not caught mid-run"
    assert code == 0, err
    assert f"{CELL} failed (the worker was lost); retry 1 of 2" in err, err
    status = read_status(out / CELL)
    assert status["state"] == "done" and status["attempt"] == 2 and status["steps"] == 2048, status
    assert status["pid"] != caught["status"]["pid"]
    if "retry_node" in caught:  # read while the retry ran (it may have finished first)
        assert caught["retry_node"] is caught["left"]
    assert not (out / CELL / "lease.json").exists()
    a, b = computed(reference), computed(out / CELL)
    assert a["updates"] and a["evals"] and a == b
