"""The final agent of a default run, not the best moment of it: for every built-in CartPole-v1 and
Pendulum-v1 default, a run at the default budget (and at twice it) ends with an agent whose 20-episode
evaluation (episodes no periodic evaluation played) meets the threshold on at least 2 of 3 seeds
(DQN: 3 of 3). Stopping at the first threshold crossing, as the other learning checks do, cannot see
an agent that solves the task and then forgets it. Long (about two hours on 2 cores): `make test-slow`."""

from __future__ import annotations

from pathlib import Path

import pytest

import rlstudy

pytestmark = pytest.mark.slow

THRESHOLD = {"CartPole-v1": 475.0, "Pendulum-v1": -200.0}
DEFAULTS = [
    ("ppo", "CartPole-v1"),
    ("dqn", "CartPole-v1"),
    ("a2c", "CartPole-v1"),
    ("reinforce", "CartPole-v1"),
    ("sac", "Pendulum-v1"),
    ("td3", "Pendulum-v1"),
    ("ddpg", "Pendulum-v1"),
    ("ppo", "Pendulum-v1"),
]


def final_return(algo: str, env_id: str, seed: int, scale: int, run_dir: Path) -> float:
    agent = rlstudy.create(
        algo, env_id, seed=seed, run_dir=run_dir, quiet=True, overrides=["log.tensorboard=false"]
    )
    agent.train(until=scale * agent.config.train.total_steps)
    result = agent.evaluate(20, seed=900_000 + seed)
    agent.close()
    return float(result["mean_return"])


@pytest.mark.parametrize("scale", [1, 2])
@pytest.mark.parametrize(("algo", "env_id"), DEFAULTS)
def test_default_run_ends_solved(algo: str, env_id: str, scale: int, tmp_path: Path) -> None:
    finals = {s: final_return(algo, env_id, s, scale, tmp_path / f"s{s}") for s in (0, 1, 2)}
    need = 3 if algo == "dqn" else 2
    hits = sum(r >= THRESHOLD[env_id] for r in finals.values())
    print(f"{algo} {env_id} x{scale}: final returns {finals}")
    assert hits >= need, f"{algo} on {env_id} at {scale}x its default budget: final returns {finals}"
