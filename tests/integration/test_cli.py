"""The command line end to end, in subprocesses as a user runs it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml


def rlstudy(*args: str, cwd: Path | None = None, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "rlstudy", *args], capture_output=True, text=True, cwd=cwd, timeout=timeout
    )


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("cli") / "ppo-run"
    p = rlstudy(
        "train",
        "ppo",
        "CartPole-v1",
        "--steps",
        "2000",
        "--run-dir",
        str(run),
        "--quiet",
        "--set",
        "train.eval_every=1000",
        "--set",
        "train.eval_episodes=3",
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1] == str(run)
    return run


def test_train_writes_the_run_directory(ppo_run: Path) -> None:
    for name in ("config.yaml", "episodes.csv", "updates.csv", "evals.csv"):
        assert (ppo_run / name).is_file(), name
    for name in ("tb", "checkpoints", "eval", "videos", "plots"):
        assert (ppo_run / name).is_dir(), name
    assert any((ppo_run / "tb").iterdir())
    cfg = yaml.safe_load((ppo_run / "config.yaml").read_text())
    assert cfg["algo"]["name"] == "ppo" and cfg["env"]["id"] == "CartPole-v1"
    assert cfg["train"]["total_steps"] == 2000 and cfg["algo"]["n_steps"] == 32  # fully resolved
    episodes = (ppo_run / "episodes.csv").read_text().splitlines()
    assert episodes[0].split(",")[:6] == ["global_step", "episode", "env", "wall_time_s", "return", "length"]
    assert len(episodes) > 10
    header = (ppo_run / "updates.csv").read_text().splitlines()[0].split(",")
    for col in (
        "global_step",
        "wall_time_s",
        "sps",
        "loss_policy",
        "loss_value",
        "loss_entropy",
        "approx_kl",
    ):
        assert col in header
    assert (ppo_run / "checkpoints" / "final" / "state.pt").is_file()
    assert (ppo_run / "checkpoints" / "latest").read_text() == "final"


def test_evaluate_json(ppo_run: Path) -> None:
    p = rlstudy("evaluate", str(ppo_run), "--episodes", "4", "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    for key in ("mean_return", "std_return", "returns", "lengths", "episodes"):
        assert key in out
    assert out["episodes"] == 4 and len(out["returns"]) == 4 and len(out["lengths"]) == 4
    assert out["returns"] == [float(n) for n in out["lengths"]]  # CartPole pays 1 per step
    assert sum(int(v) for v in out["action_counts"].values()) == sum(out["lengths"])
    assert list((ppo_run / "eval").glob("eval_step*.json"))


def test_train_refuses_to_clobber(ppo_run: Path) -> None:
    p = rlstudy("train", "ppo", "CartPole-v1", "--steps", "100", "--run-dir", str(ppo_run), "--quiet")
    assert p.returncode == 2
    assert "already holds a run" in p.stderr and "--overwrite" in p.stderr


def test_list() -> None:
    p = rlstudy("list")
    assert p.returncode == 0
    assert "ppo" in p.stdout and "dqn" in p.stdout and "thesis" in p.stdout and "none" in p.stdout


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["train", "ppo", "CartPole-v1", "--set", "algo.gama=0.9"], "did you mean 'gamma'"),
        (["train", "ppo", "CartPole-v1", "--set", "algo.gamma=2"], "algo.gamma"),
        (["train", "ppo", "CartPol-v1"], "did you mean 'CartPole-v1'"),
        (["train", "ppo", "CartPole-v1", "--config", "missing.yaml"], "config file not found"),
        (["train", "dqn", "Pendulum-v1"], "dqn needs Discrete actions"),
        (["evaluate", "no/such/run"], "no such run directory"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path: Path, args: list[str], needle: str) -> None:
    p = rlstudy(*args, "--quiet" if args[0] == "train" else "--json", cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], p.stderr
    assert "Traceback" not in p.stderr


def test_train_from_config_file_alone(tmp_path: Path) -> None:
    f = tmp_path / "run.yaml"
    f.write_text(
        "algo:\n  name: dqn\nenv:\n  id: CartPole-v1\ntrain:\n  total_steps: 600\n  eval_every: null\n"
        "log:\n  tensorboard: false\n"
    )
    p = rlstudy("train", "--config", str(f), "--run-dir", str(tmp_path / "run"), "--quiet")
    assert p.returncode == 0, p.stderr
    assert yaml.safe_load((tmp_path / "run" / "config.yaml").read_text())["algo"]["name"] == "dqn"


@pytest.mark.parametrize(
    ("algo", "env_id", "extra"),
    [
        ("ppo", "ALE/SpaceInvaders-v5", ["--set", "algo.n_steps=32", "--num-envs", "2"]),
        (
            "dqn",
            "ALE/SpaceInvaders-v5",
            ["--set", "algo.learning_starts=100", "--set", "algo.buffer_size=1000"],
        ),
        ("ppo", "Ant-v5", ["--set", "algo.n_steps=128", "--set", "algo.batch_size=64"]),
    ],
)
def test_smoke_atari_and_mujoco(tmp_path: Path, algo: str, env_id: str, extra: list[str]) -> None:
    """Smoke test: a few hundred steps train and write updates."""
    run = tmp_path / "run"
    p = rlstudy(
        "train",
        algo,
        env_id,
        "--steps",
        "300",
        "--run-dir",
        str(run),
        "--quiet",
        "--set",
        "train.eval_every=null",
        "--set",
        "log.tensorboard=false",
        *extra,
    )
    assert p.returncode == 0, p.stderr
    rows = (run / "updates.csv").read_text().splitlines()
    assert len(rows) >= 2  # header + at least one update
    assert (run / "checkpoints" / "final" / "state.pt").is_file()
