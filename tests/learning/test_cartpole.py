"""Learning checks with the built-in defaults, budgeted in environment steps (not in CI: `make test-slow`).

"Reaches" means a periodic deterministic evaluation (20 episodes, separate env) scores at least the
threshold at some point within the budget; training stops there (train.stop_at_return).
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
        overrides=[f"train.stop_at_return={threshold}", "train.eval_episodes=20", "log.tensorboard=false"],
    )
    agent.train(budget)
    agent.close()
    for row in read_csv(run_dir / "evals.csv"):
        assert int(row["episodes"]) == 20
        if float(row["mean_return"]) >= threshold and int(row["global_step"]) <= budget:
            return int(row["global_step"])
    return None


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ppo_cartpole_475_within_100k(seed: int, tmp_path: Path) -> None:
    step = steps_to_threshold("ppo", seed, 100_000, 475.0, tmp_path / "run")
    assert step is not None, f"PPO seed {seed} did not reach 475 within 100k steps"


def test_dqn_cartpole_475_within_100k_for_2_of_3_seeds(tmp_path: Path) -> None:
    reached = {s: steps_to_threshold("dqn", s, 100_000, 475.0, tmp_path / f"s{s}") for s in (0, 1, 2)}
    assert sum(v is not None for v in reached.values()) >= 2, reached
