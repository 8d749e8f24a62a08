"""The search: ``rlstudy tune`` (a driver asking Optuna for trials and running each in a worker),
resumable after any kill, and ``rlstudy tune-status``.

The out folder holds ``tune.yaml`` (the tune file as read: base config absolute, the target number
of trials, the storage), ``tune.db`` (the Optuna store, unless the file or ``--storage`` names
another), ``tune.lock`` (the driver's lease), one folder per trial, ``best/`` (the best config per
env as a file ``rlstudy train --config`` takes, and ``best.json``), ``holdout/`` (the best config,
and the base config, trained on fresh seeds: two study folders) and ``report/``.

A trial folder (``trials/NNNN``, NNNN the trial's number) is a study folder of the trial's runs
(``cells.json``, one run directory per seed and env at ``ENV/ALGO-IM/sSEED`` with its
``status.json``), so ``rlstudy study-status`` reads it too, plus its own ``status.json`` (state,
values, value, the value after each evaluation, error, wall time) and ``lease.json`` while a worker
runs it.

The driver holds ``tune.lock`` and asks Optuna for a trial (the sampler draws every value of the
space at once) whenever a worker is free and fewer trials are finished or in flight than the target;
each trial runs in a process of its own (locally, the study runner's pool; on Ray, its tasks), which
trains the trial's runs side by side, one evaluation interval at a time, reports the trial's value
after each evaluation (aggregated over its runs as the objective) to the store and asks the pruner
whether to go on, and at the end tells the store the trial's score. A worker killed mid-trial never
tells: the driver (or, after the driver itself was killed, the next ``rlstudy tune``) fails the trial,
marked ``requeued``, and enqueues its values again as a new trial (``retry_of``), so no trial is lost
and none counts twice. A worker that dies while its driver runs is retried so up to ``retries``
times on the same values, then counted as failed; a run that raises (a non-finite loss, say) fails
its trial, which counts. A trial is never resumed from a checkpoint: it starts again.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from rlstudy.agent import create
from rlstudy.errors import RLStudyError
from rlstudy.io.logging import read_csv
from rlstudy.runconfig.load import build_config, dump_config, env_imports
from rlstudy.study import lease, plan
from rlstudy.study.runner import (
    ORPHAN_WAIT_S,
    _death,
    _LocalPool,
    _RayPool,
    default_workers,
    image_obs,
    reached,
    read_status,
    run_leased,
    run_study,
    take_study_lock,
    write_status,
    write_study_files,
)
from rlstudy.study.spec import _slug, budget_for, flow
from rlstudy.study.stats import iqm
from rlstudy.train.threads import auto_threads
from rlstudy.tuning import store as st
from rlstudy.tuning.report import write_tune_report
from rlstudy.tuning.spec import TRIAL_PINS, Tune, load_tune, parse_param

if TYPE_CHECKING:
    from optuna.trial import FrozenTrial

LEASE = "lease.json"
LOCK = "tune.lock"
TUNE_FILE = st.TUNE_FILE
BEST = "best"
HOLDOUT = "holdout"


# --- a trial's score -------------------------------------------------------------------------------
def run_score(tune: Tune, env: str, evals: list[float], final: float | None) -> float | None:
    """One run's score under the objective: its final evaluation (``final``; before the end, its
    newest periodic one) or the mean of its periodic evaluations (``auc``), normalised with several
    envs; None when there is nothing to score yet."""
    if tune.spec.objective.score == "auc":
        value = float(np.mean(evals)) if evals else None
    else:
        value = final if final is not None else (evals[-1] if evals else None)
    if value is None:
        return None
    rng = tune.score_range(env)
    return rng.normalise(value) if rng is not None else value


def aggregate(tune: Tune, scores: list[float]) -> float:
    """The objective's aggregate (IQM or mean) over a trial's runs."""
    return iqm(scores) if tune.spec.objective.aggregate == "iqm" else float(np.mean(scores))


def _evals(run_dir: Path) -> list[tuple[int, float]]:
    return [(int(r["global_step"]), float(r["mean_return"])) for r in read_csv(run_dir / "evals.csv")]


# --- one trial, in its own process -------------------------------------------------------------------
def run_trial(job: dict[str, Any], out: str, threads: int) -> int:
    """Run one trial to its end, pruned or complete, and tell the store (0); 128 + signal when stopped
    by one, untold (the driver asks its values again); ``HELD`` when another live process holds it."""
    folder = Path(out)
    tdir = st.trial_dir(folder, int(job["number"]))
    return run_leased(
        tdir / LEASE, job, f"tune: trial {job['number']}", threads,
        lambda: _run_trial(job, folder, tdir, threads), trial=job["number"],
    )  # fmt: skip


def _ray_trial(args: tuple[Any, ...]) -> int:
    return run_trial(*args)


def _run_trial(job: dict[str, Any], folder: Path, tdir: Path, threads: int) -> int:
    optuna = st.optuna_module()
    started = time.time()
    tune = load_tune(folder / TUNE_FILE, check=False)
    spec = tune.spec
    number = int(job["number"])
    common = {"pid": os.getpid(), "host": socket.gethostname(), "threads": threads}
    write_status(tdir, state="running", **common)
    store = st.open_store(
        job["url"], job["study"], st.make_sampler(spec.sampler), st.make_pruner(spec.pruner)
    )
    trial = optuna.trial.Trial(store.study, store.trial_id(number))
    study = tune.trial_study(f"{spec.name}-trial-{number}", dict(job["params"]))
    write_study_files(study, tdir, 1.0)
    agents: dict[str, Any] = {}
    cells = {c.id: c for c in study.cells}
    reported: list[dict[str, Any]] = []

    def close_all() -> None:
        for a in agents.values():
            a.close()
        agents.clear()

    def runs(final: dict[str, float] | None = None) -> dict[str, dict[str, Any]]:
        out: dict[str, dict[str, Any]] = {}
        for cid, c in cells.items():
            rows = _evals(tdir / cid)
            values = [v for _, v in rows]
            out[cid] = {
                "env": c.env,
                "seed": c.seed,
                "steps": agents[cid].global_step if cid in agents else None,
                "final": None if final is None else final.get(cid),
                "auc": float(np.mean(values)) if values else None,
                "last_eval": values[-1] if values else None,
            }
        return out

    def value_now(final: dict[str, float] | None = None) -> float | None:
        scores = []
        for cid, c in cells.items():
            rows = _evals(tdir / cid)
            score = run_score(tune, c.env, [v for _, v in rows], None if final is None else final[cid])
            if score is not None:
                scores.append(score)
        return aggregate(tune, scores) if scores else None

    def finish(state: str, value: float | None, **fields: Any) -> int:
        wall = time.time() - started
        for key, v in (("wall_s", wall), ("threads", threads), ("evals", [r["steps"] for r in reported])):
            trial.set_user_attr(key, v)
        for key, v in fields.items():
            if key in ("pruned_at", "error", "runs"):
                trial.set_user_attr(key, v)
        write_status(tdir, state=state, value=value, wall_s=wall, intermediate=reported, **common, **fields)
        return 0

    try:
        for c in study.cells:
            agents[c.id] = create(
                c.algo,
                c.env,
                config=tune.base,
                overrides=[*c.overrides, *TRIAL_PINS, f"train.torch_threads={threads}"],
                seed=c.seed,
                total_steps=c.steps,
                run_dir=tdir / c.id,
                quiet=True,
                overwrite=True,
            )
            write_status(tdir / c.id, state="running", steps=0, id=c.id, attempt=1)
        every = spec.eval.every
        top = max(c.steps for c in study.cells)
        bounds = [top] if every is None else [*range(every, top + 1, every)]
        if not bounds or bounds[-1] != top:
            bounds.append(top)
        for k, until in enumerate(bounds, start=1):
            for cid, c in cells.items():
                a = agents[cid]
                if not reached({"steps": a.global_step, "episodes": a.episodes}, c.steps, c.episodes):
                    a.train(until=min(until, c.steps), until_episodes=c.episodes)
                write_status(tdir / cid, steps=a.global_step, episodes=a.episodes)
                if a.stop_signal is not None:
                    for other in cells:
                        write_status(tdir / other, state="interrupted")
                    write_status(tdir, state="interrupted", wall_s=time.time() - started)
                    close_all()
                    return 128 + int(a.stop_signal)
            if every is None or until == top:
                continue  # the last one is scored by the final evaluation
            value = value_now()
            if value is None:
                continue
            trial.report(value, k)
            reported.append({"eval": k, "steps": until, "value": value})
            write_status(tdir, intermediate=reported)
            if trial.should_prune():
                for cid in cells:
                    write_status(tdir / cid, state="pruned", steps=agents[cid].global_step)
                done = runs()
                close_all()
                finish("pruned", value, pruned_at=k, runs=done)
                store.study.tell(trial, state=optuna.trial.TrialState.PRUNED)
                return 0
        final: dict[str, float] = {}
        for cid, a in agents.items():
            ev = spec.eval
            result = a.evaluate(ev.episodes, deterministic=ev.deterministic, save=True)
            final[cid] = float(result["mean_return"])
            write_status(
                tdir / cid,
                state="done",
                steps=a.global_step,
                episodes=a.episodes,
                final_eval={"path": f"eval/eval_step{result['global_step']}.json", "mean_return": final[cid]},
            )
        value = value_now(final)
        done = runs(final)
        close_all()
        if value is None or not np.isfinite(value):
            raise RLStudyError(f"the trial's score is not a number ({value})")
        finish("complete", value, runs=done)
        store.study.tell(trial, value)
        return 0
    except KeyboardInterrupt:
        close_all()
        write_status(tdir, state="interrupted", wall_s=time.time() - started)
        return 130
    except Exception as e:  # the run's error fails the trial, which counts (its values are the cause)
        line = f"{type(e).__name__}: {e}".splitlines()[0]
        (tdir / "error.txt").write_text(traceback.format_exc())
        close_all()
        finish("failed", None, error=line)
        store.study.tell(trial, state=optuna.trial.TrialState.FAIL)
        return 0


# --- the driver --------------------------------------------------------------------------------------
def search_plan(tune: Tune) -> dict[str, Any]:
    """What the search computes, key by key: the objective, seeds and space, and each env's resolved
    run config without the trial's values (budget and protocol included). A store that holds a
    search planned otherwise is refused (no silent drift)."""
    s = tune.spec
    out: dict[str, Any] = {
        "algo": s.algo,
        "env": tune.envs,
        "seeds": tune.seeds,
        "objective.score": s.objective.score,
        "objective.aggregate": s.objective.aggregate,
    }
    out.update({f"space.{p.key}": p.text() for p in tune.params})
    study = tune.trial_study(s.name, None, seeds=tune.seeds[:1])
    for c in study.cells:
        out.update({f"{c.env}: {k}": v for k, v in plan.plan_of(c.as_dict(), tune.base).items()})
    return json.loads(json.dumps(out, default=str))


def _check_plan(tune: Tune, store: st.Store) -> None:
    now = search_plan(tune)
    old = store.study.user_attrs.get("plan")
    if old is None:
        store.study.set_user_attr("plan", now)
        return
    diff = plan.changes(old, now)
    if diff:
        raise RLStudyError(
            f"tune: the store {store.url} holds search {store.name!r} planned otherwise than the tune file "
            f"gives now: {plan.show(diff)}; write the search to a new --out (or another storage)"
        )


def _check_folder(tune: Tune, folder: Path) -> None:
    path = folder / TUNE_FILE
    if not path.is_file():
        return
    try:
        name = (yaml.safe_load(path.read_text()) or {}).get("name")
    except (OSError, yaml.YAMLError):
        return
    if name != tune.spec.name:
        raise RLStudyError(
            f"tune: {folder} holds search {name!r}, not {tune.spec.name!r}; write this one to another --out"
        )


def _recorded_storage(folder: Path) -> str | None:
    """The storage an earlier run of this folder's search named (``--storage``), if any."""
    try:
        return (yaml.safe_load((folder / TUNE_FILE).read_text()) or {}).get("storage")
    except (OSError, yaml.YAMLError, AttributeError):
        return None


