"""Wall-clock benchmark: rlstudy vs Stable-Baselines3 and Tianshou on CartPole-v1, PPO and DQN.

For every algorithm x library x seed, train until a periodic deterministic evaluation (20 episodes,
every 5,000 env steps, on a separate env) reaches a mean return of 475, or until the step budget
(100,000 by default) is spent. The clock counts training only: evaluation time is excluded, for both
libraries the same way. Each run is a fresh subprocess of this script (``--worker``), so imports,
torch thread settings and other process-global state never leak from one library to the other.

Usage:
    python benchmarks/bench_cartpole.py [--seeds 0 1 2] [--algos ppo dqn] [--libs rlstudy sb3 tianshou]
        [--budget 100000] [--out PATH]

Prints a Markdown table and writes JSON (default ``benchmarks/results/cartpole.json``).
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from report_io import machine, versions, write_report

ENV_ID = "CartPole-v1"
THRESHOLD = 475.0
EVAL_EVERY = 5_000
EVAL_EPISODES = 20
FINAL_EVAL_EPISODES = 20
TORCH_THREADS = 1
DEFAULT_BUDGET = 100_000
# zoo's DQN reaches its final epsilon at 0.16 x 50k = 8,000 steps; the SB3 fraction is rescaled to the budget.
DQN_EPSILON_DECAY_STEPS = 8_000
LIBRARIES = ("rlstudy", "sb3", "tianshou")
ALGOS = ("ppo", "dqn")
DEFAULT_OUT = Path(__file__).resolve().parent / "results" / "cartpole.json"


def periodic_eval_seed(seed: int) -> int:
    """Seed of SB3's periodic-evaluation env (rlstudy seeds its own with rlstudy.analysis.evaluate.eval_seed)."""
    return (seed + 1) * 100_003


def final_eval_seed(seed: int) -> int:
    """Seed of the closing evaluation, for both libraries: episodes no periodic evaluation played."""
    return 900_000 + seed


# --- recipes -----------------------------------------------------------------------------------------
def sb3_hyperparameters(algo: str, budget: int) -> dict[str, Any]:
    """The zoo's CartPole-v1 entry (zoo_recipes.ZOO: hyperparams/ppo.yml, dqn.yml) as run here: DQN's
    exploration_fraction rescaled so that epsilon still reaches its end at 8,000 steps of ``budget``."""
    from zoo_recipes import zoo_entry

    hp = zoo_entry(algo, ENV_ID)
    if algo == "dqn":
        hp["exploration_fraction"] = min(1.0, DQN_EPSILON_DECAY_STEPS / budget)
    return hp


def tianshou_hyperparameters(algo: str) -> dict[str, Any]:
    """Tianshou's test/discrete recipe (tianshou_recipes.RECIPES: test_ppo_discrete.py, test_dqn.py)."""
    from tianshou_recipes import RECIPES

    return dict(RECIPES[algo])


# --- workers (run in a fresh subprocess each) -------------------------------------------------------
def run_rlstudy(algo: str, seed: int, budget: int, device: str) -> dict[str, Any]:
    import torch

    torch.set_num_threads(TORCH_THREADS)
    import rlstudy

    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"bench-rlstudy-{algo}-s{seed}-") as tmp:
        agent = rlstudy.create(
            algo,
            ENV_ID,
            seed=seed,
            device=device,
            total_steps=budget,  # the planned budget: schedules (PPO lr/clip) anneal over it, as SB3's do
            run_dir=Path(tmp) / "run",
            overwrite=True,
            quiet=True,
            overrides=[
                f"train.stop_at_return={THRESHOLD:g}",
                f"train.eval_every={EVAL_EVERY}",
                f"train.eval_episodes={EVAL_EPISODES}",
                "log.tensorboard=false",
            ],
        )
        try:
            agent.train(budget)
            train_s = float(agent.train_seconds)
            reached_at = agent.reached_target_at
            steps_done = int(agent.global_step)
            with open(agent.run_dir / "evals.csv", newline="") as f:
                evals = [
                    {
                        "global_step": int(r["global_step"]),
                        "wall_time_s": float(r["wall_time_s"]),
                        "mean_return": float(r["mean_return"]),
                    }
                    for r in csv.DictReader(f)
                ]
            # An explicit seed: the default (10_000 + 1_000 * seed + evals_done) would replay the
            # episodes of the last periodic evaluation.
            final = agent.evaluate(
                episodes=FINAL_EVAL_EPISODES, deterministic=True, seed=final_eval_seed(seed)
            )
        finally:
            agent.close()
    total_wall_s = time.perf_counter() - t_start
    reach_s = None
    if reached_at is not None:
        rows = [e for e in evals if e["global_step"] == reached_at]
        reach_s = rows[0]["wall_time_s"] if rows else train_s
    return {
        "reached_step": reached_at,
        "time_to_threshold_s": reach_s,
        "train_s": train_s,
        "steps_done": steps_done,
        "final_mean_return": float(final["mean_return"]),
        "final_std_return": float(final["std_return"]),
        "total_wall_s": total_wall_s,
        "evals": evals,
        "torch_threads": torch.get_num_threads(),
    }


