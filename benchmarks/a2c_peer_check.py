"""Is A2C's showing in the algorithm comparison the implementation? Stable-Baselines3's A2C with
the settings our ``walkers`` preset gives A2C (two hidden layers of 256 ReLU units for actor and
critic apart, RMSprop lr 3e-4 alpha 0.99 eps 1e-5, 8 envs x 5 steps, gamma 0.99, lambda 1, no
entropy bonus, value coefficient 0.5, gradient norm 0.5, orthogonal init) on the comparison's task and
budget, seeds 0-2, then 10 greedy evaluation episodes on a separate env as the study's protocol.

Usage: python benchmarks/a2c_peer_check.py [--env CartPole-v1] [--steps 200000] [--lr 3e-4]
           [--n-steps 5] [--seeds 0 1 2]
Prints one JSON line per seed and the mean; results: benchmarks/results/a2c_peer_check.jsonl.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

OUT = Path(__file__).resolve().parent / "results" / "a2c_peer_check.jsonl"


def run(env_id: str, steps: int, lr: float, n_steps: int, seed: int) -> dict:
    from stable_baselines3 import A2C
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)
    envs = make_vec_env(env_id, n_envs=8, seed=seed)
    model = A2C(
        "MlpPolicy",
        envs,
        learning_rate=lr,
        n_steps=n_steps,
        gamma=0.99,
        gae_lambda=1.0,
        ent_coef=0.0,
        vf_coef=0.5,
        max_grad_norm=0.5,
        rms_prop_eps=1e-5,
        use_rms_prop=True,
        policy_kwargs={"net_arch": {"pi": [256, 256], "vf": [256, 256]}, "activation_fn": torch.nn.ReLU},
        seed=seed,
        device="cpu",
    )
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - t0
    env = gym.make(env_id)
    returns = []
    for ep in range(10):
        obs, _ = env.reset(seed=10_000 + 100 * seed + ep)
        done, total = False, 0.0
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, term, trunc, _ = env.step(action)
            total += float(r)
            done = term or trunc
        returns.append(total)
    return {
        "library": "stable-baselines3",
        "env": env_id,
        "steps": steps,
        "lr": lr,
        "n_steps": n_steps,
        "seed": seed,
        "mean_return": float(np.mean(returns)),
        "wall_s": round(wall, 1),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="CartPole-v1")
    p.add_argument("--steps", type=int, default=200_000)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--n-steps", type=int, default=5)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    a = p.parse_args()
    rows = []
    for seed in a.seeds:
        row = run(a.env, a.steps, a.lr, a.n_steps, seed)
        rows.append(row)
        print(json.dumps(row), flush=True)
        OUT.parent.mkdir(parents=True, exist_ok=True)
        with OUT.open("a") as f:
            f.write(json.dumps(row) + "\n")
    print(f"mean over seeds {np.mean([r['mean_return'] for r in rows]):.1f}")


if __name__ == "__main__":
    main()