def _write_tune_file(tune: Tune, folder: Path, n: int, storage: str | None) -> None:
    data = tune.spec.model_dump(mode="json")
    data.update(config=tune.base, trials=n, storage=storage)
    tmp = folder / f".{TUNE_FILE}.tmp"
    tmp.write_text(yaml.safe_dump(data, sort_keys=False))
    tmp.replace(folder / TUNE_FILE)


def _requeue(store: st.Store, folder: Path, t: FrozenTrial, why: str, deaths: int) -> None:
    """Fail a trial whose worker never told its end, and ask its values again as a new trial."""
    optuna = st.optuna_module()
    store.set_attr(t.number, "requeued", why)
    store.study.tell(t.number, state=optuna.trial.TrialState.FAIL, skip_if_finished=True)
    store.study.enqueue_trial(dict(t.params), user_attrs={"retry_of": t.number, "deaths": deaths})
    tdir = st.trial_dir(folder, t.number)
    if tdir.is_dir():
        write_status(tdir, state="re-asked", error=why)


def _recover(store: st.Store, folder: Path, say: Callable[[str], None]) -> None:
    """Trials of this folder left running by a driver that is gone: wait for their workers (which die
    with their driver, stopping) and ask their values again."""
    mine = [
        t for t in store.trials() if t.state.name == "RUNNING" and t.user_attrs.get("folder") == str(folder)
    ]
    held = []
    for t in mine:
        try:
            lease.wait_or_raise(st.trial_dir(folder, t.number) / LEASE, ORPHAN_WAIT_S)
        except lease.LeaseHeld as e:
            held.append(f"trial {t.number} ({e})")
    if held:
        raise RLStudyError(
            f"tune: {len(held)} trial(s) are still run by another process: {'; '.join(held[:3])}; "
            "wait for them or stop them, then run the search again"
        )
    for t in mine:
        _requeue(store, folder, t, "its driver stopped mid-trial", int(t.user_attrs.get("deaths", 0)))
    if mine:
        say(f"tune: {len(mine)} trial(s) were running when the search stopped; their values are asked again")


