"""REINFORCE and A2C learning checks on CartPole-v1 with the built-in defaults (`make test-slow`).

"Reaches" means a periodic deterministic evaluation (20 episodes, separate env, every 5,000 steps)
scores at least the threshold within the budget; training stops there (train.stop_at_return=475).
"""

from __future__ import annotations

from pathlib import Path

import pytest

import rlstudy
from rlstudy.io.logging import read_csv

pytestmark = pytest.mark.slow


def steps_to_threshold(algo: str, seed: int, budget: int, threshold: float, run_dir: Path) -> int | None:
    agent = rlstudy.create(
        algo,
        "CartPole-v1",
        seed=seed,
        run_dir=run_dir,
        quiet=True,
        overrides=[
            "train.stop_at_return=475",
            "train.eval_episodes=20",
            "train.eval_every=5000",
            "log.tensorboard=false",
        ],
    )
    agent.train(budget)
    agent.close()
    for row in read_csv(run_dir / "evals.csv"):
        assert int(row["episodes"]) == 20
        if float(row["mean_return"]) >= threshold and int(row["global_step"]) <= budget:
            return int(row["global_step"])
    return None


def test_a2c_cartpole_475_within_200k_for_2_of_3_seeds(tmp_path: Path) -> None:
    reached = {s: steps_to_threshold("a2c", s, 200_000, 475.0, tmp_path / f"s{s}") for s in (0, 1, 2)}
    print("a2c CartPole-v1 steps to 475:", reached)
    assert sum(v is not None for v in reached.values()) >= 2, reached


def test_reinforce_cartpole_450_within_300k_for_2_of_3_seeds(tmp_path: Path) -> None:
    reached = {s: steps_to_threshold("reinforce", s, 300_000, 450.0, tmp_path / f"s{s}") for s in (0, 1, 2)}
    print("reinforce CartPole-v1 steps to 450:", reached)
    assert sum(v is not None for v in reached.values()) >= 2, reached
