"""Learning checks for the continuous-control algorithms on Pendulum-v1 with the built-in defaults
(the zoo's recipes), budgeted in environment steps (not in CI: `make test-slow`).

"Reaches" means a periodic deterministic evaluation (20 episodes, separate env, every 2,000 steps)
scores a mean return of at least -200 within 20,000 steps; training stops there (train.stop_at_return).
"""

from __future__ import annotations

from pathlib import Path

import pytest

import rlstudy
from rlstudy.io.logging import read_csv

pytestmark = pytest.mark.slow

BUDGET = 20_000
THRESHOLD = -200.0


def steps_to_threshold(algo: str, seed: int, run_dir: Path) -> int | None:
    """The env step of the first evaluation at or above THRESHOLD, or None within BUDGET."""
    agent = rlstudy.create(
        algo,
        "Pendulum-v1",
        seed=seed,
        run_dir=run_dir,
        quiet=True,
        overrides=[
            f"train.stop_at_return={THRESHOLD}",
            "train.eval_episodes=20",
            "train.eval_every=2000",
            "log.tensorboard=false",
        ],
    )
    agent.train(BUDGET)
    agent.close()
    for row in read_csv(run_dir / "evals.csv"):
        assert int(row["episodes"]) == 20
        if float(row["mean_return"]) >= THRESHOLD and int(row["global_step"]) <= BUDGET:
            return int(row["global_step"])
    return None


@pytest.mark.parametrize("algo", ["sac", "td3", "ddpg"])
def test_pendulum_minus_200_within_20k_for_2_of_3_seeds(algo: str, tmp_path: Path) -> None:
    reached: dict[int, int | None] = {}
    for seed in (0, 1, 2):
        reached[seed] = steps_to_threshold(algo, seed, tmp_path / f"s{seed}")
        hits = sum(v is not None for v in reached.values())
        if hits >= 2 or len(reached) - hits >= 2:  # decided either way: skip the third seed
            break
    assert sum(v is not None for v in reached.values()) >= 2, f"{algo}: steps to -200 per seed: {reached}"
