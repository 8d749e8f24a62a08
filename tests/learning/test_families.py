"""Family defaults on a task with no entry of its own (not in CI: `make test-slow`): TD3's and DDPG's
classic-control default (Ornstein-Uhlenbeck exploration noise 0.5) on MountainCarContinuous-v0, whose
only positive reward is at the flag. With Gaussian noise 0.1 TD3 stood still there (final -0.0 at
50,000 steps, seed 0); with OU 0.5, `python benchmarks/bench_default_runs.py --pairs
td3:MountainCarContinuous-v0 --seeds 0 --set train.total_steps=50000 --set algo.noise=ou --set
algo.noise_std=0.5` ended at 93.4 (DDPG 94.0). About 8 minutes a run on one core. SAC's
classic-control default explores with gSDE (``algo.sde: true``, 32 gradient steps every 32 env steps,
the matrices redrawn at each of those boundaries): without gSDE SAC stood still (final -0.0 at 50,000
steps, seed 0); with it this check ended at 94.1 (seed 0; 15.6 minutes on a core shared with other
jobs; seeds 1 and 2: 94.5 and 94.1 in 10-episode evaluations, BENCHMARKS.md). PPO's and A2C's
classic-control defaults explore Box actions with gSDE (``algo.sde: box``; PPO redraws the noise
every 16 steps, A2C at each 5-step rollout): PPO 93.5 / 92.0 / 93.2 at 100,000 steps (seeds 0-2;
-0.0 without gSDE, seed 0), A2C 92.7 / 92.7 / -99.9 (-99.9 on each seed without), under a minute a
run."""

from __future__ import annotations

from pathlib import Path

import pytest

import rlstudy

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("algo", ["td3", "ddpg", "sac"])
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


@pytest.mark.parametrize("algo", ["ppo", "a2c"])
def test_gsde_family_default_reaches_the_mountaincar_flag_on_2_of_3_seeds(algo: str, tmp_path: Path) -> None:
    """PPO's and A2C's classic-control defaults explore Box actions with gSDE (``algo.sde: box``)."""
    finals = []
    for seed in (0, 1, 2):
        agent = rlstudy.create(
            algo, "MountainCarContinuous-v0", seed=seed, run_dir=tmp_path / f"s{seed}", quiet=True,
            total_steps=100_000, overrides=["log.tensorboard=false"],
        )  # fmt: skip
        agent.train()
        finals.append(agent.evaluate(20, seed=900_000 + seed)["mean_return"])
        agent.close()
    print(f"{algo} MountainCarContinuous-v0 at 100k steps: finals {finals}")
    assert sum(f >= 90.0 for f in finals) >= 2, finals
