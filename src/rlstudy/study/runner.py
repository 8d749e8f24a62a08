"""Run a study's cells: locally in a pool of processes, or as Ray tasks; resumable and fault tolerant.

The study folder holds ``study.yaml`` (the study as read), ``cells.json`` (every cell: id, env,
algo, intrinsic, seed, steps, params, overrides) and one run directory per cell at its id
(``ENV/ALGO-IM/sSEED``), each with the run's own files plus ``status.json``:

| field | meaning |
|---|---|
| ``state`` | running, done, interrupted or failed |
| ``attempt`` | how many times the cell was started in this study folder |
| ``steps`` | environment steps done at the last update of the status |
| ``final_eval`` | path of the final evaluation's JSON (relative to the cell) and its ``mean_return`` |
| ``wall_s`` | seconds the cell's processes ran, over all attempts |
| ``error`` | the last error (an exception's one line, or how the worker process died) |
| ``errors`` | every attempt's error, oldest first |
| ``pid``, ``host`` | the process that ran (or runs) the cell |
| ``fingerprint`` | a hash of the cell's resolved config (``study/plan.py``) |
| ``grown_from`` | the budgets (``{steps, episodes}``) the cell was planned for before ``--grow`` raised them |

Each cell runs in a process of its own (runs set process-wide state: seeds, torch threads). A cell
with a checkpoint resumes from its newest one, exactly (``rlstudy.load(dir).train(until=steps)``);
a finished cell is skipped. A cell whose process dies or raises is started again, from its newest
checkpoint, up to ``retries`` times, then recorded as failed while the rest of the study goes on.
SIGINT / SIGTERM / SIGHUP stop the study: every running cell is asked to stop (it saves a checkpoint
first). On Ray, each cell is a task declaring the CPUs (its torch threads) and GPUs it uses, and
every node must see the study folder at the same path: checked before any cell starts.

One process at a time: the driver holds ``study.lock`` in the study folder and each worker holds
``lease.json`` in its cell (``study/lease.py``); a second driver, or a rerun while a worker still
runs, refuses (it waits for a worker whose driver is gone, which is stopping), and a lease whose
owner died is taken over. Local workers die with their driver (SIGTERM when it goes, however it
went), saving a checkpoint first. A rerun whose study file now plans a started cell otherwise (any
resolved config key: evaluation protocol, ``set``, ``params``, budget) refuses, naming the cells and
keys, unless told ``rerun_changed`` (start them again from scratch) or, for a grown budget only,
``grow`` (continue from the checkpoint; schedules such as ``lin_X`` are re-planned over the new total
from where the cell stands, which no fresh run at that budget gives: the report says so).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import yaml

from rlstudy.agent import create, load
from rlstudy.envs.factory import check_env_id
from rlstudy.errors import RLStudyError
from rlstudy.io.checkpoint import complete_checkpoints
from rlstudy.runconfig.load import env_imports
from rlstudy.study import lease, plan
from rlstudy.study.spec import Cell, Study, load_study, select_cells
from rlstudy.train.threads import MAX_THREADS, auto_threads, usable_cores

STATUS = "status.json"
STATES = ("done", "running", "interrupted", "failed", "pending")
LEASE = "lease.json"
STUDY_LOCK = "study.lock"
HELD = 75
"""Exit code of a worker that found its cell's lease held by another live process."""
ORPHAN_WAIT_S = 120.0
"""How long a rerun waits for workers of a dead driver to save their checkpoints and stop."""


# --- status files ------------------------------------------------------------------------------
def read_status(run_dir: Path) -> dict[str, Any]:
    try:
        return dict(json.loads((run_dir / STATUS).read_text()))
    except (OSError, ValueError):
        return {}


def write_status(run_dir: Path, **fields: Any) -> dict[str, Any]:
    """Merge ``fields`` into the cell's status.json (written to a temp file and renamed)."""
    status = read_status(run_dir)
    status.update(fields)
    status["updated"] = time.time()
    run_dir.mkdir(parents=True, exist_ok=True)
    tmp = run_dir / f".{STATUS}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(status, indent=2))
    tmp.replace(run_dir / STATUS)
    return status


def _last_row(path: Path) -> dict[str, str] | None:
    """The last complete row of a CSV log, reading only its tail."""
    try:
        with path.open("rb") as f:
            header = f.readline().decode().strip().split(",")
            f.seek(0, os.SEEK_END)
            size = f.tell()
            f.seek(max(0, size - 8192))
            lines = f.read().decode(errors="replace").splitlines()
    except OSError:
        return None
    for line in reversed(lines[1:] if size <= 8192 else lines):
        values = line.split(",")
        if len(values) == len(header) and values != header:
            return dict(zip(header, values, strict=True))
    return None


def steps_done(run_dir: Path) -> int:
    """Environment steps a cell has logged (its status, else its newest log row)."""
    status = read_status(run_dir)
    if status.get("state") == "done":
        return int(status.get("steps", 0))
    best = int(status.get("steps", 0))
    for name in ("updates.csv", "episodes.csv"):
        row = _last_row(run_dir / name)
        if row is not None:
            with contextlib.suppress(KeyError, ValueError):
                best = max(best, int(row["global_step"]))
    return best


def reached(status: dict[str, Any], steps: int, episodes: int | None) -> bool:
    """Whether a cell's status shows it at its budget: its steps, or its episodes when it has an
    episode budget (whichever it reaches first ends it)."""
    if int(status.get("steps", 0)) >= steps:
        return True
    return episodes is not None and int(status.get("episodes", 0)) >= episodes