def run_sb3(algo: str, seed: int, budget: int, device: str) -> dict[str, Any]:
    import torch

    torch.set_num_threads(TORCH_THREADS)
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv

    class ThresholdEval(BaseCallback):
        """rlstudy's measurement, for SB3: every EVAL_EVERY env steps pause the clock, evaluate
        deterministically on a separate env, record (step, training seconds, mean) and stop at the
        threshold. PPO evaluates at the start of a rollout (after the previous update, as rlstudy
        does after each iteration) and once more at the end; DQN after each env step, as rlstudy."""

        def __init__(self, eval_env: Any, on_policy: bool) -> None:
            super().__init__(verbose=0)
            self.eval_env = eval_env
            self.on_policy = on_policy
            self.evals_done = 0
            self.eval_s = 0.0
            self.t0 = 0.0
            self.train_s = 0.0
            self.reached_at: int | None = None
            self.rows: list[dict[str, Any]] = []

        def training_seconds(self) -> float:
            return time.perf_counter() - self.t0 - self.eval_s

        def maybe_evaluate(self) -> None:
            step = int(self.model.num_timesteps)
            if self.reached_at is not None or step // EVAL_EVERY <= self.evals_done:
                return
            self.evals_done = step // EVAL_EVERY
            t = time.perf_counter()
            mean, _std = evaluate_policy(
                self.model, self.eval_env, n_eval_episodes=EVAL_EPISODES, deterministic=True, warn=False
            )
            self.eval_s += time.perf_counter() - t
            self.rows.append(
                {
                    "global_step": step,
                    "wall_time_s": round(self.training_seconds(), 4),
                    "mean_return": float(mean),
                }
            )
            if mean >= THRESHOLD:
                self.reached_at = step

        def _on_training_start(self) -> None:
            self.t0 = time.perf_counter()

        def _on_rollout_start(self) -> None:
            if self.on_policy:
                self.maybe_evaluate()

        def _on_step(self) -> bool:
            if not self.on_policy:
                self.maybe_evaluate()
            return self.reached_at is None

        def _on_training_end(self) -> None:
            if self.on_policy:
                self.maybe_evaluate()  # the policy after the last update, as rlstudy evaluates it
            self.train_s = self.training_seconds()

    from zoo_recipes import sb3_model

    hp = sb3_hyperparameters(algo, budget)
    t_start = time.perf_counter()
    model, _ = sb3_model(algo, ENV_ID, seed, device, **hp)
    env = model.get_env()
    eval_env = make_vec_env(ENV_ID, n_envs=1, seed=periodic_eval_seed(seed), vec_env_cls=DummyVecEnv)
    callback = ThresholdEval(eval_env, on_policy=algo == "ppo")
    model.learn(total_timesteps=budget, callback=callback)
    final_env = make_vec_env(ENV_ID, n_envs=1, seed=final_eval_seed(seed), vec_env_cls=DummyVecEnv)
    final_mean, final_std = evaluate_policy(
        model, final_env, n_eval_episodes=FINAL_EVAL_EPISODES, deterministic=True, warn=False
    )
    steps_done = int(model.num_timesteps)
    for e in (env, eval_env, final_env):
        e.close()
    total_wall_s = time.perf_counter() - t_start
    reach_s = None
    if callback.reached_at is not None:
        reach_s = next(r["wall_time_s"] for r in callback.rows if r["global_step"] == callback.reached_at)
    return {
        "reached_step": callback.reached_at,
        "time_to_threshold_s": reach_s,
        "train_s": callback.train_s,
        "steps_done": steps_done,
        "final_mean_return": float(final_mean),
        "final_std_return": float(final_std),
        "total_wall_s": total_wall_s,
        "evals": callback.rows,
        "torch_threads": torch.get_num_threads(),
    }


