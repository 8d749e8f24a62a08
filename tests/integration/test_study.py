"""Study files and the local runner: strict reading, grid expansion, skipping finished cells, and an
interrupted study (one worker killed, then the whole study stopped) finishing bit for bit equal to an
uninterrupted one."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

import rlstudy
from rlstudy.cli import main
from rlstudy.io.logging import read_csv
from rlstudy.runconfig.load import load_run_config
from rlstudy.study.runner import read_status, status_table, study_rows
from rlstudy.study.spec import load_study

ROOT = Path(__file__).resolve().parents[2]
SMOKE = ROOT / "studies" / "smoke.yaml"
SHIPPED = sorted((ROOT / "studies").glob("*.yaml"))


def write_study(tmp_path: Path, **changes: object) -> Path:
    data = yaml.safe_load(SMOKE.read_text())
    for key, value in changes.items():
        node = data
        *parents, last = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    "change, words",
    [
        ({"grdi": {}}, ["unknown study key grdi", "did you mean 'grid'"]),
        ({"eval.episods": 3}, ["unknown study key eval.episods", "'episodes'"]),
        ({"grid.env": ["Pendulum-v1"]}, ["incompatible", "Pendulum-v1/dqn-none/s0", "Discrete"]),
        ({"config": "thesiss"}, ["'thesiss'", "did you mean 'thesis'"]),
        ({"budget.steps": -5}, ["budget.steps", "-5"]),
        ({"budget.env": {"CartPole-v1": -1}}, ["CartPole-v1", "-1"]),
        ({"grid.intrinsic": ["curiosty"]}, ["CartPole-v1/ppo-curiosty/s0", "unknown intrinsic method"]),
        ({"grid.algo": ["ppo", "dqm"]}, ["unknown algorithm 'dqm'", "'dqn'"]),
        ({"exclude": [{"algorithm": "dqn"}]}, ["unknown exclude key 'algorithm'", "'algo'"]),
    ],
)
def test_bad_study_file_one_line_exit_2_nothing_written(tmp_path, capsys, change, words) -> None:
    path = write_study(tmp_path, **change)
    out = tmp_path / "out"
    assert main(["study", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("rlstudy: error: ")
    for w in words:
        assert w in err, err
    assert not out.exists()


def test_grid_expansion_ids_budgets_exclude_scale_and_pinned_protocol(tmp_path) -> None:
    path = write_study(
        tmp_path,
        **{
            "grid.env": ["CartPole-v1", "Acrobot-v1"],
            "grid.seeds": [3, 7],
            "grid.params": {"algo.gamma": [0.9, 0.99]},
            "budget": {"steps": 1000, "env": {"Acrobot-v1": 3000}},
            "exclude": [{"algo": "dqn", "env": "Acrobot-v1"}, {"seed": 7, "algo.gamma": 0.9}],
            "eval": {"every": 500, "episodes": 4, "deterministic": False, "envs": 2},
        },
    )
    study = load_study(path, scale=0.5)
    ids = study.ids()
    assert ids[0] == "CartPole-v1/ppo-none-gamma=0.9/s3"
    assert "Acrobot-v1/ppo-none-gamma=0.99/s7" in ids
    assert not any(i.startswith("Acrobot-v1/dqn") for i in ids)
    assert not any("gamma=0.9/s7" in i for i in ids)
    assert len(ids) == len(set(ids)) == (2 * 2 * 2 - 2) + (1 * 2 * 2 - 1)
    assert load_study(path, scale=0.5).ids() == ids  # stable
    steps = {c.env: c.steps for c in study.cells}
    assert steps == {"CartPole-v1": 500, "Acrobot-v1": 1500}
    # the pinned protocol wins over PPO's defaults; the resolved config sits beside the cell's run
    cell = study.find("Acrobot-v1/ppo-none-gamma=0.99/s7")
    out = tmp_path / "run"
    agent = rlstudy.create(
        cell.algo,
        cell.env,
        overrides=list(cell.overrides),
        seed=cell.seed,
        total_steps=cell.steps,
        run_dir=out,
        quiet=True,
    )
    agent.close()
    cfg = load_run_config(out / "config.yaml")
    assert (cfg.train.eval_every, cfg.train.eval_episodes, cfg.train.eval_envs) == (250, 4, 2)
    assert cfg.train.eval_deterministic is False
    assert (cfg.train.seed, cfg.train.total_steps, cfg.algo.gamma) == (7, 1500, 0.99)
    assert cfg.intrinsic.name == "none"


def test_shipped_studies_read_and_dry_run_writes_nothing(tmp_path, capsys) -> None:
    assert {p.name for p in SHIPPED} >= {"smoke.yaml", "thesis_im_atari.yaml", "algorithms_walkers.yaml"}
    thesis = load_study(ROOT / "studies" / "thesis_im_atari.yaml", check=False)
    assert len({c.group for c in thesis.cells}) == 18 and len(thesis.cells) == 54
    assert {c.episodes for c in thesis.cells} == {100_000}  # the thesis's own budget, in episodes
    minatar = load_study(ROOT / "studies" / "thesis_im_minatar.yaml", check=False)
    assert len({c.group for c in minatar.cells}) == 32 and len(minatar.cells) == 160
    out = tmp_path / "dry"
    assert main(["study", str(SMOKE), "--dry-run", "--out", str(out), "--scale", "0.5"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 5 and "1,024 steps" in lines[0] and lines[0].startswith("CartPole-v1/ppo-none/s0")
    assert not out.exists()


# --- the local runner --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def smoke_study(tmp_path_factory) -> Path:
    """The smoke study run once, uninterrupted, with 2 local workers."""
    out = tmp_path_factory.mktemp("study") / "smoke"
    result = rlstudy.run_study(SMOKE, out=out, workers=2, log=lambda line: None)
    assert set(result["states"].values()) == {"done"}, result
    return out


def cell_dirs(out: Path) -> list[Path]:
    return [out / c["id"] for c in json.loads((out / "cells.json").read_text())["cells"]]


def test_smoke_study_then_rerun_trains_nothing(smoke_study, capsys) -> None:
    dirs = cell_dirs(smoke_study)
    assert len(dirs) == 4
    before = {
        d: ((d / "checkpoints" / "final" / "meta.json").stat().st_mtime_ns, read_status(d)) for d in dirs
    }
    for d in dirs:
        status = read_status(d)
        assert status["state"] == "done" and status["steps"] == 2048
        assert status["attempt"] == 1, status["errors"]
        final = json.loads((d / status["final_eval"]["path"]).read_text())
        assert final["episodes"] == 3 and final["global_step"] == 2048
        # where the cell's time went: every part measured, and together within its wall time
        timing = status["timing"]
        assert set(timing) == {"spawn_s", "setup_s", "train_s", "loop_s", "final_eval_s"}, timing
        assert all(v > 0 for v in timing.values()), timing
        assert timing["train_s"] < timing["loop_s"]  # the loop also evaluates and checkpoints
        assert timing["setup_s"] + timing["loop_s"] + timing["final_eval_s"] <= status["wall_s"] + 0.01
    assert main(["study", str(SMOKE), "--out", str(smoke_study), "--workers", "2"]) == 0
    assert "4 of 4 cells already done" in capsys.readouterr().err
    for d in dirs:
        assert (d / "checkpoints" / "final" / "meta.json").stat().st_mtime_ns == before[d][0]
        assert read_status(d) == before[d][1]
    table = status_table(smoke_study)
    assert table.splitlines()[-1] == "4 done of 4 cells"
    assert [r["state"] for r in study_rows(smoke_study)] == ["done"] * 4


def comparable(run_dir: Path) -> dict[str, object]:
    """Everything a cell computed, less wall-clock columns."""

    def rows(name: str) -> list[dict[str, str]]:
        return [
            {k: v for k, v in r.items() if k not in ("wall_time_s", "sps")} for r in read_csv(run_dir / name)
        ]

    status = read_status(run_dir)
    final = json.loads((run_dir / status["final_eval"]["path"]).read_text())
    return {
        "updates": rows("updates.csv"),
        "episodes": rows("episodes.csv"),
        "evals": rows("evals.csv"),
        "final": {k: final[k] for k in ("returns", "lengths", "action_counts", "global_step")},
    }


def test_interrupted_study_resumes_bit_for_bit(smoke_study, tmp_path) -> None:
    out = tmp_path / "interrupted"
    cmd = [sys.executable, "-m", "rlstudy", "study", str(SMOKE), "--out", str(out), "--workers", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    killed = None
    deadline = time.time() + 60
    while killed is None and time.time() < deadline and proc.poll() is None:
        for d in cell_dirs(out) if (out / "cells.json").exists() else []:
            status = read_status(d)
            ckpts = list((d / "checkpoints").glob("step_*")) if (d / "checkpoints").exists() else []
            if status.get("state") == "running" and ckpts and not (d / "checkpoints" / "final").exists():
                os.kill(int(status["pid"]), signal.SIGKILL)  # one worker dies mid-cell
                killed = d
                break
        time.sleep(0.02)
    assert killed is not None, "no cell was caught mid-run"
    # the study retries that cell from its checkpoint; then Ctrl-C stops the whole study
    deadline = time.time() + 60
    while read_status(killed).get("attempt", 1) < 2 and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "died (SIGKILL)" in err and "interrupted" in err
    stopped = [read_status(d).get("state") for d in cell_dirs(out)]
    assert "interrupted" in stopped or None in stopped, stopped  # some cell left to finish
    assert main(["study", str(SMOKE), "--out", str(out), "--workers", "2"]) == 0
    assert read_status(killed)["attempt"] >= 2
    for ref, got in zip(cell_dirs(smoke_study), cell_dirs(out), strict=True):
        assert read_status(got)["state"] == "done"
        a, b = comparable(ref), comparable(got)
        assert a["updates"] and a == b, got


def test_cells_run_in_turn_by_one_worker_equal_fresh_processes(smoke_study, tmp_path) -> None:
    """A worker runs several cells one after another (the fixture's 2 workers ran its 4 cells, PPO and
    DQN mixed); each cell computes exactly what it computes in a process of its own."""
    pids = [read_status(d)["pid"] for d in cell_dirs(smoke_study)]
    assert len(set(pids)) < len(pids), pids  # some worker ran more than one cell
    fresh = tmp_path / "fresh"
    cmd = ["study", str(SMOKE), "--out", str(fresh), "--workers", "1", "--cells-per-worker", "1"]
    assert main(cmd) == 0
    assert len({read_status(d)["pid"] for d in cell_dirs(fresh)}) == len(pids)  # a process per cell
    for ref, got in zip(cell_dirs(smoke_study), cell_dirs(fresh), strict=True):
        a, b = comparable(ref), comparable(got)
        assert a["updates"] and a == b, got


def test_cells_per_worker_must_be_positive(tmp_path, capsys) -> None:
    assert main(["study", str(SMOKE), "--out", str(tmp_path / "s"), "--cells-per-worker", "0"]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err and "--cells-per-worker must be at least 1, got 0" in err[-1]


def test_failed_cell_is_recorded_and_the_rest_goes_on(tmp_path, capsys) -> None:
    """A cell that raises is retried, then recorded as failed with its error; the others finish."""
    path = write_study(
        tmp_path,
        **{
            "grid.algo": ["ppo"],
            "grid.seeds": 1,
            "budget.steps": 512,
            "grid.params": {"env.kwargs": [{}, {"bogus": 1}]},
        },
    )
    out = tmp_path / "out"
    code = main(["study", str(path), "--out", str(out), "--workers", "2", "--retries", "1"])
    err = capsys.readouterr().err
    assert code == 1
    rows = {r["id"]: r for r in study_rows(out)}
    bad = next(r for i, r in rows.items() if "bogus" in i)
    good = next(r for i, r in rows.items() if "bogus" not in i)
    assert good["state"] == "done" and good["steps"] == 512
    assert bad["state"] == "failed" and "bogus" in bad["error"]
    assert read_status(out / bad["id"])["attempt"] == 2
    assert len(read_status(out / bad["id"])["errors"]) == 2
    assert "retry 1 of 1" in err
    assert "1 failed" in status_table(out)
    shutil.rmtree(out)


# --- no silent drift, no double runs -----------------------------------------------------------
def one_cell(tmp_path: Path, smoke_study: Path, **changes: object) -> tuple[Path, Path, Path]:
    """A one-cell study (PPO, seed 0) whose folder already holds the smoke study's finished cell."""
    path = write_study(tmp_path, **{"grid.algo": ["ppo"], "grid.seeds": 1, **changes})
    out = tmp_path / "out"
    cell = out / "CartPole-v1" / "ppo-none" / "s0"
    shutil.copytree(smoke_study / "CartPole-v1" / "ppo-none" / "s0", cell)
    return path, out, cell


