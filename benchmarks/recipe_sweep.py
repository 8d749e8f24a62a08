"""Try a recipe variant the way the defaults are checked: for each budget and seed, train ALGO on ENV
with the built-in defaults plus ``--set`` overrides for exactly that budget (schedules anneal over it),
then evaluate the final agent on 20 deterministic episodes seeded 900,000 + seed (the evaluation of
bench_default_runs.py and tests/learning/test_final_agent.py). Periodic evaluation (10 episodes every
``--eval-every`` steps, its own random stream, so it does not change the training) gives the first
step at the threshold and how steady the curve is.

Usage:
    python benchmarks/recipe_sweep.py dqn CartPole-v1 --budgets 100000 200000 --seeds 0 1 2 \
        --set env.num_envs=4 --set algo.n_step=3 [--threshold 475] [--out results.jsonl]
Prints one JSON line per run (appended to ``--out`` if given) and a summary table.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any


def one_run(
    algo: str, env_id: str, seed: int, budget: int, overrides: list[str], eval_every: int, threshold: float
) -> dict[str, Any]:
    import torch

    torch.set_num_threads(1)
    import rlstudy

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        agent = rlstudy.create(
            algo,
            env_id,
            seed=seed,
            total_steps=budget,
            run_dir=Path(tmp) / "run",
            overwrite=True,
            quiet=True,
            overrides=[
                f"train.eval_every={eval_every}",
                "train.eval_episodes=10",
                "train.eval_envs=10",
                "log.tensorboard=false",
                *overrides,
            ],
        )
        agent.train(budget)
        with open(agent.run_dir / "evals.csv", newline="") as f:
            evals = [
                (int(r["global_step"]), round(float(r["wall_time_s"]), 1), round(float(r["mean_return"]), 1))
                for r in csv.DictReader(f)
            ]
        final = agent.evaluate(episodes=20, deterministic=True, seed=900_000 + seed)
        train_s = float(agent.train_seconds)
        agent.close()
    hit = [e for e in evals if e[2] >= threshold]
    return {
        "algo": algo,
        "env": env_id,
        "seed": seed,
        "budget": budget,
        "overrides": overrides,
        "train_s": round(train_s, 1),
        "wall_s": round(time.perf_counter() - t0, 1),
        "final_return": round(float(final["mean_return"]), 1),
        "first_at_threshold": hit[0] if hit else None,
        "evals": evals,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("algo")
    p.add_argument("env")
    p.add_argument("--budgets", type=int, nargs="+", required=True)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--set", dest="overrides", action="append", default=[], help="KEY=VALUE")
    p.add_argument("--eval-every", type=int, default=5_000)
    p.add_argument("--threshold", type=float, default=475.0)
    p.add_argument("--out", type=Path, default=None, help="append each run's JSON line here")
    a = p.parse_args(argv)
    rows = []
    for budget in a.budgets:
        for seed in a.seeds:
            row = one_run(a.algo, a.env, seed, budget, a.overrides, a.eval_every, a.threshold)
            line = json.dumps(row)
            print(line, flush=True)
            if a.out is not None:
                with a.out.open("a") as f:
                    f.write(line + "\n")
            rows.append(row)
    print(f"\n{a.algo} {a.env} {' '.join(a.overrides)}")
    print("| budget | final return per seed | at threshold | first step at the threshold per seed |")
    print("|---:|---|---|---|")
    for budget in a.budgets:
        mine = [r for r in rows if r["budget"] == budget]
        finals = " / ".join(f"{r['final_return']:g}" for r in mine)
        hits = sum(r["final_return"] >= a.threshold for r in mine)
        first = " / ".join(
            "-" if r["first_at_threshold"] is None else f"{r['first_at_threshold'][0]:,}" for r in mine
        )
        print(f"| {budget:,} | {finals} | {hits}/{len(mine)} | {first} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