def run_tianshou(algo: str, seed: int, budget: int, device: str) -> dict[str, Any]:
    """Tianshou's test/discrete recipe under the same protocol (tianshou_recipes.tianshou_to_threshold: its
    own loop over Tianshou's Collector and algorithm.update, evaluation excluded from the clock). CPU only."""
    import torch

    torch.set_num_threads(TORCH_THREADS)
    if device != "cpu":
        raise ValueError("the Tianshou recipes here run on the CPU only")
    from tianshou_recipes import tianshou_to_threshold

    t_start = time.perf_counter()
    r = tianshou_to_threshold(
        algo, seed, ENV_ID, THRESHOLD, EVAL_EVERY, EVAL_EPISODES, budget, final_episodes=FINAL_EVAL_EPISODES
    )
    return {
        "reached_step": r["step"],
        "time_to_threshold_s": r["seconds"] if r["reached"] else None,
        "train_s": r["train_s"],
        "steps_done": r["steps"],
        "final_mean_return": r["final"],
        "final_std_return": r["final_std"],
        "total_wall_s": time.perf_counter() - t_start,
        "evals": r["evals"],
        "torch_threads": torch.get_num_threads(),
    }


def worker(args: argparse.Namespace) -> None:
    fn = {"rlstudy": run_rlstudy, "sb3": run_sb3, "tianshou": run_tianshou}[args.worker]
    result = fn(args.algo, args.seed, args.budget, args.device)
    Path(args.result).write_text(json.dumps(result))


# --- orchestration ----------------------------------------------------------------------------------
def run_one(lib: str, algo: str, seed: int, budget: int, device: str) -> dict[str, Any]:
    """One run in a fresh interpreter; returns its record (with ``error`` set if the worker failed)."""
    record: dict[str, Any] = {"algo": algo, "library": lib, "seed": seed}
    with tempfile.TemporaryDirectory(prefix="bench-cartpole-") as tmp:
        result_path = Path(tmp) / "result.json"
        cmd = [
            sys.executable,
            str(Path(__file__).resolve()),
            "--worker",
            lib,
            "--algo",
            algo,
            "--seed",
            str(seed),
            "--budget",
            str(budget),
            "--device",
            device,
            "--result",
            str(result_path),
        ]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        record["process_wall_s"] = time.perf_counter() - t0
        if proc.returncode != 0 or not result_path.exists():
            record["error"] = (proc.stderr or proc.stdout).strip()[-4000:] or f"exit code {proc.returncode}"
            return record
        record.update(json.loads(result_path.read_text()))
    reached = record["reached_step"] is not None
    record["reached"] = reached
    # Not reached: the time is the whole training time (a lower bound on the time to threshold), flagged.
    record["time_s"] = record["time_to_threshold_s"] if reached else record["train_s"]
    return record


def summarize(runs: list[dict[str, Any]], algos: list[str], libs: list[str]) -> list[dict[str, Any]]:
    out = []
    for algo in algos:
        row: dict[str, Any] = {"algo": algo}
        for lib in libs:
            ok = [r for r in runs if r["algo"] == algo and r["library"] == lib and "error" not in r]
            times = [r["time_s"] for r in ok]
            steps = [r["reached_step"] for r in ok if r["reached"]]
            row[lib] = {
                "runs": len(ok),
                "reached": sum(r["reached"] for r in ok),
                "median_time_s": statistics.median(times) if times else None,
                "median_reached_step": statistics.median(steps) if steps else None,
                # True when some run never reached the threshold: its time is its full training time.
                "includes_unreached": any(not r["reached"] for r in ok),
            }
        for peer in libs:
            if peer != "rlstudy" and "rlstudy" in libs:
                a, b = row["rlstudy"]["median_time_s"], row[peer]["median_time_s"]
                row[f"ratio_rlstudy_over_{peer}"] = a / b if a is not None and b else None
        out.append(row)
    return out


def fmt(x: float | None, spec: str = ".2f") -> str:
    return "-" if x is None else format(x, spec)


