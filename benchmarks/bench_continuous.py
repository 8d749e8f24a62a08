"""Continuous control: rlstudy vs Stable-Baselines3 and Tianshou on Pendulum-v1 (SAC, TD3, DDPG).

Part 1, time to threshold: each library with its tuned recipe (rlstudy's built-in defaults; SB3 with
rl-baselines3-zoo's Pendulum-v1 hyperparameters; Tianshou with its own test/continuous recipes, see
tianshou_recipes.py) trains until a deterministic evaluation (10 episodes,
every 2,000 steps, separate env, evaluation time excluded from the clock) reaches -200, or 20,000 steps.
Part 2, throughput at SB3's exact settings for SAC (batch 256, two 256-unit layers, one gradient step per
env step): steps/s of both libraries against the machine's ceiling measured in the same run (a bare eager
SAC update of the same size, timed alone, plus bare env steps, for the same work).
Each run is a fresh subprocess with torch.set_num_threads(1).

Usage: python benchmarks/bench_continuous.py [--seeds 0 1 2] [--algos sac td3 ddpg] [--libs rlstudy sb3 tianshou]
       [--sac-steps 3000] [--budget 20000] [--out PATH]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

ENV = "Pendulum-v1"
THRESHOLD = -200.0
EVAL_EVERY, EVAL_EPISODES, BUDGET = 2_000, 10, 20_000
OUT = Path(__file__).resolve().parent / "results" / "continuous.json"


def rlstudy_to_threshold(algo: str, seed: int, budget: int = BUDGET) -> dict[str, Any]:
    import rlstudy
    from rlstudy.io.logging import read_csv

    with tempfile.TemporaryDirectory() as tmp:
        agent = rlstudy.create(
            algo,
            ENV,
            seed=seed,
            run_dir=Path(tmp) / "run",
            quiet=True,
            overrides=[
                f"train.stop_at_return={THRESHOLD}",
                f"train.eval_every={EVAL_EVERY}",
                f"train.eval_episodes={EVAL_EPISODES}",
                "log.tensorboard=false",
                "checkpoint.save_best=false",
            ],
        )
        agent.train(budget)
        rows = read_csv(agent.run_dir / "evals.csv")
        hit = next((r for r in rows if float(r["mean_return"]) >= THRESHOLD), None)
        final = agent.evaluate(EVAL_EPISODES, seed=900_000 + seed)["mean_return"]
        out = {
            "reached": hit is not None,
            "step": int(hit["global_step"]) if hit else None,
            "seconds": float(hit["wall_time_s"]) if hit else agent.train_seconds,
            "final": final,
        }
        agent.close()
    return out


def sb3_model(algo: str, env: Any, seed: int) -> Any:
    from zoo_recipes import sb3_model as zoo_model

    return zoo_model(algo, ENV, seed, env=env)[0]  # zoo sac.yml / td3.yml / ddpg.yml Pendulum-v1


def sb3_to_threshold(algo: str, seed: int, budget: int = BUDGET) -> dict[str, Any]:
    import gymnasium as gym
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.evaluation import evaluate_policy

    class Clock(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.spent = 0.0
            self.t0 = time.perf_counter()
            self.hit: tuple[int, float] | None = None
            self.eval_env = gym.make(ENV)
            self.eval_env.reset(seed=(seed + 1) * 100_003)

        def _on_step(self) -> bool:
            if self.num_timesteps % EVAL_EVERY:
                return True
            t = time.perf_counter()
            train_s = t - self.t0 - self.spent  # training seconds so far, evaluations excluded
            mean, _ = evaluate_policy(self.model, self.eval_env, EVAL_EPISODES, deterministic=True)
            self.spent += time.perf_counter() - t
            if mean >= THRESHOLD:
                self.hit = (self.num_timesteps, train_s)
                return False
            return True

    model = sb3_model(algo, gym.make(ENV), seed)
    clock = Clock()
    model.learn(budget, callback=clock)
    final_env = gym.make(ENV)
    final_env.reset(seed=900_000 + seed)
    final, _ = evaluate_policy(model, final_env, EVAL_EPISODES, deterministic=True)
    seconds = clock.hit[1] if clock.hit else time.perf_counter() - clock.t0 - clock.spent
    return {
        "reached": clock.hit is not None,
        "step": clock.hit[0] if clock.hit else None,
        "seconds": seconds,
        "final": float(final),
    }


SB3_SAC = [
    "algo.batch_size=256",
    "algo.net.hidden=[256,256]",
    "algo.learning_starts=100",
    "algo.train_freq=1",
    "algo.gradient_steps=1",
    "algo.lr=3e-4",
    "env.num_envs=1",
    "train.eval_every=null",
    "log.tensorboard=false",
    "checkpoint.save_best=false",
]
"""rlstudy's SAC at SB3's own defaults (batch 256, [256, 256], one gradient step per env step)."""


def sac_at_sb3_settings(lib: str, env_id: str, steps: int, device: str = "cpu") -> dict[str, Any]:
    """Steps/s of training SAC at SB3's own settings on ``env_id``: rlstudy or SB3 (``lib``)."""
    if lib == "sb3":
        import gymnasium as gym
        from stable_baselines3 import SAC

        model = SAC("MlpPolicy", gym.make(env_id), learning_starts=100, seed=0, device=device)
        t0 = time.perf_counter()
        model.learn(steps)
        return {"sps": steps / (time.perf_counter() - t0)}
    import rlstudy

    with tempfile.TemporaryDirectory() as tmp:
        agent = rlstudy.create(
            "sac",
            env_id,
            run_dir=Path(tmp) / "run",
            quiet=True,
            total_steps=steps,
            device=device,
            overrides=SB3_SAC,
        )
        agent.train()
        sps = agent.global_step / agent.train_seconds
        agent.close()
    return {"sps": sps}


