"""Learning checks on CartPole-v1 with the built-in defaults, budgeted in environment steps (not in CI:
`make test-slow`). "Reaches" means a periodic deterministic evaluation (20 episodes, separate env)
scores at least the threshold within the budget."""

from __future__ import annotations

from pathlib import Path

import pytest
from budget import reached_by_seed, steps_to_threshold

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ppo_cartpole_475_within_100k(seed: int, tmp_path: Path) -> None:
    step = steps_to_threshold("ppo", "CartPole-v1", seed, 100_000, 475.0, tmp_path / "run", eval_every=5_000)
    assert step is not None, f"PPO seed {seed} did not reach 475 within 100k steps"


@pytest.mark.parametrize(
    ("algo", "budget", "threshold"),
    [("dqn", 100_000, 475.0), ("a2c", 200_000, 475.0), ("reinforce", 300_000, 450.0)],
)
def test_cartpole_2_of_3_seeds(algo: str, budget: int, threshold: float, tmp_path: Path) -> None:
    reached = reached_by_seed(algo, "CartPole-v1", budget, threshold, tmp_path, eval_every=5_000)
    assert sum(v is not None for v in reached.values()) >= 2, reached
