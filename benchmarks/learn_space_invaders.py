"""Learning check (not in CI): PPO on ALE/SpaceInvaders-v5 for 2,000,000 frames (500,000 agent steps
at frame skip 4), then its evaluation score (whole games, raw score, 10 games, greedy and sampled
actions) against a uniformly random agent's on the same evaluation envs and seeds.

``--lib sb3`` trains Stable-Baselines3's PPO instead, with the zoo's Atari recipe (AtariWrapper:
no-op starts, fire reset, episodic life and sign-clipped rewards in training; 8 envs, n_steps 128,
4 epochs, batch 256, lr and clip lin_2.5e-4 / lin_0.1, ent 0.01) on the same v5 game (sticky
actions 0.25), evaluated on SB3's own wrappers with whole games and raw rewards.

Usage: python benchmarks/learn_space_invaders.py [--lib rlstudy|sb3] [--frames 2000000] [--games 10]
       [--set KEY=VALUE ...] [--run-dir DIR] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

import rlstudy
from rlstudy.analysis.evaluate import run_episodes
from rlstudy.envs.factory import make_vec_env

GAME = "ALE/SpaceInvaders-v5"
RESULTS = Path(__file__).resolve().parent / "results"


def random_score(agent: Any, games: int) -> tuple[float, float]:
    envs = make_vec_env(agent.config.env, num_envs=min(5, games))
    n = int(envs.single_action_space.n)
    gen = torch.Generator().manual_seed(0)

    def random_policy(obs: torch.Tensor) -> torch.Tensor:
        return torch.randint(0, n, (obs.shape[0],), generator=gen)

    rand = run_episodes(envs, random_policy, torch.as_tensor, lambda x: x.numpy(), games, seed=7)
    envs.close()
    return float(np.mean(rand.returns)), float(np.std(rand.returns))


def run_rlstudy(a: argparse.Namespace) -> dict[str, Any]:
    agent = rlstudy.create(
        "ppo",
        GAME,
        seed=a.seed,
        run_dir=a.run_dir,
        total_steps=a.frames // 4,
        quiet=True,
        overwrite=True,
        overrides=["train.eval_every=100000", "train.eval_episodes=5", *a.set],
    )
    t0 = time.perf_counter()
    agent.train()
    wall = time.perf_counter() - t0
    greedy = agent.evaluate(a.games, seed=7)
    sampled = agent.evaluate(a.games, deterministic=False, seed=7)
    rmean, rstd = random_score(agent, a.games)
    out = {
        "lib": "rlstudy",
        "overrides": a.set,
        "frames": agent.global_step * 4,
        "train_seconds": agent.train_seconds,
        "wall_seconds": wall,
        "greedy_mean": greedy["mean_return"],
        "greedy_std": greedy["std_return"],
        "greedy_returns": greedy["returns"],
        "greedy_action_entropy": greedy["action_entropy"],
        "sampled_mean": sampled["mean_return"],
        "sampled_std": sampled["std_return"],
        "sampled_returns": sampled["returns"],
        "random_mean": rmean,
        "random_std": rstd,
    }
    agent.close()
    return out


def run_sb3(a: argparse.Namespace) -> dict[str, Any]:
    import ale_py
    import gymnasium as gym
    from stable_baselines3 import PPO as SB3PPO
    from stable_baselines3.common.env_util import make_atari_env
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import VecFrameStack

    gym.register_envs(ale_py)
    torch.set_num_threads(2)
    kwargs = {"frameskip": 1, "repeat_action_probability": 0.25}
    env = VecFrameStack(make_atari_env(GAME, n_envs=8, seed=a.seed, env_kwargs=kwargs), 4)

    def lin(v: float):
        return lambda progress: progress * v

    model = SB3PPO(
        "CnnPolicy",
        env,
        n_steps=128,
        n_epochs=4,
        batch_size=256,
        learning_rate=lin(2.5e-4),
        clip_range=lin(0.1),
        ent_coef=0.01,
        vf_coef=0.5,
        seed=a.seed,
        device="cpu",
    )
    t0 = time.perf_counter()
    model.learn(a.frames // 4)
    wall = time.perf_counter() - t0
    out: dict[str, Any] = {"lib": "sb3", "frames": int(model.num_timesteps) * 4, "train_seconds": wall}
    for name, det in (("greedy", True), ("sampled", False)):
        ev = VecFrameStack(
            make_atari_env(
                GAME,
                n_envs=5,
                seed=7,
                env_kwargs=kwargs,
                wrapper_kwargs={"terminal_on_life_loss": False, "clip_reward": False},
            ),
            4,
        )
        rets, _ = evaluate_policy(
            model, ev, n_eval_episodes=a.games, deterministic=det, return_episode_rewards=True
        )
        out[f"{name}_mean"], out[f"{name}_std"] = float(np.mean(rets)), float(np.std(rets))
        out[f"{name}_returns"] = [float(r) for r in rets]
        ev.close()
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--lib", choices=("rlstudy", "sb3"), default="rlstudy")
    ap.add_argument("--frames", type=int, default=2_000_000)
    ap.add_argument("--games", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], help="config override for rlstudy, KEY=VALUE")
    ap.add_argument("--run-dir", type=Path, default=Path("runs/learn-space-invaders-ppo"))
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    result = run_rlstudy(a) if a.lib == "rlstudy" else run_sb3(a)
    out = a.out or RESULTS / f"space_invaders_ppo_{a.lib}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(json.dumps({k: v for k, v in result.items() if not k.endswith("returns")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