def throughput(lib: str, steps: int) -> dict[str, Any]:
    """SAC at SB3's exact settings: steps/s of training."""
    if lib in ("sb3", "rlstudy"):
        return sac_at_sb3_settings(lib, ENV, steps)
    # the ceiling: a bare eager SAC update (actor, twin critics, alpha) of the same size, and bare env steps
    import gymnasium as gym
    import numpy as np
    import torch
    from torch import nn

    def mlp(i: int, o: int) -> nn.Module:
        return nn.Sequential(nn.Linear(i, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, o))

    actor, q1, q2 = mlp(3, 2), mlp(4, 1), mlp(4, 1)
    q1t, q2t = mlp(4, 1), mlp(4, 1)
    log_alpha = torch.zeros(1, requires_grad=True)
    opt_a = torch.optim.Adam(actor.parameters(), 3e-4)
    opt_q = torch.optim.Adam([*q1.parameters(), *q2.parameters()], 3e-4)
    opt_al = torch.optim.Adam([log_alpha], 3e-4)
    B = 256
    s, a, r, s2 = torch.randn(B, 3), torch.rand(B, 1) * 2 - 1, torch.randn(B), torch.randn(B, 3)

    def sample(obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mu, ls = actor(obs).chunk(2, -1)
        u = mu + ls.clamp(-5, 2).exp() * torch.randn_like(mu)
        act = torch.tanh(u)
        logp = (-0.5 * ((u - mu) / ls.exp()) ** 2 - ls).sum(-1) - torch.log(1 - act.pow(2) + 1e-6).sum(-1)
        return act, logp

    def update() -> None:
        with torch.no_grad():
            a2, lp2 = sample(s2)
            x2 = torch.cat([s2, a2], -1)
            y = r + 0.99 * (torch.min(q1t(x2), q2t(x2)).squeeze(-1) - log_alpha.exp() * lp2)
        x = torch.cat([s, a], -1)
        lq = ((q1(x).squeeze(-1) - y) ** 2).mean() + ((q2(x).squeeze(-1) - y) ** 2).mean()
        opt_q.zero_grad()
        lq.backward()
        opt_q.step()
        an, lp = sample(s)
        xn = torch.cat([s, an], -1)
        la = (log_alpha.exp().detach() * lp - torch.min(q1(xn), q2(xn)).squeeze(-1)).mean()
        opt_a.zero_grad()
        la.backward()
        opt_a.step()
        lal = -(log_alpha * (lp.detach() - 1.0)).mean()
        opt_al.zero_grad()
        lal.backward()
        opt_al.step()
        with torch.no_grad():
            for t, o in ((q1t, q1), (q2t, q2)):
                for pt, po in zip(t.parameters(), o.parameters(), strict=True):
                    pt.lerp_(po, 0.005)

    for _ in range(50):
        update()
    t0 = time.perf_counter()
    for _ in range(steps - 100):
        update()
    update_s = time.perf_counter() - t0
    env = gym.make(ENV)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(np.array([0.0], dtype=np.float32))
        if term or trunc:
            env.reset()
    env_s = time.perf_counter() - t0
    return {"sps": steps / (update_s + env_s), "update_ms": 1e3 * update_s / (steps - 100), "env_s": env_s}


def worker(kind: str, lib: str, algo: str, n: int, budget: int) -> None:
    import torch

    torch.set_num_threads(1)
    if kind == "threshold":
        if lib == "tianshou":
            from tianshou_recipes import tianshou_to_threshold

            out = tianshou_to_threshold(algo, n, ENV, THRESHOLD, EVAL_EVERY, EVAL_EPISODES, budget)
            print(json.dumps(out))
            return
        fn = rlstudy_to_threshold if lib == "rlstudy" else sb3_to_threshold
        print(json.dumps(fn(algo, n, budget)))
    else:
        print(json.dumps(throughput(lib, n)))


def call(*args: str) -> dict[str, Any]:
    p = subprocess.run([sys.executable, __file__, "--worker", *args], capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(p.stderr[-3000:])
    return json.loads(p.stdout.strip().splitlines()[-1])


def summarize(runs: list[dict[str, Any]], algos: list[str], libs: list[str]) -> list[dict[str, Any]]:
    """Per algorithm and library: runs, how many reached the threshold, the median seconds (runs that never
    reached it count their full training time: ``includes_unreached``)."""
    out = []
    for algo in algos:
        row: dict[str, Any] = {"algo": algo}
        for lib in libs:
            mine = [r for r in runs if r["algo"] == algo and r["lib"] == lib]
            row[lib] = {
                "runs": len(mine),
                "reached": sum(r["reached"] for r in mine),
                "median_time_s": statistics.median(r["seconds"] for r in mine) if mine else None,
                "includes_unreached": any(not r["reached"] for r in mine),
            }
        out.append(row)
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--algos", nargs="+", default=["sac", "td3", "ddpg"])
    ap.add_argument("--libs", nargs="+", default=["rlstudy", "sb3", "tianshou"])
    ap.add_argument("--sac-steps", type=int, default=3_000)
    ap.add_argument("--budget", type=int, default=BUDGET, help="env steps per run at most (default 20000)")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--worker", nargs=5)
    a = ap.parse_args()
    if a.worker:
        worker(a.worker[0], a.worker[1], a.worker[2], int(a.worker[3]), int(a.worker[4]))
        return 0
    started = datetime.now(UTC).isoformat(timespec="seconds")
    runs: list[dict[str, Any]] = []
    for algo in a.algos:
        for seed in a.seeds:
            for lib in a.libs:
                print(f"{algo} {lib} seed {seed} ...", file=sys.stderr, flush=True)
                r = {"algo": algo, "lib": lib, "seed": seed}
                r.update(call("threshold", lib, algo, str(seed), str(a.budget)))
                print(f"    {r}", file=sys.stderr, flush=True)
                runs.append(r)
    thr = {
        lib: call("throughput", lib, "sac", str(a.sac_steps), "0") for lib in ("ceiling", "rlstudy", "sb3")
    }
    lines = [
        f"### {ENV}: training seconds to a deterministic evaluation mean >= {THRESHOLD:g} "
        f"({EVAL_EPISODES} episodes every {EVAL_EVERY:,} steps, budget {a.budget:,}, torch threads 1)",
        "",
        "| algo | library | seed | reached at step | seconds | final eval |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for r in runs:
        lines.append(
            f"| {r['algo']} | {r['lib']} | {r['seed']} | {r['step'] if r['reached'] else 'not reached'} | "
            f"{r['seconds']:.1f} | {r['final']:.1f} |"
        )
    peers = [lib for lib in a.libs if lib != "rlstudy"]
    lines += [
        "",
        "| algo | "
        + " | ".join(f"{lib} median s" for lib in a.libs)
        + " | "
        + " | ".join(f"rlstudy / {lib}" for lib in peers)
        + " |",
        "|---|" + "---:|" * (len(a.libs) + len(peers)),
    ]
    summary = summarize(runs, a.algos, a.libs)
    for row in summary:
        algo = row["algo"]
        med = {lib: row[lib]["median_time_s"] for lib in a.libs}
        cells = [f"{med[lib]:.1f}" for lib in a.libs]
        if "rlstudy" in med:
            cells += [f"{med['rlstudy'] / med[lib]:.2f}" for lib in peers]
        lines.append(f"| {algo} | " + " | ".join(cells) + " |")
    c = thr["ceiling"]
    lines += [
        "",
        f"SAC at SB3's settings ({a.sac_steps:,} steps): rlstudy {thr['rlstudy']['sps']:.1f} steps/s, "
        f"SB3 {thr['sb3']['sps']:.1f}, ceiling {c['sps']:.1f} (bare update {c['update_ms']:.2f} ms); "
        f"rlstudy at {thr['rlstudy']['sps'] / c['sps']:.0%} of the ceiling, SB3 at {thr['sb3']['sps'] / c['sps']:.0%}.",
    ]
    print("\n".join(lines))
    a.out.parent.mkdir(parents=True, exist_ok=True)
    settings = {
        "env_id": ENV,
        "threshold": THRESHOLD,
        "eval_every": EVAL_EVERY,
        "eval_episodes": EVAL_EPISODES,
    }
    settings |= {"budget": a.budget, "seeds": a.seeds, "algos": a.algos, "libs": a.libs, "torch_threads": 1}
    report = {
        "started_utc": started,
        "settings": settings,
        "runs": runs,
        "summary": summary,
        "throughput": thr,
    }
    a.out.write_text(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
