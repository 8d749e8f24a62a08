"""The learning checks' one measurement: steps until a periodic deterministic evaluation reaches a
return, with the built-in defaults, within a budget of environment steps (never of seconds)."""

from __future__ import annotations

from pathlib import Path

import rlstudy
from rlstudy.io.logging import read_csv


def steps_to_threshold(
    algo: str,
    env_id: str,
    seed: int,
    budget: int,
    threshold: float,
    run_dir: Path,
    eval_every: int | None = None,
) -> int | None:
    """The env step of the first evaluation (20 episodes) at or above ``threshold``, or None.
    Training stops there (train.stop_at_return); ``eval_every`` None keeps the env's default."""
    overrides = [f"train.stop_at_return={threshold}", "train.eval_episodes=20", "log.tensorboard=false"]
    if eval_every is not None:
        overrides.append(f"train.eval_every={eval_every}")
    agent = rlstudy.create(algo, env_id, seed=seed, run_dir=run_dir, quiet=True, overrides=overrides)
    agent.train(budget)
    agent.close()
    for row in read_csv(run_dir / "evals.csv"):
        assert int(row["episodes"]) == 20
        if float(row["mean_return"]) >= threshold and int(row["global_step"]) <= budget:
            return int(row["global_step"])
    return None


def reached_by_seed(
    algo: str, env_id: str, budget: int, threshold: float, tmp: Path, **kw
) -> dict[int, int | None]:
    """Seeds 0, 1, 2 in turn, stopping once 2 of 3 have passed or failed (the checks ask for 2 of 3)."""
    reached: dict[int, int | None] = {}
    for seed in (0, 1, 2):
        reached[seed] = steps_to_threshold(algo, env_id, seed, budget, threshold, tmp / f"s{seed}", **kw)
        hits = sum(v is not None for v in reached.values())
        if hits >= 2 or len(reached) - hits >= 2:
            break
    print(f"{algo} {env_id}: steps to {threshold} per seed: {reached}")
    return reached
