"""Family defaults on a task with no entry of its own (not in CI: `make test-slow`): TD3's and DDPG's
classic-control default (Ornstein-Uhlenbeck exploration noise 0.5) on MountainCarContinuous-v0, whose
only positive reward is at the flag. With Gaussian noise 0.1 TD3 stood still there (final -0.0 at
50,000 steps, seed 0); with OU 0.5, `python benchmarks/bench_default_runs.py --pairs
td3:MountainCarContinuous-v0 --seeds 0 --set train.total_steps=50000 --set algo.noise=ou --set
algo.noise_std=0.5` ended at 93.4 (DDPG 94.0). About 8 minutes a run on one core."""

from __future__ import annotations

from pathlib import Path

import pytest

import rlstudy

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("algo", ["td3", "ddpg"])
def test_classic_family_default_reaches_the_mountaincar_flag(algo: str, tmp_path: Path) -> None:
    agent = rlstudy.create(
        algo, "MountainCarContinuous-v0", seed=0, run_dir=tmp_path / "run", quiet=True,
        total_steps=50_000, overrides=["log.tensorboard=false"],
    )  # fmt: skip
    agent.train()
    final = agent.evaluate(20, seed=900_000)["mean_return"]
    agent.close()
    print(f"{algo} MountainCarContinuous-v0 at 50k steps: final {final:.1f}")
    assert final >= 90.0, final