def test_changed_study_file_is_refused_naming_cell_and_key_then_rerun_changed(
    smoke_study, tmp_path, capsys
) -> None:
    path, out, cell = one_cell(tmp_path, smoke_study, **{"eval.every": 512})
    before = read_status(cell)
    assert main(["study", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "CartPole-v1/ppo-none/s0" in err and "train.eval_every 1024 -> 512" in err, err
    assert "--rerun-changed" in err
    assert read_status(cell) == before and not (out / "cells.json").exists()
    assert main(["study", str(path), "--out", str(out), "--rerun-changed"]) == 0
    status = read_status(cell)
    assert status["attempt"] == 1 and status["state"] == "done"
    assert [int(r["global_step"]) for r in read_csv(cell / "evals.csv")] == [512, 1024, 1536, 2048]
    cells = json.loads((out / "cells.json").read_text())["cells"]
    assert status["fingerprint"] == cells[0]["fingerprint"]
    capsys.readouterr()
    assert main(["study", str(path), "--out", str(out)]) == 0  # the same file again: nothing to do
    assert "1 of 1 cells already done" in capsys.readouterr().err


def test_grown_budget_is_an_explicit_choice(smoke_study, tmp_path, capsys) -> None:
    path, out, cell = one_cell(tmp_path, smoke_study, **{"budget.steps": 3072})
    assert main(["study", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "budget grew" in err and "train.total_steps 2048 -> 3072" in err and "--grow" in err, err
    assert main(["study", str(path), "--out", str(out), "--grow"]) == 0
    status = read_status(cell)
    assert (
        status["state"] == "done"
        and status["steps"] == 3072
        and status["grown_from"] == [{"steps": 2048, "episodes": None}]
    )
    assert load_run_config(cell / "config.yaml").train.total_steps == 3072


def test_second_driver_and_live_cell_lease_are_refused(smoke_study, tmp_path, capsys) -> None:
    """Another live process holding the study folder, or one cell, is named; nothing runs twice."""
    from rlstudy.study import lease

    path, out, cell = one_cell(tmp_path, smoke_study)
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        for lock, words in ((out / "study.lock", "is being run by"), (cell / "lease.json", "still run by")):
            lock.write_text(json.dumps({"pid": holder.pid, "host": os.uname().nodename, "token": "x"}))
            assert lease.read_lease(lock)["state"] == "live"
            assert main(["study", str(path), "--out", str(out)]) == 2
            err = capsys.readouterr().err
            assert words in err and f"pid {holder.pid}" in err, err
            lock.unlink()
    finally:
        holder.kill()
        holder.wait()
    # the holder is gone: its lease is stale and taken over (the finished cell is then skipped)
    (cell / "lease.json").write_text(json.dumps({"pid": holder.pid, "host": os.uname().nodename}))
    assert main(["study", str(path), "--out", str(out)]) == 0
    assert "1 of 1 cells already done" in capsys.readouterr().err


def start_and_catch_mid_cell(out: Path, study: Path = SMOKE) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "rlstudy", "study", str(study), "--out", str(out), "--workers", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline and proc.poll() is None:
        for d in cell_dirs(out) if (out / "cells.json").exists() else []:
            ckpts = list((d / "checkpoints").glob("step_*")) if (d / "checkpoints").exists() else []
            if (
                read_status(d).get("state") == "running"
                and ckpts
                and not (d / "checkpoints" / "final").exists()
            ):
                return proc
        time.sleep(0.02)
    proc.kill()
    raise AssertionError("no cell was caught mid-run")


def test_driver_killed_then_rerun_at_once_no_double_run_bit_for_bit(smoke_study, tmp_path) -> None:
    """kill -9 of the driver: its workers stop with it (checkpoint saved), and a rerun started at
    once waits for them, then finishes every cell as the uninterrupted study did, row for row."""
    out = tmp_path / "killed"
    study = write_study(tmp_path, **{"grid.algo": ["ppo"], "grid.seeds": 1})
    proc = start_and_catch_mid_cell(out, study)
    workers = [int(read_status(d)["pid"]) for d in cell_dirs(out) if read_status(d).get("pid")]
    proc.kill()
    proc.wait()
    assert main(["study", str(study), "--out", str(out)]) == 0
    for pid in workers:  # none of the killed driver's workers is left running
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    (got,) = cell_dirs(out)
    for ref in [smoke_study / "CartPole-v1" / "ppo-none" / "s0"]:
        assert read_status(got)["state"] == "done" and read_status(got)["attempt"] == 2
        for name in ("evals.csv", "updates.csv"):
            steps = [r["global_step"] for r in read_csv(got / name)]
            assert len(steps) == len(set(steps)), (got, name)
        a, b = comparable(ref), comparable(got)
        assert a["updates"] and a == b, got
        assert not (got / "lease.json").exists()
    assert not (out / "study.lock").exists()


def test_sighup_stops_the_study_like_sigint(tmp_path) -> None:
    out = tmp_path / "hup"
    proc = start_and_catch_mid_cell(out, write_study(tmp_path, **{"grid.algo": ["ppo"], "grid.seeds": 1}))
    proc.send_signal(signal.SIGHUP)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "SIGHUP: stopping" in err
    states = {read_status(d).get("state") for d in cell_dirs(out)}
    assert "running" not in states, states


def test_workers_from_affinity_and_one_thread_for_vector_cells(monkeypatch) -> None:
    from rlstudy.study import runner

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2}, raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 64)
    assert runner.default_workers() == 3
    study = load_study(SMOKE, check=False)
    assert set(runner.cell_threads(study, 4).values()) == {1}


def test_budget_in_episodes_then_grown_by_episodes(tmp_path, capsys) -> None:
    """``budget: {episodes: N}``: a cell ends at N training episodes (its steps a cap); the thesis's
    "20 episodes, then improve to 100" is a grown episode budget, continued with --grow."""
    path = write_study(
        tmp_path, **{"grid.algo": ["dqn"], "grid.seeds": 1, "budget": {"steps": 5000, "episodes": 4}}
    )
    out = tmp_path / "out"
    assert main(["study", str(path), "--out", str(out)]) == 0
    (cell,) = cell_dirs(out)
    status = read_status(cell)
    assert status["state"] == "done" and 4 <= status["episodes"] < 4 + 8 and status["steps"] < 5000
    assert load_run_config(cell / "config.yaml").train.total_episodes == 4
    first = status["episodes"]
    path = write_study(
        tmp_path, **{"grid.algo": ["dqn"], "grid.seeds": 1, "budget": {"steps": 5000, "episodes": 9}}
    )
    assert main(["study", str(path), "--out", str(out)]) == 2
    assert "train.total_episodes 4 -> 9" in capsys.readouterr().err
    assert main(["study", str(path), "--out", str(out), "--grow"]) == 0
    status = read_status(cell)
    assert status["state"] == "done" and status["episodes"] >= 9 > first
    assert status["grown_from"] == [{"steps": 5000, "episodes": 4}]


def test_only_trains_the_chosen_cells_and_leaves_the_rest(tmp_path, capsys) -> None:
    """`--only KEY=V[,V]` runs the matching cells alone (exit 0 when they are done); a later run
    without it trains the rest and skips those; a filter that matches nothing is refused in one line."""
    path = write_study(tmp_path, **{"grid.algo": ["ppo", "dqn"], "grid.seeds": 2, "budget.steps": 512})
    out = tmp_path / "out"
    for bad, words in [
        (["--only", "algorithm=ppo"], ["unknown key 'algorithm'", "'algo'"]),
        (["--only", "algo=ppp"], ["no algo 'ppp'", "did you mean 'ppo'", "it has dqn, ppo"]),
        (["--only", "seed"], ["KEY=VALUE"]),
    ]:
        assert main(["study", str(path), "--out", str(out), *bad]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and all(w in err for w in words), err
        assert not out.exists()
    assert main(["study", str(path), "--out", str(out), "--only", "algo=ppo", "--only", "seed=1"]) == 0
    err = capsys.readouterr().err
    assert "1 of 4 cells chosen by --only" in err
    assert "0 done / 1 running / 0 failed / 0 pending of 1 cells" in err, (
        err
    )  # the live view counts the chosen
    states = {r["id"]: r["state"] for r in study_rows(out)}
    assert states.pop("CartPole-v1/ppo-none/s1") == "done"
    assert set(states.values()) == {"pending"} and len(states) == 3
    assert main(["study", str(path), "--out", str(out)]) == 0
    assert "1 of 4 cells already done" in capsys.readouterr().err
    assert {r["state"] for r in study_rows(out)} == {"done"}
