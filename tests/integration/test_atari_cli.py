"""DQN and PPO train on the thesis games through the CLI, on both Atari env paths."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from rlstudy.io.logging import read_csv

GAMES = ["ALE/SpaceInvaders-v5", "ALE/Qbert-v5", "ALE/MontezumaRevenge-v5"]
PATHS = ["vector_entry_point", "sync"]
ALGO_ARGS = {
    "ppo": ["--set", "algo.n_steps=64", "--set", "algo.batch_size=128", "--num-envs", "4"],
    "dqn": [
        "--set",
        "algo.learning_starts=500",
        "--set",
        "algo.buffer_size=5000",
        "--set",
        "algo.batch_size=16",
    ],
}


def train(tmp_path: Path, algo: str, game: str, path: str, steps: int) -> Path:
    run = tmp_path / "run"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "rlstudy",
            "train",
            algo,
            game,
            "--steps",
            str(steps),
            "--run-dir",
            str(run),
            "--quiet",
            "--set",
            "train.eval_every=null",
            "--set",
            "log.tensorboard=false",
            "--set",
            f"env.vectorization={path}",
            *ALGO_ARGS[algo],
        ],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert p.returncode == 0, p.stderr
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    assert cfg["env"]["atari"]["sticky_actions"] == 0.25 and cfg["env"]["atari"]["frame_stack"] == 4
    assert len(read_csv(run / "updates.csv")) >= 1
    return run


def test_ppo_space_invaders_fast_path_smoke(tmp_path: Path) -> None:
    """Smoke test: PPO on the C++ vector env writes updates. Its evaluation samples actions unless
    told otherwise (the run's train.eval_deterministic, false for PPO on Atari)."""
    run = train(tmp_path, "ppo", "ALE/SpaceInvaders-v5", "vector_entry_point", 600)
    assert yaml.safe_load((run / "config.yaml").read_text())["train"]["eval_deterministic"] is False
    for flag, expected in ((None, False), ("--deterministic", True), ("--stochastic", False)):
        cmd = [sys.executable, "-m", "rlstudy", "evaluate", str(run), "--episodes", "1", "--json"]
        p = subprocess.run([*cmd, *([flag] if flag else [])], capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, p.stderr
        assert json.loads(p.stdout)["deterministic"] is expected


def test_dqn_montezuma_records_rooms(tmp_path: Path) -> None:
    run = train(tmp_path, "dqn", "ALE/MontezumaRevenge-v5", "sync", 1500)
    rows = read_csv(run / "episodes.csv")
    assert rows and all(int(r["rooms"]) >= 1 for r in rows)  # the starting room at least


@pytest.mark.slow
@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("game", GAMES)
@pytest.mark.parametrize("algo", ["dqn", "ppo"])
def test_thesis_games_both_paths(tmp_path: Path, algo: str, game: str, path: str) -> None:
    train(tmp_path, algo, game, path, 3000)
