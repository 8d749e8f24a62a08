"""Learning check (not in CI): PPO with the built-in Atari defaults on ALE/SpaceInvaders-v5 for
2,000,000 frames (500,000 agent steps at frame skip 4), then its evaluation score (whole games, raw
score, 10 games) against a uniformly random agent's on the same evaluation envs and seeds.

Usage: python benchmarks/learn_space_invaders.py [--frames 2000000] [--games 10] [--run-dir DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

import rlstudy
from rlstudy.analysis.evaluate import run_episodes
from rlstudy.envs.factory import make_vec_env

OUT = Path(__file__).resolve().parent / "results" / "space_invaders_ppo.json"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=2_000_000)
    ap.add_argument("--games", type=int, default=10)
    ap.add_argument("--run-dir", type=Path, default=Path("runs/learn-space-invaders-ppo"))
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args()
    steps = a.frames // 4
    agent = rlstudy.create(
        "ppo",
        "ALE/SpaceInvaders-v5",
        seed=0,
        run_dir=a.run_dir,
        total_steps=steps,
        quiet=True,
        overwrite=True,
        overrides=["train.eval_every=100000", "train.eval_episodes=5"],
    )
    t0 = time.perf_counter()
    agent.train()
    wall = time.perf_counter() - t0
    trained = agent.evaluate(a.games, seed=7)
    envs = make_vec_env(agent.config.env, num_envs=min(5, a.games), training=False)
    n = int(envs.single_action_space.n)
    gen = torch.Generator().manual_seed(0)

    def random_policy(obs: torch.Tensor) -> torch.Tensor:
        return torch.randint(0, n, (obs.shape[0],), generator=gen)

    rand = run_episodes(envs, random_policy, torch.as_tensor, lambda x: x.numpy(), a.games, seed=7)
    result = {
        "frames": agent.global_step * 4,
        "train_seconds": agent.train_seconds,
        "wall_seconds": wall,
        "ppo_mean": trained["mean_return"],
        "ppo_std": trained["std_return"],
        "ppo_returns": trained["returns"],
        "random_mean": float(np.mean(rand.returns)),
        "random_std": float(np.std(rand.returns)),
        "random_returns": rand.returns,
    }
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(result, indent=2))
    print(json.dumps({k: v for k, v in result.items() if not k.endswith("returns")}))
    agent.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