def cell_state(run_dir: Path, cell: Cell) -> str:
    status = read_status(run_dir)
    state = status.get("state")
    if state is None:
        return "pending"
    if state == "done" and not reached(status, cell.steps, cell.episodes):
        return "interrupted"  # the budget grew (--grow): continue it
    return str(state)


# --- one cell, in its own process --------------------------------------------------------------
def run_cell(
    cell: dict[str, Any], out: str, base: str | None, eval_spec: dict[str, Any], threads: int
) -> int:
    """Train one cell to its budget (resuming from its newest checkpoint), then evaluate it with the
    study's protocol; returns an exit code (0 done, 128 + signal when stopped by one, 1 on error)."""
    run_dir = Path(out) / cell["id"]
    return run_leased(
        run_dir / LEASE, cell, f"study: {cell['id']}", threads,
        lambda: _run_cell(cell, run_dir, base, eval_spec, threads), cell=cell["id"],
    )  # fmt: skip


def run_leased(
    path: Path, job: dict[str, Any], label: str, threads: int, body: Callable[[], int], **extra: Any
) -> int:
    """A worker's entry (a study's cell, a search's trial): pin the BLAS threads, take the job's
    lease at ``path`` for the driver named in ``job`` and return ``body()`` under it, or ``HELD``
    when another live process holds it (it is run by that one, never twice)."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(threads)
    try:
        held = lease.acquire(
            path,
            driver_pid=job.get("driver_pid"),
            driver_host=job.get("driver_host"),
            wait_remote_s=lease.STALE_S + 2 * lease.HEARTBEAT_S,
            **extra,
        )
    except lease.LeaseHeld as e:
        print(f"{label} is run by {e}; not starting it twice", file=sys.stderr)
        return HELD
    with held:
        return body()


def _run_cell(
    cell: dict[str, Any], run_dir: Path, base: str | None, eval_spec: dict[str, Any], threads: int
) -> int:
    started = time.time()
    previous = read_status(run_dir)
    attempt = int(previous.get("attempt", 0)) + 1
    wall = float(previous.get("wall_s", 0.0))
    history = list(previous.get("errors", []))  # survives a fresh start that clears the folder
    common = {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "attempt": attempt,
        "id": cell["id"],
        "errors": history,
    }
    if cell.get("fingerprint"):
        common["fingerprint"] = cell["fingerprint"]
    grown = list(previous.get("grown_from", []))
    if cell.get("grown_from") and (not grown or grown[-1] != cell["grown_from"]):
        grown.append(dict(cell["grown_from"]))  # once per growth, however many attempts it takes
    if grown:
        common["grown_from"] = grown
    # where the cell's time goes, summed over its attempts (benchmarks/bench_cell_cost.py reads it)
    timing = {k: float(v) for k, v in previous.get("timing", {}).items()}
    clock = {"at": started}

    def spent(key: str) -> None:
        now = time.time()
        timing[key] = timing.get(key, 0.0) + now - clock["at"]
        clock["at"] = now

    if cell.get("submitted") is not None:  # process start and imports, before this function runs
        timing["spawn_s"] = timing.get("spawn_s", 0.0) + max(0.0, started - float(cell["submitted"]))
    common["timing"] = timing
    agent: Any = None
    try:
        if (run_dir / "config.yaml").exists() and complete_checkpoints(run_dir / "checkpoints"):
            agent = load(run_dir, quiet=True)
        else:
            agent = create(
                cell["algo"],
                cell["env"],
                config=base,
                overrides=[*cell["overrides"], f"train.torch_threads={threads}"],
                seed=cell["seed"],
                total_steps=cell["steps"],
                run_dir=run_dir,
                quiet=True,
                overwrite=True,
            )
        episodes = cell.get("episodes")
        write_status(
            run_dir,
            state="running",
            steps=agent.global_step,
            episodes=agent.episodes,
            error=None,
            wall_s=wall,
            **common,
        )
        spent("setup_s")
        if not reached({"steps": agent.global_step, "episodes": agent.episodes}, cell["steps"], episodes):
            before = agent.train_seconds
            agent.train(until=cell["steps"], until_episodes=episodes)
            # the learner's own seconds; the rest of the loop is its evaluations and checkpoints
            timing["train_s"] = timing.get("train_s", 0.0) + agent.train_seconds - before
        spent("loop_s")
        stopped = agent.stop_signal
        steps, done_episodes = agent.global_step, agent.episodes
        agent.close()
        agent = None
        if stopped is not None:
            write_status(
                run_dir,
                state="interrupted",
                steps=steps,
                episodes=done_episodes,
                wall_s=wall + time.time() - started,
                **common,
            )
            return 128 + int(stopped)
        # The final evaluation runs on the checkpoint as saved, so a resumed cell evaluates exactly
        # as an uninterrupted one.
        agent = load(run_dir, quiet=True)
        result = agent.evaluate(eval_spec["episodes"], deterministic=eval_spec["deterministic"], save=True)
        agent.close()
        agent = None
        spent("final_eval_s")
        write_status(
            run_dir,
            state="done",
            steps=steps,
            episodes=done_episodes,
            final_eval={
                "path": f"eval/eval_step{result['global_step']}.json",
                "mean_return": result["mean_return"],
            },
            wall_s=wall + time.time() - started,
            **common,
        )
        return 0
    except KeyboardInterrupt:
        write_status(run_dir, state="interrupted", wall_s=wall + time.time() - started, **common)
        return 130
    except Exception as e:  # recorded and retried by the study, which goes on with the other cells
        line = f"{type(e).__name__}: {e}".splitlines()[0]
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "error.txt").write_text(traceback.format_exc())
        common["errors"] = [*history, line]
        write_status(run_dir, state="failed", error=line, wall_s=wall + time.time() - started, **common)
        return 1
    finally:
        if agent is not None:
            agent.close()


def _die_with_parent(parent: int) -> None:
    """Ask the kernel to send this process SIGTERM when its parent (the driver) goes, however it went
    (Linux; elsewhere a watcher thread polls the parent pid). SIGTERM stops the training loop after
    the current step, and the cell saves a checkpoint."""
    import ctypes
    import threading

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(1, signal.SIGTERM, 0, 0, 0) != 0:  # PR_SET_PDEATHSIG
            raise OSError(ctypes.get_errno(), "prctl")
    except (OSError, AttributeError):

        def watch() -> None:
            while os.getppid() == parent:
                time.sleep(1.0)
            os.kill(os.getpid(), signal.SIGTERM)

        threading.Thread(target=watch, daemon=True).start()
    if os.getppid() != parent:  # the driver died before the request was made
        os.kill(os.getpid(), signal.SIGTERM)


# --- the study ---------------------------------------------------------------------------------
def write_study_files(study: Study, out: Path, scale: float, prints: dict[str, str] | None = None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    spec = study.spec.model_dump(mode="json")
    spec["scale"] = scale
    if study.base is not None:
        spec["config"] = study.base
    (out / "study.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    rows = [c.as_dict() for c in study.cells]
    for row in rows:
        if prints:
            row["fingerprint"] = prints[row["id"]]
    cells = {"name": study.spec.name, "base": study.base, "cells": rows}
    tmp = out / ".cells.json.tmp"
    tmp.write_text(json.dumps(cells, indent=2))
    tmp.replace(out / "cells.json")


def read_cells(out: Path) -> dict[str, Any]:
    path = Path(out) / "cells.json"
    if not path.is_file():
        raise RLStudyError(
            f"{out} is not a study folder (no cells.json); run `rlstudy study FILE --out {out}`"
        )
    return dict(json.loads(path.read_text()))


def default_workers() -> int:
    """One worker per core this process may use (its affinity, not the machine's count)."""
    return max(1, usable_cores())


def image_obs(env_id: str, cache: dict[str, bool], imports: list[str] | None = None) -> bool:
    """Whether the env's observations are images (a network then gains from more than one thread);
    ``imports``: the cell's ``env.imports``, applied first."""
    if env_id not in cache:
        check_env_id(env_id, imports or [])
        env = gym.make(env_id)
        cache[env_id] = len(env.observation_space.shape or ()) == 3
        env.close()
    return cache[env_id]


def cell_threads(study: Study, threads: int) -> dict[str, int]:
    """Torch threads per cell: the pool's share for image observations, one for vector ones (their
    small networks' kernels are too short to split: ``train/threads.py``)."""
    cache: dict[str, bool] = {}
    return {
        c.id: threads if image_obs(c.env, cache, env_imports(study.base, list(c.overrides), c.algo)) else 1
        for c in study.cells
    }


# --- one process per folder and per cell, and no silent drift ----------------------------------
def take_study_lock(folder: Path, name: str = STUDY_LOCK, what: str = "study") -> lease.Lease:
    """The driver's lease on its folder (``name`` in it); refused in one line while another live
    process holds it. ``what``: the kind of folder, for the message."""
    try:
        return lease.acquire(folder / name)
    except lease.LeaseHeld as e:
        raise RLStudyError(
            f"{what} folder {folder} is being run by {e}; wait for it to finish or stop it "
            f"(kill -INT {e.info.get('pid')}), or write to another --out"
        ) from None


def check_leases(study: Study, folder: Path, wait_s: float = ORPHAN_WAIT_S) -> None:
    """Refuse while any cell is held by a live worker of another study driver; wait (up to
    ``wait_s``) for workers whose driver died, which are saving their checkpoints and stopping."""
    held = []
    for c in study.cells:
        try:
            lease.wait_or_raise(folder / c.id / LEASE, wait_s)
        except lease.LeaseHeld as e:
            held.append(f"{c.id} ({e})")
    if held:
        raise RLStudyError(
            f"study: {len(held)} cell(s) are still run by another process: {'; '.join(held[:3])}"
            + (f"; and {len(held) - 3} more" if len(held) > 3 else "")
            + "; wait for them or stop them, then run the study again"
        )


def check_drift(
    study: Study, folder: Path, rerun_changed: bool, grow: bool
) -> tuple[dict[str, str], dict[str, dict[str, int | None]]]:
    """Compare every started cell's saved config with the plan the study file gives it now.
    Returns (fingerprint per cell, old budget per cell allowed to grow); a changed cell is refused in
    one line naming it and its changed keys, unless ``rerun_changed`` (its folder is cleared, so it
    starts again from scratch) or, for a grown budget alone, ``grow``."""
    import shutil

    prints: dict[str, str] = {}
    grown: dict[str, dict[str, int | None]] = {}
    changed: list[tuple[Cell, list[tuple[str, Any, Any]]]] = []
    for c in study.cells:
        new = plan.plan_of(c.as_dict(), study.base)
        prints[c.id] = plan.fingerprint(new)
        old = plan.saved_plan(folder / c.id)
        if old is None:
            continue
        diff = plan.changes(old, new)
        if diff:
            changed.append((c, diff))
    growing = [(c, d) for c, d in changed if plan.grown_only(d)]
    other = [(c, d) for c, d in changed if not plan.grown_only(d)]
    if rerun_changed:
        for c, _ in changed:
            shutil.rmtree(folder / c.id)
        return prints, grown
    if other:
        shown = "; ".join(f"{c.id} ({plan.show(d)})" for c, d in other[:3])
        more = f"; and {len(other) - 3} more" if len(other) > 3 else ""
        raise RLStudyError(
            f"study: {len(other)} started cell(s) were planned with other settings than the study "
            f"file gives now: {shown}{more}; train them again from scratch with --rerun-changed, "
            "or write the study to a new --out"
        )
    if growing and not grow:
        shown = "; ".join(
            f"{c.id} ({plan.show([x for x in d if x[0] in plan.GROWING])})" for c, d in growing[:3]
        )
        more = f"; and {len(growing) - 3} more" if len(growing) > 3 else ""
        raise RLStudyError(
            f"study: the budget grew for {len(growing)} started cell(s): {shown}{more}; --grow "
            "continues them from their checkpoints with schedules re-planned over the new total "
            "(not what a fresh run at that budget gives), --rerun-changed trains them again from scratch"
        )
    for c, _ in growing:
        old = plan.saved_plan(folder / c.id) or {}
        grown[c.id] = {"steps": old.get("train.total_steps"), "episodes": old.get("train.total_episodes")}
    return prints, grown


class Progress:
    """The live view: cells done / running / failed / pending and steps per second overall, as one
    line on standard error on every change of state and every ``every`` seconds."""

    def __init__(self, out: Path, cells: list[Cell], log: Callable[[str], None], every: float = 10.0) -> None:
        self.out, self.cells, self.log, self.every = out, cells, log, every
        self.start = time.time()
        self.base_steps = sum(steps_done(out / c.id) for c in cells)
        self.last = 0.0
        self.last_counts: dict[str, int] = {}

    def show(self, running: set[str], failed: set[str], done: set[str], force: bool = False) -> None:
        now = time.time()
        counts = {
            "done": len(done),
            "running": len(running),
            "failed": len(failed),
            "pending": len(self.cells) - len(done) - len(running) - len(failed),
        }
        if not force and counts == self.last_counts and now - self.last < self.every:
            return
        self.last, self.last_counts = now, counts
        steps = sum(steps_done(self.out / c.id) for c in self.cells) - self.base_steps
        sps = steps / max(now - self.start, 1e-9)
        parts = " / ".join(f"{v} {k}" for k, v in counts.items())
        self.log(f"study: {parts} of {len(self.cells)} cells; {sps:,.0f} steps/s overall")


def run_study(
    study_file: str | Path | dict[str, Any],
    out: str | Path | None = None,
    backend: str = "local",
    workers: int | None = None,
    ray_address: str | None = None,
    scale: float | None = None,
    dry_run: bool = False,
    retries: int = 2,
    log: Callable[[str], None] | None = None,
    rerun_changed: bool = False,
    grow: bool = False,
    gpus_per_cell: float | None = None,
    only: list[str] | None = None,
    cells_per_worker: int | None = None,
) -> dict[str, Any]:
    """Train every cell of a study that is not done yet; returns ``{"out", "states": {id: state},
    "interrupted"}``. Running it again skips finished cells and resumes unfinished ones.

    ``out`` is made absolute against the current directory (Ray tasks run elsewhere). ``workers``:
    cells in flight at once (default: the cores this process may use locally; for Ray, the
    cluster's CPUs). ``gpus_per_cell`` (Ray only): GPUs each cell's task declares when the study's
    device is cuda (or auto on a cluster with GPUs); default 1, a fraction lets several cells share
    a GPU. ``only`` (``["env=MiniGrid-DoorKey-8x8-v0", "intrinsic=none,rnd"]``) trains just the cells
    matching every filter (``select_cells``) and returns their states alone; the others are left as
    they are. ``cells_per_worker`` (local backend): cells a worker process runs in turn before a fresh
    one takes its place (default: no limit; 1: a fresh process per cell). ``dry_run`` prints one line
    per cell and its budget and writes nothing. A started cell the study file now plans otherwise is refused unless ``rerun_changed`` (train it again from
    scratch) or, when only its budget grew, ``grow`` (continue it; see the module's docstring)."""
    say = log or (lambda line: print(line, file=sys.stderr))
    if backend not in ("local", "ray"):
        raise RLStudyError(f"unknown backend {backend!r}; use local or ray")
    if retries < 0:
        raise RLStudyError(f"--retries must be at least 0, got {retries}")
    if workers is not None and workers < 1:
        raise RLStudyError(f"--workers must be at least 1, got {workers}")
    if gpus_per_cell is not None:
        check_gpus_per_cell(gpus_per_cell, backend)
    study = load_study(study_file, scale=scale)
    factor = study.spec.scale if scale is None else scale
    folder = Path(out).expanduser() if out is not None else Path("studies") / study.spec.name
    folder = Path(os.path.abspath(folder))  # before any task sees it: a Ray worker runs elsewhere
    selected = select_cells(study.cells, only)
    if dry_run:
        width = max(len(c.id) for c in selected)
        for c in selected:
            budget = (
                f"{c.steps:>12,d} steps"
                if c.episodes is None
                else f"{c.episodes:,d} episodes (at most {c.steps:,d} steps)"
            )
            print(f"{c.id:{width}s}  {budget}  ({c.algo} on {c.env}, intrinsic {c.intrinsic}, seed {c.seed})")
        total = sum(c.steps for c in selected)
        episodes = sum(c.episodes or 0 for c in selected)
        what = (
            f"{total:,d} environment steps"
            if not episodes
            else f"{episodes:,d} episodes (at most {total:,d} steps)"
        )
        of = f" (of the study's {len(study.cells)}, by --only)" if only else ""
        print(f"{len(selected)} cells{of}, {what} in all (scale {factor:g}); nothing written")
        return {"out": str(folder), "states": {c.id: "pending" for c in selected}, "interrupted": False}
    folder.mkdir(parents=True, exist_ok=True)
    with take_study_lock(folder):
        check_leases(study, folder)
        prints, grown = check_drift(study, folder, rerun_changed, grow)
        write_study_files(study, folder, factor, prints)
        todo = [c for c in selected if cell_state(folder / c.id, c) != "done"]
        skipped = len(selected) - len(todo)
        if only:
            say(
                f"study: {len(selected)} of {len(study.cells)} cells chosen by --only; the others left as they are"
            )
        if skipped:
            say(f"study: {skipped} of {len(selected)} cells already done; skipping them")
        eval_spec = study.spec.eval.model_dump()
        if backend == "local":
            n = min(workers or default_workers(), max(1, len(todo)))
            # the cores divided among the workers, and never more threads than are free now (a busy
            # core makes a multi-threaded network many times slower than one thread: train/threads.py)
            threads = max(1, min(default_workers() // n, auto_threads(True)))
            launcher: Any = _LocalPool(n, cells_per_worker=cells_per_worker)
        else:
            launcher = _RayPool(ray_address, workers, study.spec.device, gpus_per_cell)
            threads = launcher.threads
            try:
                launcher.check_folder(folder)
            except BaseException:
                launcher.shut_down()
                raise
        extra = {
            c.id: {
                "fingerprint": prints[c.id],
                "driver_pid": os.getpid(),
                "driver_host": socket.gethostname(),
                "grown_from": grown.get(c.id),
            }
            for c in study.cells
        }
        interrupted = _drive(
            study,
            selected,
            folder,
            todo,
            launcher,
            eval_spec,
            cell_threads(study, threads),
            retries,
            say,
            extra,
        )
    states = {c.id: cell_state(folder / c.id, c) for c in selected}
    failed = [i for i, s in states.items() if s == "failed"]
    say(
        f"study {study.spec.name}: {sum(s == 'done' for s in states.values())} of {len(states)} cells done"
        + (f", {len(failed)} failed ({', '.join(failed)})" if failed else "")
        + (" (interrupted: run the same command again to continue)" if interrupted else "")
    )
    return {"out": str(folder), "states": states, "interrupted": interrupted}


def _drive(
    study: Study,
    chosen: list[Cell],
    out: Path,
    todo: list[Cell],
    launcher: Any,
    eval_spec: dict[str, Any],
    threads: dict[str, int],
    retries: int,
    say: Callable[[str], None],
    extra: dict[str, dict[str, Any]],
) -> bool:
    """Keep ``launcher.capacity`` cells in flight; retry a dead or failed cell up to ``retries``
    times; on SIGINT / SIGTERM / SIGHUP ask every running cell to stop and wait for them. ``chosen``:
    the cells this run is about (``--only``), of which ``todo`` are not done yet."""
    pending = list(todo)
    running: dict[str, Any] = {}
    tries: dict[str, int] = {}
    done = {c.id for c in chosen if c not in todo}
    failed: set[str] = set()
    view = Progress(out, chosen, say)
    stop: dict[str, int | None] = {"signal": None}

    def on_signal(signum: int, frame: Any) -> None:
        if stop["signal"] is None:
            stop["signal"] = signum
            say(f"study: {signal.Signals(signum).name}: stopping; each running cell saves a checkpoint")
            for cell_id, handle in running.items():
                launcher.stop(handle, out / cell_id)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        launcher.start_up()
        while running or (pending and stop["signal"] is None):
            while pending and len(running) < launcher.capacity and stop["signal"] is None:
                cell = pending.pop(0)
                tries[cell.id] = tries.get(cell.id, 0) + 1
                args = (
                    dict(cell.as_dict(), **extra[cell.id], submitted=time.time()),
                    str(out),
                    study.base,
                    eval_spec,
                    threads[cell.id],
                )
                running[cell.id] = launcher.submit(args, cell.as_dict(), threads[cell.id])
                view.show(set(running), failed, done, force=True)
            for cell_id, code in launcher.finished(running):
                del running[cell_id]
                cell = study.find(cell_id)
                run_dir = out / cell_id
                if code == 0:
                    done.add(cell_id)
                    continue
                if code == HELD:
                    say(f"study: {cell_id} is run by another process; left to it")
                    failed.add(cell_id)
                    continue
                if stop["signal"] is not None:
                    continue  # stopped on request (a cell still starting may die of the signal); resumes next time
                status = read_status(run_dir)
                error = status.get("error") if code == 1 else _death(code)
                if code != 1:
                    write_status(
                        run_dir, state="failed", error=error, errors=[*status.get("errors", []), error]
                    )
                if tries[cell_id] <= retries and stop["signal"] is None:
                    say(f"study: {cell_id} failed ({error}); retry {tries[cell_id]} of {retries}")
                    pending.insert(0, cell)
                else:
                    say(f"study: {cell_id} failed: {error}")
                    failed.add(cell_id)
            view.show(set(running), failed, done)
            time.sleep(0.2)
        view.show(set(), failed, done, force=True)
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        launcher.shut_down()
    return stop["signal"] is not None


def _death(code: int | None) -> str:
    if code is None:
        return "the worker was lost"
    if code < 0:
        try:
            return f"worker process died ({signal.Signals(-code).name})"
        except ValueError:
            return f"worker process died (signal {-code})"
    if code > 128:
        try:
            return f"worker process stopped ({signal.Signals(code - 128).name})"
        except ValueError:
            pass
    return f"worker process exited with code {code}"


def _worker_main(conn: Any, parent: int, entry: Callable[..., int] = run_cell) -> None:
    """A local worker process that runs cells (or a search's trials) in turn: it receives one job's
    ``args`` at a time over ``conn`` and answers with ``entry(*args)``'s exit code, until it is sent
    None. Each job builds its agent afresh and seeds every stream itself (``create`` / ``load``), so
    what it computes does not depend on the jobs this process ran before (tested against a fresh
    process per cell). Its own process group, so a terminal's Ctrl-C reaches only the study; it dies
    with the driver. A SIGINT between jobs (the study stopping) makes it answer the next job it is
    handed with 130 instead of running it."""
    os.setpgrp()
    _die_with_parent(parent)
    stop = {"asked": False}

    def between_jobs(signum: int, frame: Any) -> None:
        stop["asked"] = True

    while True:
        signal.signal(signal.SIGINT, between_jobs)
        try:
            args = conn.recv()
        except (EOFError, OSError):
            return
        if args is None:
            return
        signal.signal(signal.SIGINT, signal.default_int_handler)
        try:
            code = 130 if stop["asked"] else entry(*args)
        except KeyboardInterrupt:  # asked to stop before the job's own handlers were in place
            code = 130
        except SystemExit as e:  # a job that exits takes its worker with it
            conn.send((e.code if isinstance(e.code, int) else 1, False))
            return
        conn.send((code, True))


class _Worker:
    def __init__(self, ctx: Any, entry: Callable[..., int]) -> None:
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(
            target=_worker_main, args=(child, os.getpid(), entry), name="rlstudy-worker"
        )
        self.process.start()
        child.close()
        self.jobs = 0


class _LocalPool:
    """N local worker processes (spawned), each running cells (or, with a search's ``entry``, trials)
    one after another; ``cells_per_worker`` (None: no limit) retires a worker after that many and
    starts a fresh one (1: a fresh process per cell). A worker that dies takes only its current cell
    with it (recorded as the cell's failure) and is replaced."""

    def __init__(
        self, capacity: int, entry: Callable[..., int] = run_cell, cells_per_worker: int | None = None
    ) -> None:
        import multiprocessing

        if cells_per_worker is not None and cells_per_worker < 1:
            raise RLStudyError(f"--cells-per-worker must be at least 1, got {cells_per_worker}")
        self.capacity = capacity
        self.entry = entry
        self.cells_per_worker = cells_per_worker
        self.ctx = multiprocessing.get_context("spawn")
        self.idle: list[_Worker] = []

    def start_up(self) -> None:
        pass

    def submit(self, args: tuple[Any, ...], cell: dict[str, Any], threads: int = 1) -> Any:
        worker = self.idle.pop() if self.idle else _Worker(self.ctx, self.entry)
        worker.conn.send(args)
        worker.jobs += 1
        return worker

    def finished(self, running: dict[str, Any]) -> list[tuple[str, int | None]]:
        out: list[tuple[str, int | None]] = []
        for cell_id, worker in list(running.items()):
            code: int | None
            goes_on = False
            if worker.conn.poll():
                try:
                    answer, goes_on = worker.conn.recv()
                    code = int(answer)
                except (EOFError, OSError):
                    code = None
            elif not worker.process.is_alive():
                code = None
            else:
                continue
            if code is not None and goes_on and not self._retire(worker):
                self.idle.append(worker)
            else:
                worker.process.join(timeout=30)
                if code is None:
                    code = worker.process.exitcode
                worker.conn.close()
            out.append((cell_id, code))
        return out

    def _retire(self, worker: _Worker) -> bool:
        """True (and the worker told to exit) when it has run its share of cells."""
        if self.cells_per_worker is None or worker.jobs < self.cells_per_worker:
            return False
        with contextlib.suppress(OSError):
            worker.conn.send(None)
        return True

    def stop(self, handle: Any, run_dir: Path) -> None:
        if handle.process.is_alive() and handle.process.pid is not None:
            os.kill(handle.process.pid, signal.SIGINT)

    def shut_down(self) -> None:
        for worker in self.idle:
            with contextlib.suppress(OSError):
                worker.conn.send(None)
        for worker in self.idle:
            worker.process.join(timeout=30)
            if worker.process.is_alive():
                worker.process.terminate()
            worker.conn.close()
        self.idle = []


def check_gpus_per_cell(value: float, backend: str) -> None:
    """``--gpus-per-cell``: Ray's own rule, a fraction of one GPU (several cells share it) or a whole
    number of GPUs; only the Ray backend declares GPUs."""
    if backend != "ray":
        raise RLStudyError("--gpus-per-cell is for the ray backend (local cells share the machine's GPUs)")
    if not (0 < value <= 1 or (value >= 1 and float(value).is_integer())):
        raise RLStudyError(
            f"--gpus-per-cell must be a fraction in (0, 1] or a whole number of GPUs, got {value:g}"
        )


def _ray_cell(args: tuple[Any, ...]) -> int:
    cell = args[0]
    _wait_for_earlier_attempt(Path(args[1]) / cell["id"] / LEASE, cell)
    return run_cell(*args)


def _wait_for_earlier_attempt(path: Path, cell: dict[str, Any], wait_s: float = ORPHAN_WAIT_S) -> None:
    """A retry may start while the attempt the driver wrote off (its node lost to Ray) still holds
    the cell's lease in a worker process of this host that is stopping. The driver retries only an
    attempt it has written off, so a live holder on this host that works for this same driver is
    such an attempt: wait for it to go (up to ``wait_s``) rather than refuse the cell as held. A
    holder of another driver is refused by ``run_cell``; one on another host is waited for there
    until its heartbeat stops (``lease.acquire``'s ``wait_remote_s``)."""
    me = (cell.get("driver_pid"), cell.get("driver_host"), socket.gethostname())
    deadline = time.time() + wait_s
    while time.time() < deadline:
        info = lease.read_lease(path)
        if info is None or info["state"] == "stale":
            return
        if (info.get("driver_pid"), info.get("driver_host"), info.get("host")) != me:
            return
        time.sleep(0.2)


def ray_resources(
    nodes: list[dict[str, Any]], workers: int | None, device: str, gpus_per_cell: float | None
) -> tuple[int, int, float]:
    """(cells in flight, torch threads of an image-observation cell, GPUs per cell) on the alive
    nodes of ``ray.nodes()``. A task must fit on one node: threads never exceed the largest node's
    CPUs (nor ``MAX_THREADS``, as locally), while the cells in flight default to the CPUs of all
    nodes together. A vector-observation cell takes one thread (``cell_threads``) and each task
    declares the threads its cell uses."""
    alive = [n for n in nodes if n.get("Alive", n.get("alive", False))]
    cpus = [float(n.get("Resources", {}).get("CPU", 0.0)) for n in alive]
    gpus = [float(n.get("Resources", {}).get("GPU", 0.0)) for n in alive]
    largest, total = int(max(cpus, default=0.0)), int(sum(cpus))
    if largest < 1:
        raise RLStudyError(
            "the Ray cluster has no node with a whole CPU to run a cell on; start its nodes with "
            "`ray start ... --num-cpus N`"
        )
    capacity = workers or total
    threads = max(1, min(largest, total // capacity, MAX_THREADS))
    gpu = 0.0
    if device == "cuda" or (device == "auto" and (gpus_per_cell is not None or sum(gpus) > 0)):
        gpu = 1.0 if gpus_per_cell is None else float(gpus_per_cell)
        if not any(c >= 1 and g >= gpu for c, g in zip(cpus, gpus, strict=True)):
            most = max((g for c, g in zip(cpus, gpus, strict=True) if c >= 1), default=0.0)
            raise RLStudyError(
                f"the study's cells run on CUDA (device {device}, {gpu:g} GPU per cell) but no node of "
                f"the Ray cluster has a CPU and {gpu:g} GPU(s) (the most beside a CPU: {most:g}); start "
                "GPU nodes, lower --gpus-per-cell, or write `device: cpu` in the study file"
            )
    elif gpus_per_cell is not None:
        raise RLStudyError(
            f"--gpus-per-cell {gpus_per_cell:g}: the study's cells run on the CPU (device {device}); "
            "write `device: cuda` (or auto) in the study file to run them on GPUs"
        )
    return capacity, threads, gpu


class _RayPool:
    """Each cell a Ray task declaring the CPUs its cell uses (its torch threads) and, when the
    study's device runs cells on CUDA, its GPUs; ``max_calls=1`` gives every cell a fresh worker
    process. Retries are the study's, from the cell's checkpoint, so a worker that dies counts once
    whichever way it died."""

    CHECK_S = 120.0
    """How long the check that every node sees the study folder waits for the nodes' answers."""

    def __init__(
        self,
        address: str | None,
        workers: int | None,
        device: str,
        gpus_per_cell: float | None = None,
        entry: Callable[[tuple[Any, ...]], int] | None = None,
    ) -> None:
        """``entry``: the task, called with the submitted arguments as one tuple (default
        ``_ray_cell``, a study's cell)."""
        try:
            import ray
        except ImportError:
            raise RLStudyError(
                "the ray backend needs Ray: pip install -c constraints.txt -e '.[ray]'"
            ) from None
        self.ray = ray
        self.address = address
        self._started_here = False
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if address is not None:
                ray.init(address=address, **kwargs)
            else:
                ray.init(**kwargs)
            self._started_here = True
        try:
            self.capacity, self.threads, self.gpus = ray_resources(
                ray.nodes(), workers, device, gpus_per_cell
            )
        except BaseException:
            self.shut_down()
            raise
        task = _ray_cell if entry is None else entry
        self.remote = ray.remote(num_cpus=1, num_gpus=self.gpus, max_calls=1, max_retries=0)(task)

    def task_options(self, threads: int) -> dict[str, Any]:
        """The resources a cell's task declares: its torch threads as CPUs, and the study's GPUs."""
        return {"num_cpus": threads, "num_gpus": self.gpus}

    def check_folder(self, folder: Path, read_as: Path | None = None) -> None:
        """Before any cell starts: a marker with a random token written into the study folder, read
        back by one small task pinned to each alive node; a node that cannot read it is named in one
        line (the folder must be on storage every node mounts at the same path). ``read_as``: where
        the nodes look for the folder (default ``folder``; a test points it elsewhere)."""
        import uuid

        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        ray = self.ray
        token = uuid.uuid4().hex
        marker = folder / f".nodes-see-{token}"
        marker.write_text(token)

        def sees(path: str, token: str) -> bool:  # shipped by value: the probe imports no torch
            try:
                with open(path) as f:
                    return f.read() == token
            except OSError:
                return False

        probe = ray.remote(num_cpus=0, max_retries=0)(sees)
        where = str((read_as if read_as is not None else folder) / marker.name)
        refs: dict[Any, dict[str, Any]] = {}
        try:
            for node in ray.nodes():
                if node.get("Alive"):
                    strategy = NodeAffinitySchedulingStrategy(node["NodeID"], soft=False)
                    refs[probe.options(scheduling_strategy=strategy).remote(where, token)] = node
            blind: list[str] = []
            ready, late = ray.wait(list(refs), num_returns=len(refs), timeout=self.CHECK_S)
            for ref, node in refs.items():
                name = f"{node.get('NodeManagerAddress')} (node {str(node['NodeID'])[:12]})"
                if ref in late:
                    blind.append(f"{name}, which did not answer within {self.CHECK_S:g} s")
                    continue
                try:
                    seen = bool(ray.get(ref))
                except ray.exceptions.RayError as e:
                    blind.append(f"{name}, which could not run the check ({type(e).__name__})")
                    continue
                if not seen:
                    blind.append(name)
            for ref in late:
                with contextlib.suppress(ray.exceptions.RayError, ValueError):
                    ray.cancel(ref, force=True)
        finally:
            marker.unlink(missing_ok=True)
        if blind:
            more = f" and {len(blind) - 1} other node(s)" if len(blind) > 1 else ""
            raise RLStudyError(
                f"study folder {folder} is not visible from Ray node {blind[0]}{more}: the study folder "
                "must be on storage every node mounts at the same path (NFS, or the same mount on each "
                "node); give --out that path"
            )

    def start_up(self) -> None:
        pass

    def submit(self, args: tuple[Any, ...], cell: dict[str, Any], threads: int = 1) -> Any:
        return self.remote.options(**self.task_options(threads)).remote(args)

    def finished(self, running: dict[str, Any]) -> list[tuple[str, int | None]]:
        refs = list(running.values())
        if not refs:
            return []
        ready, _ = self.ray.wait(refs, num_returns=len(refs), timeout=0.1)
        by_ref = {r: k for k, r in running.items()}
        out = []
        for ref in ready:
            cell_id = by_ref[ref]
            try:
                code: int | None = int(self.ray.get(ref))
            except self.ray.exceptions.RayError:
                code = None  # the worker died or was lost
            out.append((cell_id, code))
        return out

    def stop(self, handle: Any, run_dir: Path) -> None:
        status = read_status(run_dir)
        if status.get("host") == socket.gethostname() and status.get("pid"):
            try:
                os.kill(int(status["pid"]), signal.SIGINT)
                return
            except OSError:
                pass
        self.ray.cancel(handle)

    def shut_down(self) -> None:
        if self._started_here:
            self.ray.shutdown()
            self._started_here = False


def _alive(status: dict[str, Any]) -> bool:
    if status.get("host") != socket.gethostname() or not status.get("pid"):
        return True  # another node's process: trust its status
    try:
        os.kill(int(status["pid"]), 0)
    except OSError:
        return False
    return True


def study_rows(out: str | Path) -> list[dict[str, Any]]:
    """One row per cell: id, state, steps, budget, last_eval (mean return of the final evaluation,
    else of the newest periodic one), error."""
    folder = Path(out)
    rows = []
    for c in read_cells(folder)["cells"]:
        run_dir = folder / c["id"]
        status = read_status(run_dir)
        state = status.get("state", "pending")
        if state == "done" and not reached(status, int(c["steps"]), c.get("episodes")):
            state = "interrupted"
        if state == "running" and not _alive(status):
            state = "stopped"  # its process is gone: the next `rlstudy study` resumes it
        last: float | None = None
        if status.get("final_eval"):
            last = float(status["final_eval"]["mean_return"])
        else:
            row = _last_row(run_dir / "evals.csv")
            if row is not None:
                last = float(row["mean_return"])
        rows.append(
            {
                "id": c["id"],
                "state": state,
                "steps": steps_done(run_dir),
                "budget": int(c["steps"]),
                "last_eval": last,
                "error": status.get("error") if state in ("failed", "stopped", "interrupted") else None,
            }
        )
    return rows


def status_table(out: str | Path) -> str:
    """``rlstudy study-status``: cell, state, steps done, last evaluation, error; then the counts."""
    rows = study_rows(out)
    width = max([len("cell")] + [len(r["id"]) for r in rows])
    lines = [f"{'cell':{width}s}  {'state':11s}  {'steps':>21s}  {'last eval':>10s}  error"]
    for r in rows:
        last = "-" if r["last_eval"] is None else f"{r['last_eval']:.2f}"
        steps = f"{r['steps']:,d}/{r['budget']:,d}"
        lines.append(f"{r['id']:{width}s}  {r['state']:11s}  {steps:>21s}  {last:>10s}  {r['error'] or ''}")
    counts = {s: sum(r["state"] == s for r in rows) for s in (*STATES, "stopped")}
    lines.append(", ".join(f"{v} {k}" for k, v in counts.items() if v) + f" of {len(rows)} cells")
    return "\n".join(lines)
