"""Learning checks on Pendulum-v1 with the built-in defaults (rlstudy's small-net recipes for SAC,
TD3 and DDPG; the zoo's for PPO), budgeted in environment steps (not in CI: `make test-slow`)."""

from __future__ import annotations

from pathlib import Path

import pytest
from budget import reached_by_seed

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("algo", ["sac", "td3", "ddpg"])
def test_pendulum_minus_200_within_20k_for_2_of_3_seeds(algo: str, tmp_path: Path) -> None:
    reached = reached_by_seed(algo, "Pendulum-v1", 20_000, -200.0, tmp_path, eval_every=2_000)
    assert sum(v is not None for v in reached.values()) >= 2, reached


def test_ppo_pendulum_minus_250_within_200k_for_2_of_3_seeds(tmp_path: Path) -> None:
    reached = reached_by_seed("ppo", "Pendulum-v1", 200_000, -250.0, tmp_path, eval_every=10_000)
    assert sum(v is not None for v in reached.values()) >= 2, reached