def markdown(runs: list[dict[str, Any]], summary: list[dict[str, Any]], budget: int, libs: list[str]) -> str:
    lines = [
        f"### CartPole-v1: time to deterministic eval mean >= {THRESHOLD:g} "
        f"({EVAL_EPISODES} episodes every {EVAL_EVERY:,} steps, budget {budget:,} steps, "
        f"torch threads {TORCH_THREADS})",
        "",
        "| algo | library | seed | reached | step | time to threshold (s) | train (s) | final eval | total wall (s) |",
        "|---|---|---:|:---:|---:|---:|---:|---:|---:|",
    ]
    for r in runs:
        head = f"| {r['algo']} | {r['library']} | {r['seed']} "
        if "error" in r:
            lines.append(head + "| ERROR | - | - | - | - | - |")
            continue
        time_s = fmt(r["time_s"]) if r["reached"] else f"{fmt(r['time_s'])} (not reached)"
        lines.append(
            head + f"| {'yes' if r['reached'] else '**no**'} | {r['reached_step'] or '-'} | {time_s} "
            f"| {fmt(r['train_s'])} | {r['final_mean_return']:.1f} ± {r['final_std_return']:.1f} "
            f"| {fmt(r['total_wall_s'])} |"
        )
    ratios = [k for k in summary[0] if k.startswith("ratio_")] if summary else []
    head = "".join(f" {lib} median (s) | {lib} reached |" for lib in libs)
    head += "".join(f" rlstudy / {k.removeprefix('ratio_rlstudy_over_')} |" for k in ratios)
    lines += ["", "| algo |" + head, "|---|" + "---:|:---:|" * len(libs) + "---:|" * len(ratios)]
    for s in summary:
        cells = []
        for lib in libs:
            d = s[lib]
            flag = " †" if d["includes_unreached"] else ""
            cells += [fmt(d["median_time_s"]) + flag, f"{d['reached']}/{d['runs']}"]
        cells += [fmt(s[k], ".2f") for k in ratios]
        lines.append(f"| {s['algo']} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Times are training seconds with evaluation excluded. † a median over runs of which some never "
        "reached the threshold; those count their full training time (a lower bound).",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--algos", nargs="+", choices=ALGOS, default=list(ALGOS))
    p.add_argument("--libs", nargs="+", choices=LIBRARIES, default=list(LIBRARIES))
    p.add_argument("--budget", type=int, default=DEFAULT_BUDGET, help="env steps per run (default 100000)")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON results path")
    p.add_argument("--device", default="cpu", choices=["cpu", "cuda"], help="torch device for both libraries")
    # internal: one run in this (fresh) process
    p.add_argument("--worker", choices=LIBRARIES, help=argparse.SUPPRESS)
    p.add_argument("--algo", choices=ALGOS, help=argparse.SUPPRESS)
    p.add_argument("--seed", type=int, help=argparse.SUPPRESS)
    p.add_argument("--result", help=argparse.SUPPRESS)
    args = p.parse_args(argv)

    if args.worker:
        worker(args)
        return 0

    started = datetime.now(UTC).isoformat(timespec="seconds")
    runs: list[dict[str, Any]] = []
    plan = [(algo, seed, lib) for algo in args.algos for seed in args.seeds for lib in args.libs]
    for i, (algo, seed, lib) in enumerate(plan, 1):
        print(f"[{i}/{len(plan)}] {algo} {lib} seed {seed} ...", file=sys.stderr, flush=True)
        r = run_one(lib, algo, seed, args.budget, args.device)
        if "error" in r:
            print(f"    FAILED:\n{r['error']}", file=sys.stderr, flush=True)
        else:
            what = f"reached at step {r['reached_step']}" if r["reached"] else "NOT reached"
            print(
                f"    {what}, {r['time_s']:.2f} s training, final eval {r['final_mean_return']:.1f}",
                file=sys.stderr,
                flush=True,
            )
        runs.append(r)

    summary = summarize(runs, args.algos, args.libs)
    print(markdown(runs, summary, args.budget, args.libs))
    report = {
        "benchmark": "cartpole_time_to_threshold",
        "started_utc": started,
        "settings": {
            "env_id": ENV_ID,
            "threshold": THRESHOLD,
            "eval_every": EVAL_EVERY,
            "eval_episodes": EVAL_EPISODES,
            "eval_deterministic": True,
            "final_eval_episodes": FINAL_EVAL_EPISODES,
            "budget": args.budget,
            "seeds": args.seeds,
            "algos": args.algos,
            "libs": args.libs,
            "device": args.device,
            "torch_threads": TORCH_THREADS,
            "rlstudy": "built-in CartPole-v1 defaults; only train.stop_at_return/eval_every/eval_episodes, "
            "log.tensorboard=false and total_steps=budget set",
            "sb3": {algo: sb3_hyperparameters(algo, args.budget) for algo in args.algos},
            "tianshou": {algo: tianshou_hyperparameters(algo) for algo in args.algos},
        },
        "machine": machine(),
        "versions": versions(),
        "runs": runs,
        "summary": summary,
    }
    return write_report(args.out, report, runs)


if __name__ == "__main__":
    sys.exit(main())
