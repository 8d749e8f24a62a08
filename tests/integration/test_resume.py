"""Exact resume: a run killed after a checkpoint and resumed in a new process ends bit for bit where
the uninterrupted run ends; kill -9 at random moments never duplicates a log row."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

import rlstudy
from rlstudy.io.logging import read_csv

KILL_AFTER_CHECKPOINT = """
import os, sys
import rlstudy
from rlstudy.train.loop import Callback

run_dir, algo, env_id, total, every = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5])
extra = sys.argv[6:]
agent = rlstudy.create(algo, env_id, run_dir=run_dir, quiet=True, seed=1, total_steps=total,
                       overrides=[f"checkpoint.every_steps={every}", *extra])

class KillAfterCheckpoint(Callback):
    deadline = None

    def on_checkpoint(self, trainer, tag, path):
        if self.deadline is None and tag.startswith("step_"):
            self.deadline = trainer.progress.global_step + every // 3   # train on past the checkpoint...

    def on_step(self, trainer, step):
        if self.deadline is not None and trainer.progress.global_step >= self.deadline:
            trainer.logger.flush()
            os._exit(9)                                                  # ...then die without saving

agent.train(callbacks=[KillAfterCheckpoint()])
"""

CASES = {
    "ppo": (4096, 2048, ["log.tensorboard=false", "train.eval_every=1024", "train.eval_episodes=2"]),
    "dqn": (
        2000,
        1000,
        [
            "log.tensorboard=false",
            "train.eval_every=500",
            "train.eval_episodes=2",
            "algo.learning_starts=200",
            "algo.train_freq=16",
            "algo.gradient_steps=4",
        ],
    ),
}


def final_params(run_dir: Path) -> dict[str, torch.Tensor]:
    state = torch.load(run_dir / "checkpoints" / "final" / "state.pt", weights_only=True)
    out = {}
    for net, sd in state["algo"]["nets"].items():
        for k, v in sd.items():
            out[f"{net}.{k}"] = v
    for opt, sd in state["algo"]["optim"].items():
        for pid, st in sd["state"].items():
            for k, v in st.items():
                out[f"{opt}.{pid}.{k}"] = v
    return out


def episode_rows(run_dir: Path) -> list[tuple[str, ...]]:
    return [
        (r["global_step"], r["episode"], r["env"], r["return"], r["length"])
        for r in read_csv(run_dir / "episodes.csv")
    ]


def update_rows(run_dir: Path) -> list[tuple[str, ...]]:
    return [
        tuple(v for k, v in r.items() if k not in ("wall_time_s", "sps"))
        for r in read_csv(run_dir / "updates.csv")
    ]


def eval_rows(run_dir: Path) -> list[tuple[str, ...]]:
    return [(r["global_step"], r["mean_return"]) for r in read_csv(run_dir / "evals.csv")]


CASES["rainbow"] = (
    2000,
    1000,
    [
        *CASES["dqn"][2],
        "algo.prioritized=true",
        "algo.n_step=3",
        "algo.noisy=true",
        "algo.dueling=true",
        "algo.double=true",
    ],
)


CASES["sac"] = (
    1200,
    600,
    ["log.tensorboard=false", "train.eval_every=300", "train.eval_episodes=1", "algo.learning_starts=200"],
)
# gSDE: noise matrices drawn every 3 steps, so a rollout of 128 ends part-way through a draw's life;
# 2 envs, so Pendulum's 200-step episodes end past the checkpoint before the kill. Normalised
# observations: this case also guards that a resumed run's first env reset (whose observations the
# checkpoint's replace) no longer adds to the normaliser's statistics, which made every resume with
# env.normalize_obs drift from the uninterrupted run.
CASES["ppo-sde"] = (
    2048,
    1024,
    [
        "log.tensorboard=false",
        "env.num_envs=2",
        "env.normalize_obs=true",
        "train.eval_every=512",
        "train.eval_episodes=2",
        "train.eval_deterministic=false",
        "algo.n_steps=128",
        "algo.sde=true",
        "algo.sde_sample_freq=3",
    ],
)
# SAC with gSDE: acting matrices redrawn every 3 steps and at every train_freq boundary (every 7
# steps), so the checkpoint at 600 falls part-way through a matrix's life and must hold it; sampled
# evaluations act with matrices of their own (``outside_training``).
CASES["sac-sde"] = (
    1200,
    600,
    [
        "log.tensorboard=false",
        "train.eval_every=300",
        "train.eval_episodes=1",
        "train.eval_deterministic=false",
        "algo.learning_starts=200",
        "algo.train_freq=7",
        "algo.gradient_steps=2",
        "algo.sde=true",
        "algo.sde_sample_freq=3",
    ],
)
ALGO = {"ppo": "ppo", "dqn": "dqn", "rainbow": "dqn", "sac": "sac", "ppo-sde": "ppo", "sac-sde": "sac"}
ENV = {"sac": "Pendulum-v1", "ppo-sde": "Pendulum-v1", "sac-sde": "Pendulum-v1"}


@pytest.mark.parametrize("case", ["ppo", "dqn", "rainbow", "sac", "ppo-sde", "sac-sde"])
def test_killed_and_resumed_equals_uninterrupted(tmp_path: Path, case: str) -> None:
    total, every, extra = CASES[case]
    algo, env_id = ALGO[case], ENV.get(case, "CartPole-v1")
    whole = rlstudy.create(
        algo,
        env_id,
        run_dir=tmp_path / "whole",
        quiet=True,
        seed=1,
        total_steps=total,
        overrides=[f"checkpoint.every_steps={every}", *extra],
    )
    whole.train()
    whole.close()

    cut = tmp_path / "cut"
    p = subprocess.run(
        [sys.executable, "-c", KILL_AFTER_CHECKPOINT, str(cut), algo, env_id, str(total), str(every), *extra],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 9, p.stderr
    assert not (cut / "checkpoints" / "final").exists()
    assert int(read_csv(cut / "episodes.csv")[-1]["global_step"]) > every  # rows past the checkpoint exist
    p = subprocess.run(
        [sys.executable, "-m", "rlstudy", "resume", str(cut), "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    assert "not for the episodes in flight" not in p.stderr

    a, b = final_params(tmp_path / "whole"), final_params(cut)
    assert a.keys() == b.keys() and len(a) > 6
    for k in a:
        assert torch.equal(a[k], b[k]), k
    assert episode_rows(tmp_path / "whole") == episode_rows(cut)
    assert update_rows(tmp_path / "whole") == update_rows(cut)
    assert eval_rows(tmp_path / "whole") == eval_rows(cut)


def test_kill_9_at_random_moments_then_resume(tmp_path: Path) -> None:
    run = tmp_path / "run"
    args = [
        "train",
        "dqn",
        "CartPole-v1",
        "--steps",
        "6000",
        "--run-dir",
        str(run),
        "--quiet",
        "--checkpoint-every",
        "500",
        "--set",
        "log.tensorboard=false",
        "--set",
        "train.eval_every=null",
        "--set",
        "algo.learning_starts=200",
        "--set",
        "algo.train_freq=16",
        "--set",
        "algo.gradient_steps=2",
    ]
    rng = random.Random(0)
    cmd = [sys.executable, "-m", "rlstudy", *args]
    for attempt in range(3):
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        # wait until a checkpoint exists beyond the last one, then kill at a random moment
        deadline = time.time() + 120
        while time.time() < deadline and not (run / "checkpoints" / "latest").exists():
            time.sleep(0.05)
        time.sleep(rng.uniform(0.2, 1.5))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        if attempt == 0:
            cmd = [sys.executable, "-m", "rlstudy", "resume", str(run), "--quiet"]
        if (run / "checkpoints" / "final").exists():
            break
    p = subprocess.run(
        [sys.executable, "-m", "rlstudy", "resume", str(run), "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    rows = read_csv(run / "episodes.csv")
    keys = [(r["global_step"], r["episode"]) for r in rows]
    assert len(keys) == len(set(keys)), "duplicated episode rows"
    assert [int(r["episode"]) for r in rows] == list(range(1, len(rows) + 1))
    steps = [int(r["global_step"]) for r in read_csv(run / "updates.csv")]
    assert steps == sorted(steps) and len(steps) == len(set(steps))
    assert int(rows[-1]["global_step"]) <= 6000
    assert (run / "checkpoints" / "final").exists()


def test_sigterm_saves_and_says_how_to_resume(tmp_path: Path) -> None:
    run = tmp_path / "run"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "rlstudy",
            "train",
            "ppo",
            "CartPole-v1",
            "--steps",
            "10000000",
            "--run-dir",
            str(run),
            "--quiet",
            "--set",
            "log.tensorboard=false",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 60
    while time.time() < deadline and not (run / "updates.csv").exists():
        time.sleep(0.05)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert f"rlstudy resume {run}" in err
    assert out.strip().splitlines()[-1] == str(run)
    latest = (run / "checkpoints" / "latest").read_text()
    assert latest.startswith("step_")
    agent = rlstudy.load(run)
    assert agent.global_step == int(latest.removeprefix("step_")) > 0
    agent.close()


def test_enospc_during_save_keeps_previous_checkpoint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import errno

    from rlstudy.errors import RLStudyError
    from rlstudy.io import checkpoint

    agent = rlstudy.create(
        "ppo",
        "CartPole-v1",
        run_dir=tmp_path / "run",
        quiet=True,
        overrides=["log.tensorboard=false", "train.eval_every=null", "checkpoint.every_steps=512"],
    )
    agent.train(600)
    good = (tmp_path / "run" / "checkpoints" / "latest").read_text()
    real_save = torch.save

    def full_disk(obj, f, *a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(checkpoint.torch, "save", full_disk)
    with pytest.raises(RLStudyError, match="disk full.*previous checkpoint is intact"):
        agent.train(1000)
    monkeypatch.setattr(checkpoint.torch, "save", real_save)
    agent.close()
    ck = tmp_path / "run" / "checkpoints"
    assert (ck / "latest").read_text() == good
    assert not [p for p in ck.iterdir() if p.name.startswith(".tmp")]
    again = rlstudy.load(tmp_path / "run")
    assert again.global_step >= 512
    again.close()


def test_checkpoint_from_before_sample_time_nstep_resumes(tmp_path: Path) -> None:
    """Checkpoints written while n-step sums were built when stored carry the trainer's pending
    steps (``nstep``) and a ``replay_horizon`` file: a 1-step run's resumes as before, both ignored;
    a replay of stored n-step sums cannot be taken apart again and is refused with one message."""
    import shutil

    import numpy as np

    from rlstudy.errors import RLStudyError

    # a 1-step, 1-env run, as every DQN run of that time was (old replays recorded no envs)
    over = ["log.tensorboard=false", "train.eval_every=null", "algo.learning_starts=100"]
    over += ["algo.n_step=1", "env.num_envs=1"]
    agent = rlstudy.create(
        "dqn", "CartPole-v1", run_dir=tmp_path / "new", quiet=True, seed=1, total_steps=300, overrides=over
    )
    agent.train()
    agent.close()
    shutil.copytree(tmp_path / "new", tmp_path / "old")
    ckpt = tmp_path / "old" / "checkpoints" / "final"
    state = torch.load(ckpt / "state.pt", weights_only=True)
    state["trainer"]["nstep"] = [[(torch.zeros(4), torch.tensor(0), 1.0)]]  # the old accumulator's state
    torch.save(state, ckpt / "state.pt")
    size = len(np.load(ckpt / "replay_rewards.npy"))
    np.save(ckpt / "replay_horizon.npy", np.ones(size, dtype=np.float32))
    (ckpt / "replay_env.npy").unlink()  # older replays did not record envs
    for run in ("new", "old"):
        rlstudy.load(tmp_path / run).train(until=600).close()
    a, b = final_params(tmp_path / "new"), final_params(tmp_path / "old")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    shutil.copytree(tmp_path / "new", tmp_path / "sums")
    ckpt = tmp_path / "sums" / "checkpoints" / "final"
    np.save(ckpt / "replay_horizon.npy", np.full(len(np.load(ckpt / "replay_rewards.npy")), 3.0, np.float32))
    with pytest.raises(RLStudyError, match="n-step sums made when transitions were stored"):
        rlstudy.load(tmp_path / "sums").train(until=900)