def _values_text(tune: Tune, params: dict[str, Any]) -> str:
    return ", ".join(f"{k.split('.')[-1]} {_short(v)}" for k, v in tune.values(params).items())


def _short(v: Any) -> str:
    return f"{v:.3g}" if isinstance(v, float) else flow(v)


def run_tune(
    tune_file: str | Path | dict[str, Any],
    out: str | Path | None = None,
    trials: int | None = None,
    workers: int | None = None,
    backend: str = "local",
    timeout: float | None = None,
    ray_address: str | None = None,
    storage: str | None = None,
    dry_run: bool = False,
    retries: int = 2,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Search until ``trials`` trials (default the file's) are finished, resuming whatever a killed
    run left, then write the best config, re-evaluate it on held-out seeds and write the report.
    Returns ``{"out", "trials": {state: count}, "finished", "target", "best", "holdout",
    "interrupted", "timed_out"}``. ``timeout``: seconds after which no new trial starts (running ones
    finish). ``dry_run`` prints the plan and writes nothing."""
    say = log or (lambda line: print(line, file=sys.stderr))
    if backend not in ("local", "ray"):
        raise RLStudyError(f"unknown backend {backend!r}; use local or ray")
    for flag, value, low in (("--trials", trials, 1), ("--workers", workers, 1), ("--retries", retries, 0)):
        if value is not None and value < low:
            raise RLStudyError(f"{flag} must be at least {low}, got {value}")
    if timeout is not None and timeout <= 0:
        raise RLStudyError(f"--timeout must be positive seconds, got {timeout:g}")
    tune = load_tune(tune_file)
    spec = tune.spec
    n = trials if trials is not None else spec.trials
    folder = Path(os.path.abspath(Path(out).expanduser() if out is not None else Path("tunes") / spec.name))
    url_given = storage or spec.storage or _recorded_storage(folder)
    url = st.storage_url(folder, url_given)
    if dry_run:
        _dry_run(tune, n, folder, url)
        return {"out": str(folder), "target": n, "dry_run": True}
    st.optuna_module()  # one line before anything is written when Optuna is missing
    if url_given:
        st.open_storage(url)  # a URL that cannot be opened: one line, before the folder is made
    folder.mkdir(parents=True, exist_ok=True)
    with take_study_lock(folder, LOCK, "tune"):
        _check_folder(tune, folder)
        store = st.open_store(
            url, spec.name, st.make_sampler(spec.sampler), st.make_pruner(spec.pruner), create=True
        )
        _check_plan(tune, store)
        store.study.sampler = st.make_sampler(spec.sampler, offset=len(store.trials()))
        _write_tune_file(tune, folder, n, url_given)
        store.study.set_user_attr("trials", n)
        _recover(store, folder, say)
        left = max(0, n - st.finished(store.trials()))
        interrupted, timed_out = False, False
        if not left:
            say(f"tune {spec.name}: {n - left} of {n} trials already finished")
        else:
            if backend == "local":
                k = min(workers or default_workers(), left)
                threads = max(1, min(default_workers() // k, auto_threads(True)))
                launcher: Any = _LocalPool(k, entry=run_trial)
            else:
                launcher = _RayPool(ray_address, workers, spec.device, entry=_ray_trial)
                threads = launcher.threads
                try:
                    launcher.check_folder(folder)
                except BaseException:
                    launcher.shut_down()
                    raise
            cache: dict[str, bool] = {}
            images = any(image_obs(e, cache, env_imports(tune.base, spec.set, spec.algo)) for e in tune.envs)
            say(
                f"tune {spec.name}: {n - left} of {n} trials finished; running {left} more, "
                f"{launcher.capacity} at a time"
            )
            interrupted, timed_out = _search(
                tune, store, folder, n, launcher, threads if images else 1, timeout, retries, say
            )
        result: dict[str, Any] = {
            "out": str(folder),
            "target": n,
            "interrupted": interrupted,
            "timed_out": timed_out,
        }
        if not interrupted:
            result.update(_finish(tune, store, folder, backend, workers, ray_address, say))
            interrupted = any(v.get("interrupted") for v in (result.get("holdout") or {}).values())
            result["interrupted"] = interrupted
        trials_now = store.trials()
        result.update(trials=st.counts(trials_now), finished=st.finished(trials_now))
        if interrupted:
            say(f"tune {spec.name}: interrupted; run the same command again to continue")
        elif timed_out and result["finished"] < n:
            say(
                f"tune {spec.name}: stopped by --timeout with {result['finished']} of {n} trials finished; "
                "run the same command again to continue"
            )
        return result


def _search(
    tune: Tune,
    store: st.Store,
    folder: Path,
    n: int,
    launcher: Any,
    threads: int,
    timeout: float | None,
    retries: int,
    say: Callable[[str], None],
) -> tuple[bool, bool]:
    """Keep ``launcher.capacity`` trials in flight until ``n`` are finished; on SIGINT / SIGTERM /
    SIGHUP ask every running trial to stop and wait for them. Returns (interrupted, timed out)."""
    optuna = st.optuna_module()
    running: dict[int, Any] = {}
    stop: dict[str, int | None] = {"signal": None}
    started = time.time()
    driver = {"driver_pid": os.getpid(), "driver_host": socket.gethostname()}

    def on_signal(signum: int, frame: Any) -> None:
        if stop["signal"] is None:
            stop["signal"] = signum
            say(f"tune: {signal.Signals(signum).name}: stopping; running trials are asked again next time")
            for number, handle in running.items():
                launcher.stop(handle, st.trial_dir(folder, number))

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    timed_out = False
    try:
        launcher.start_up()
        while True:
            trials = store.trials()
            elsewhere = sum(
                t.state.name == "RUNNING" and t.user_attrs.get("folder") != str(folder) for t in trials
            )
            if timeout is not None and time.time() - started >= timeout and not timed_out:
                timed_out = True
                say(f"tune: --timeout {timeout:g} s reached; no new trial starts")
            while (
                stop["signal"] is None
                and not timed_out
                and len(running) < launcher.capacity
                and st.finished(trials) + len(running) + elsewhere < n
            ):
                trial = store.study.ask(tune.distributions())
                trial.set_user_attr("folder", str(folder))
                number = trial.number
                tdir = st.trial_dir(folder, number)
                if tdir.exists():  # a folder left by an earlier store of this folder's search
                    shutil.rmtree(tdir)
                tdir.mkdir(parents=True)
                retry = trial.user_attrs.get("retry_of")
                write_status(
                    tdir, state="running", number=number, params=tune.values(trial.params), retry_of=retry
                )
                job = {
                    "number": number,
                    "params": dict(trial.params),
                    "url": store.url,
                    "study": store.name,
                    **driver,
                }
                again = f", again the values of trial {retry}" if retry is not None else ""
                say(f"tune: trial {number} started ({_values_text(tune, trial.params)}{again})")
                running[number] = launcher.submit(
                    (job, str(folder), threads), {"id": f"trial-{number}"}, threads
                )
            for number, code in launcher.finished(running):
                del running[number]
                t = store.storage.get_trial(store.trial_id(number))
                if t.state.name == "RUNNING":  # its worker never told: stopped or dead mid-trial
                    if stop["signal"] is not None:
                        _requeue(store, folder, t, "stopped mid-trial", int(t.user_attrs.get("deaths", 0)))
                        say(f"tune: trial {number} stopped mid-trial; its values are asked again next time")
                        continue
                    status = read_status(st.trial_dir(folder, number))
                    why = status.get("error") if code == 1 and status.get("error") else _death(code)
                    deaths = int(t.user_attrs.get("deaths", 0)) + 1
                    if deaths <= retries:
                        _requeue(store, folder, t, str(why), deaths)
                        say(
                            f"tune: trial {number} died ({why}); its values are asked again ({deaths} of {retries})"
                        )
                        continue
                    store.set_attr(number, "error", str(why))
                    store.study.tell(number, state=optuna.trial.TrialState.FAIL, skip_if_finished=True)
                    write_status(st.trial_dir(folder, number), state="failed", error=why)
                    t = store.storage.get_trial(store.trial_id(number))
                say(_outcome(tune, store, t, n))
            done = st.finished(store.trials())
            if not running and (stop["signal"] is not None or timed_out or done >= n):
                break
            time.sleep(0.2)
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        launcher.shut_down()
    return stop["signal"] is not None, timed_out


def _outcome(tune: Tune, store: st.Store, t: FrozenTrial, n: int) -> str:
    trials = store.trials()
    b = st.best(trials)
    best = f"best {b.value:.2f} (trial {b.number})" if b is not None else "none complete yet"
    tail = f"; {best}; {st.finished(trials)} of {n} trials"
    state = st.state_of(t)
    if state == "complete":
        return f"tune: trial {t.number} scored {t.value:.2f}{tail}"
    if state == "pruned":
        at = t.user_attrs.get("pruned_at")
        shown = f" ({t.value:.2f})" if t.value is not None else ""
        return f"tune: trial {t.number} pruned after evaluation {at}{shown}{tail}"
    return (
        f"tune: trial {t.number} {state}: {t.user_attrs.get('error') or t.user_attrs.get('requeued')}{tail}"
    )


# --- after the search: the best config, held out, and the report -------------------------------------
def best_config_text(tune: Tune, t: FrozenTrial | None, env: str, note: str) -> str:
    """A config file of trial ``t``'s values (None: the base config alone) on ``env``, fully resolved,
    as ``rlstudy train --config`` takes it."""
    params = dict(t.params) if t is not None else None
    cfg = build_config(
        tune.spec.algo,
        env,
        tune.base,
        tune.best_config_overrides(params),
        total_steps=_budget(tune, env),
        seed=tune.holdout_seeds[0] if tune.holdout_seeds else 0,
    )
    return note + dump_config(cfg)


def _budget(tune: Tune, env: str) -> int:
    return budget_for(tune.spec.budget, env, 1.0)


def _finish(
    tune: Tune,
    store: st.Store,
    folder: Path,
    backend: str,
    workers: int | None,
    ray_address: str | None,
    say: Callable[[str], None],
) -> dict[str, Any]:
    trials = store.trials()
    b = st.best(trials)
    if b is None:
        say(f"tune {tune.spec.name}: no trial completed ({st.counts(trials)}); no best config")
        write_tune_report(folder)
        return {"best": None, "holdout": None}
    dest = folder / BEST
    dest.mkdir(exist_ok=True)
    files = {}
    what = f"IQM over {len(tune.seeds)} seed(s)" if tune.spec.objective.aggregate == "iqm" else "mean"
    for env in tune.envs:
        note = (
            f"# The best config of search {tune.spec.name}: trial {b.number}, score {b.value:.4g} "
            f"({tune.spec.objective.score}, {what}), values {_values_text(tune, b.params)}.\n"
            f"# rlstudy train --config {dest / (_slug(env) + '.yaml')}\n"
        )
        path = dest / f"{_slug(env)}.yaml"
        path.write_text(best_config_text(tune, b, env, note))
        files[env] = str(path)
    best = {
        "trial": b.number,
        "value": b.value,
        "params": tune.values(b.params),
        "overrides": tune.overrides(b.params),
        "files": files,
    }
    (dest / "best.json").write_text(json.dumps(best, indent=2))
    say(f"tune {tune.spec.name}: best trial {b.number}, {b.value:.2f}: {_values_text(tune, b.params)}")
    holdout = None
    if tune.holdout_seeds:
        holdout = run_holdout(tune, folder, b, backend, workers, ray_address, say)
        best["holdout"] = holdout
        (dest / "best.json").write_text(json.dumps(best, indent=2))
    write_tune_report(folder)
    say(f"tune {tune.spec.name}: best config in {dest}; report in {folder / 'report'}")
    return {"best": best, "holdout": holdout}


def run_holdout(
    tune: Tune,
    folder: Path,
    b: FrozenTrial,
    backend: str,
    workers: int | None,
    ray_address: str | None,
    say: Callable[[str], None],
) -> dict[str, Any]:
    """The best trial's config (and, with ``holdout.baseline``, the base config) trained on the
    held-out seeds by the study runner (resumable as any study; a new best retrains its folder):
    ``{variant: {"trial", "scores": {env: {seed: final return}}, "states"}}``."""
    variants: list[tuple[str, dict[str, Any] | None]] = [("best", dict(b.params))]
    if tune.spec.holdout.baseline:
        variants.append(("default", None))
    out: dict[str, Any] = {}
    for name, params in variants:
        data = tune.study_data(f"{tune.spec.name}-holdout-{name}", tune.holdout_seeds, params, checkpoints=10)
        where = folder / HOLDOUT / name
        say(f"tune: the {name} config on the held-out seeds {flow(tune.holdout_seeds)} -> {where}")
        result = run_study(
            data,
            out=where,
            backend=backend,
            workers=workers,
            ray_address=ray_address,
            log=say,
            rerun_changed=True,
        )
        scores: dict[str, dict[int, float]] = {}
        for cell in json.loads((where / "cells.json").read_text())["cells"]:
            status = read_status(where / cell["id"])
            if status.get("final_eval"):
                scores.setdefault(cell["env"], {})[int(cell["seed"])] = float(
                    status["final_eval"]["mean_return"]
                )
        out[name] = {
            "trial": b.number if params is not None else None,
            "folder": str(where),
            "scores": scores,
            "states": result["states"],
            "interrupted": result["interrupted"],
        }
        if result["interrupted"]:
            break
    return out


def _dry_run(tune: Tune, n: int, folder: Path, url: str) -> None:
    s = tune.spec
    study = tune.trial_study(s.name, None)
    per = tune.steps_per_trial()
    envs = ", ".join(tune.envs)
    print(
        f"search {s.name}: {s.algo} on {envs}; {n} trials of {len(study.cells)} run(s) "
        f"(seeds {flow(tune.seeds)}), {per:,d} environment steps a trial at most"
    )
    agg = "IQM" if s.objective.aggregate == "iqm" else "mean"
    score = "final evaluation" if s.objective.score == "final" else "mean of the periodic evaluations (auc)"
    print(f"  objective: {agg} over the trial's runs of each run's {score}")
    print(f"  sampler {s.sampler.name} (seed {s.sampler.seed}); pruner {s.pruner.name}")
    for p in tune.params:
        print(f"  space {p.key}: {p.text()}")
    hold = len(tune.holdout_seeds) * sum(_budget(tune, e) for e in tune.envs)
    variants = 2 if s.holdout.baseline else 1
    if tune.holdout_seeds:
        print(
            f"  held out: the best config{' and the base config' if variants == 2 else ''} on seeds "
            f"{flow(tune.holdout_seeds)}, {variants * hold:,d} environment steps"
        )
    print(
        f"at most {n * per + variants * hold:,d} environment steps in all; out {folder}; store {url}; "
        "nothing written"
    )


# --- status --------------------------------------------------------------------------------------------
def trial_rows(folder: str | Path) -> list[dict[str, Any]]:
    """One row per trial: number, state, value, evaluations reported, retry_of, values (as config
    values), error."""
    spec, store = st.read_search(folder)
    params = {k: parse_param(k, v) for k, v in spec.space.items()}
    rows = []
    for t in store.trials():
        rows.append(
            {
                "trial": t.number,
                "state": st.state_of(t),
                "value": t.value,
                "evals": len(t.intermediate_values),
                "retry_of": t.user_attrs.get("retry_of"),
                "params": {k: params[k].value(v) if k in params else v for k, v in t.params.items()},
                "error": t.user_attrs.get("error") or t.user_attrs.get("requeued"),
            }
        )
    return rows


def status_table(folder: str | Path) -> str:
    """``rlstudy tune-status``: trial, state, value, evaluations, values, error; then the counts and
    the best trial."""
    spec, store = st.read_search(folder)
    trials = store.trials()
    keys = list(spec.space)
    lines = [f"{'trial':>5s}  {'state':9s}  {'value':>10s}  {'evals':>5s}  values  error"]
    for r in trial_rows(folder):
        value = "-" if r["value"] is None else f"{r['value']:.2f}"
        values = ", ".join(f"{k.split('.')[-1]} {_short(r['params'][k])}" for k in keys if k in r["params"])
        again = f" (again {r['retry_of']})" if r["retry_of"] is not None else ""
        lines.append(
            f"{r['trial']:>5d}  {r['state']:9s}  {value:>10s}  {r['evals']:>5d}  {values}{again}  {r['error'] or ''}".rstrip()
        )
    target = store.study.user_attrs.get("trials", spec.trials)
    counts = st.counts(trials)
    b = st.best(trials)
    line = ", ".join(f"{v} {k}" for k, v in sorted(counts.items())) or "no trials"
    lines.append(f"{line}; {st.finished(trials)} of {target} trials finished")
    if b is not None:
        lines.append(f"best: trial {b.number}, {b.value:.2f}")
    return "\n".join(lines)
