"""Exploration benchmark (not in CI): the largest bsuite Deep Sea size N (``rlstudy/DeepSea-v0`` with
``env.kwargs.size=N``) each discrete-action learner solves within 200,000 environment steps, with no
intrinsic motivation and with RND, curiosity (ICM) and empowerment; seed 0.

"Solves" means one training episode with return > 0.5 (the only positive reward, 1, needs N right
moves in a row; each costs 0.01 / N), the same criterion as tests/learning/test_exploration.py; a run
stops at that episode. Sizes are tried from the smallest up, and a learner x method stops at its first
failure (a size it does not solve within the budget), so its figure is the largest size below that.

Settings: DQN as the learning check (DQN_DEEPSEA, with RND and ICM at coef 10); every other learner
with its classic-control family defaults (PPO 8 envs; A2C 16 with normalised obs and rewards, 8 and
nothing normalised in earlier runs, BENCHMARKS.md; REINFORCE 1 env; discrete SAC 1 env); each method
with its own defaults. Every finished run is appended to
``benchmarks/results/deepsea/runs_v2.jsonl`` (``RUNS``) and skipped when met again, so the grid can be spread over
sessions; a run stopped by a signal (SIGINT / SIGTERM) is appended too, marked ``stopped``, shown as a
lower bound ("not found in X steps") and run again when met; ``--report`` prints the table from it.

Usage: python benchmarks/learn_deepsea.py [--algos dqn ppo a2c reinforce sac_discrete]
           [--methods none rnd curiosity empowerment] [--sizes 8 10 12 14 16 20 24 30 40]
           [--steps 200000] [--seed 0] [--set KEY=VALUE ...]
       python benchmarks/learn_deepsea.py --report [--seed 0] [--set KEY=VALUE ...]   # one variant's table
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import rlstudy
from rlstudy.train.collect import Step
from rlstudy.train.loop import Callback, Trainer

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "learning"))
from test_exploration import DQN_DEEPSEA, DQN_IM, QUIET  # noqa: E402  (the learning check's settings)

RESULTS = Path(__file__).resolve().parent / "results" / "deepsea"
ALGOS = ("dqn", "ppo", "a2c", "reinforce", "sac_discrete")
METHODS = ("none", "rnd", "curiosity", "empowerment")
SIZES = (8, 10, 12, 14, 16, 20, 24, 30, 40)
STEPS = 200_000


class StopAtReward(Callback):
    """Stops the run after the first training episode with return > 0.5; remembers its step."""

    def __init__(self) -> None:
        self.step: int | None = None

    def on_step(self, trainer: Trainer, step: Step) -> None:
        if self.step is None and any(ep.ret > 0.5 for ep in step.episodes):
            self.step = trainer.progress.global_step
            trainer.request_stop()


def overrides(algo: str, method: str) -> list[str]:
    over = [*QUIET, "checkpoint.save_best=false"]
    if algo == "dqn":
        over += [*DQN_DEEPSEA, *DQN_IM.get(method, [])]
    return over


def run_one(algo: str, method: str, size: int, steps: int, seed: int, extra: list[str]) -> dict[str, Any]:
    stop = StopAtReward()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        agent = rlstudy.create(
            algo,
            "rlstudy/DeepSea-v0",
            seed=seed,
            run_dir=Path(tmp) / "run",
            quiet=True,
            total_steps=steps,
            intrinsic=None if method == "none" else method,
            overrides=[*overrides(algo, method), f"env.kwargs.size={size}", *extra],
        )
        agent.train(callbacks=[stop])
        # stop.step is None short of the budget: a signal stopped the run. It is recorded as
        # ``stopped`` (a lower bound: not found within steps_run), never as solved or failed.
        stopped = stop.step is None and agent.global_step < steps
        out = {
            "algo": algo,
            "method": method,
            "size": size,
            "seed": seed,
            "budget": steps,
            **({"set": extra} if extra else {}),
            **({"stopped": True} if stopped else {}),
            "solved": stop.step is not None,
            "first_reward_step": stop.step,
            "steps_run": agent.global_step,
            "episodes": agent.episodes,
            "wall_s": round(time.perf_counter() - t0, 1),
        }
        agent.close()
    return out


RUNS = "runs_v2.jsonl"
"""Runs made since issue 23's fixes (one Deep Sea mapping per run, RND trained as its references, the
executed action, the intrinsic bootstrap, ...); ``runs.jsonl`` holds the runs made before them
(``--runs runs.jsonl --report`` prints their table)."""


def load_runs(name: str = RUNS) -> list[dict[str, Any]]:
    f = RESULTS / name
    return [json.loads(line) for line in f.read_text().splitlines()] if f.exists() else []


def report(runs: list[dict[str, Any]], steps: int, extra: list[str], seed: int = 0) -> str:
    """Markdown: per learner x method, the largest size solved, the first failure, and the steps
    (of the runs of ``seed`` made with the ``--set`` values ``extra``, none by default)."""
    lines = [
        "| learner | method | largest N solved | first N not solved | steps to the first reward per N solved |",
        "|---|---|---:|---:|---|",
    ]
    for algo in ALGOS:
        for method in METHODS:
            rs = sorted(
                (
                    r
                    for r in runs
                    if r["algo"] == algo
                    and r["method"] == method
                    and r["budget"] == steps
                    and r["seed"] == seed
                    and r.get("set", []) == extra
                ),
                key=lambda r: r["size"],
            )
            if not rs:
                continue
            finished = [r for r in rs if not r.get("stopped")]
            solved = [r for r in finished if r["solved"]]
            failed = [r for r in finished if not r["solved"]]
            best = max((r["size"] for r in solved), default=None)
            first_fail = min((r["size"] for r in failed), default=None)
            found = ", ".join(f"{r['size']}: {r['first_reward_step']:,}" for r in solved) or "-"
            if first_fail is not None:
                fail_cell = str(first_fail)
            else:  # the longest stopped run above the largest solved size, if any: a lower bound
                done_sizes = {r["size"] for r in finished}
                stopped = [r for r in rs if r.get("stopped") and r["size"] not in done_sizes]
                if stopped:
                    r = max(stopped, key=lambda r: (r["steps_run"], -r["size"]))
                    fail_cell = f"({r['size']}: not found in {r['steps_run']:,} steps, stopped)"
                else:
                    fail_cell = "(not reached yet)"
            lines.append(
                f"| {algo} | {method} | {best if best is not None else 'none'} | {fail_cell} | {found} |"
            )
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algos", nargs="+", default=list(ALGOS))
    ap.add_argument("--methods", nargs="+", default=list(METHODS))
    ap.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    ap.add_argument("--steps", type=int, default=STEPS)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--set",
        dest="extra",
        action="append",
        default=[],
        help="config override KEY=VALUE for every run, recorded with it (a variant of the grid)",
    )
    ap.add_argument("--report", action="store_true")
    ap.add_argument("--runs", default=RUNS, help=f"results file under {RESULTS.name}/ (default {RUNS})")
    args = ap.parse_args()
    if args.report:
        print(report(load_runs(args.runs), args.steps, args.extra, args.seed))
        return 0
    RESULTS.mkdir(parents=True, exist_ok=True)
    done = {
        (r["algo"], r["method"], r["size"], r["seed"], r["budget"], tuple(r.get("set", []))): r
        for r in load_runs(args.runs)
        if not r.get("stopped")  # a stopped run is run again
    }
    for algo in args.algos:
        for method in args.methods:
            for size in sorted(args.sizes):
                key = (algo, method, size, args.seed, args.steps, tuple(args.extra))
                r = done.get(key)
                if r is None:
                    print(f"{algo} + {method}, N={size} ...", file=sys.stderr, flush=True)
                    r = run_one(algo, method, size, args.steps, args.seed, args.extra)
                    with (RESULTS / args.runs).open("a") as f:
                        f.write(json.dumps(r) + "\n")
                    print(f"    {r}", file=sys.stderr, flush=True)
                    if r.get("stopped"):
                        print(
                            f"{algo} + {method}, N={size}: stopped, recorded as a lower bound",
                            file=sys.stderr,
                        )
                        return 1
                if not r["solved"]:
                    break  # larger sizes are harder: the first failure ends this learner x method
    print(report(load_runs(args.runs), args.steps, args.extra, args.seed))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
