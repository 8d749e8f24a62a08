"""SAC on HalfCheetah-v5 for 100,000 steps: final return and training steps per second, rlstudy vs
Stable-Baselines3 (and Tianshou with ``--libs ... tianshou``), each with its own MuJoCo recipe.

- rlstudy: its built-in MuJoCo SAC defaults (SB3's SAC defaults with the zoo's 10,000 warm-up steps).
- SB3: the zoo's sac.yml HalfCheetah recipe (learning_starts 10,000, the rest SB3's defaults: batch 256,
  two 256-unit layers, lr 3e-4, one gradient step per env step, auto temperature).
- Tianshou: its examples/mujoco SAC recipe (benchmarks/tianshou_recipes.py).

No evaluation during training; at the end, 10 deterministic episodes on a fresh env seeded 900,000 + seed.
Each run is a subprocess with torch.set_num_threads(1); with ``--jobs 2`` two runs go at once, each
pinned to its own core (taskset), so both libraries see the same machine at the same time.

Usage: python benchmarks/bench_halfcheetah.py [--steps 100000] [--seed 0] [--libs rlstudy sb3] [--jobs 2]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ENV = "HalfCheetah-v5"
EPISODES = 10
OUT = Path(__file__).resolve().parent / "results" / "halfcheetah.json"


def final_return(predict: Any, seed: int) -> float:
    import gymnasium as gym
    import numpy as np

    env = gym.make(ENV)
    rets = []
    obs, _ = env.reset(seed=900_000 + seed)
    for _ in range(EPISODES):
        done, ret = False, 0.0
        while not done:
            obs, r, term, trunc, _ = env.step(predict(obs))
            ret += float(r)
            done = term or trunc
        rets.append(ret)
        obs, _ = env.reset()
    return float(np.mean(rets))


def run_rlstudy(steps: int, seed: int) -> dict[str, Any]:
    import rlstudy

    with tempfile.TemporaryDirectory() as tmp:
        agent = rlstudy.create(
            "sac",
            ENV,
            seed=seed,
            run_dir=Path(tmp) / "run",
            quiet=True,
            total_steps=steps,
            overrides=["train.eval_every=null", "log.tensorboard=false", "checkpoint.save_best=false"],
        )
        agent.train()
        out = {"steps": agent.global_step, "train_seconds": agent.train_seconds}
        out["final"] = final_return(lambda o: agent.predict(o, deterministic=True), seed)
        agent.close()
    return out


def run_sb3(steps: int, seed: int) -> dict[str, Any]:
    import gymnasium as gym
    from stable_baselines3 import SAC

    model = SAC("MlpPolicy", gym.make(ENV), learning_starts=10_000, seed=seed, device="cpu")
    t0 = time.perf_counter()
    model.learn(steps)
    out = {"steps": int(model.num_timesteps), "train_seconds": time.perf_counter() - t0}
    out["final"] = final_return(lambda o: model.predict(o, deterministic=True)[0], seed)
    return out


def run_tianshou(steps: int, seed: int) -> dict[str, Any]:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from tianshou_recipes import tianshou_sac_run

    return tianshou_sac_run(ENV, steps, seed)


def worker(lib: str, steps: int, seed: int) -> None:
    import torch

    torch.set_num_threads(1)
    fn = {"rlstudy": run_rlstudy, "sb3": run_sb3, "tianshou": run_tianshou}[lib]
    out = fn(steps, seed)
    out["sps"] = out["steps"] / out["train_seconds"]
    print(json.dumps(out))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--libs", nargs="+", default=["rlstudy", "sb3"])
    ap.add_argument("--jobs", type=int, default=2, help="runs at once, each pinned to its own core")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--worker", nargs=3)
    a = ap.parse_args()
    if a.worker:
        worker(a.worker[0], int(a.worker[1]), int(a.worker[2]))
        return 0
    pin = shutil.which("taskset") is not None and a.jobs > 1
    results: dict[str, Any] = {}
    pending = list(a.libs)
    while pending:
        batch, pending = pending[: a.jobs], pending[a.jobs :]
        procs = {}
        for core, lib in enumerate(batch):
            cmd = [sys.executable, __file__, "--worker", lib, str(a.steps), str(a.seed)]
            if pin:
                cmd = ["taskset", "-c", str(core), *cmd]
            print(f"{lib}: {a.steps:,} steps ...", file=sys.stderr, flush=True)
            procs[lib] = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for lib, p in procs.items():
            out, err = p.communicate()
            if p.returncode != 0:
                raise RuntimeError(f"{lib} failed:\n{err[-3000:]}")
            results[lib] = json.loads(out.strip().splitlines()[-1])
            print(f"    {lib}: {results[lib]}", file=sys.stderr, flush=True)
    lines = [
        f"### SAC on {ENV}, {a.steps:,} steps, seed {a.seed} (torch threads 1; {a.jobs} run(s) at once)",
        "",
        "| library | steps/s | training s | final return (10 episodes) |",
        "|---|---:|---:|---:|",
    ]
    for lib, r in results.items():
        lines.append(f"| {lib} | {r['sps']:.1f} | {r['train_seconds']:.0f} | {r['final']:.1f} |")
    if "rlstudy" in results and "sb3" in results:
        lines += [
            "",
            f"rlstudy / SB3 steps per second: {results['rlstudy']['sps'] / results['sb3']['sps']:.2f}",
        ]
    print("\n".join(lines))
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(
        json.dumps({"steps": a.steps, "seed": a.seed, "jobs": a.jobs, "runs": results}, indent=2)
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
