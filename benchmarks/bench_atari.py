"""Atari throughput: rlstudy vs Stable-Baselines3 on ALE/SpaceInvaders-v5, and the machine's ceiling.

For PPO (8 envs, 128-step rollouts, 4 epochs of 256-sample minibatches, Nature CNN) and DQN (1 env,
train every 4 steps, batch 32, Nature CNN) at identical hyperparameters, each library trains for the
same number of env steps in a fresh subprocess; we report env steps per second of training. The
ceiling is the same work done bare, measured in the same run: the vector env stepped with random
actions, plus the network's forward passes for acting and its forward+backward+Adam passes for the
updates. Replay memory per transition is reported from each library's buffer.

Usage: python benchmarks/bench_atari.py [--ppo-steps 16384] [--dqn-steps 6000] [--threads 2] [--device cpu|cuda]
       [--out PATH]   (--device cuda: both libraries and the ceiling on the same GPU)
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

GAME = "ALE/SpaceInvaders-v5"
PPO = {"n_envs": 8, "n_steps": 128, "epochs": 4, "batch": 256, "lr": 2.5e-4, "clip": 0.1, "ent": 0.01}
DQN = {"batch": 32, "train_freq": 4, "learning_starts": 1000, "buffer": 20_000, "lr": 1e-4, "target": 1000}
OUT = Path(__file__).resolve().parent / "results" / "atari.json"


def run_rlstudy(algo: str, steps: int, device: str = "cpu") -> dict[str, Any]:
    import rlstudy

    common = ["log.tensorboard=false", "train.eval_every=null", "checkpoint.save_best=false"]
    if algo == "ppo":
        over = [
            f"algo.n_steps={PPO['n_steps']}",
            f"algo.epochs={PPO['epochs']}",
            f"algo.batch_size={PPO['batch']}",
            f"algo.lr={PPO['lr']}",
            f"algo.clip={PPO['clip']}",
            f"algo.ent_coef={PPO['ent']}",
        ]
        n_envs = PPO["n_envs"]
    else:
        over = [
            f"algo.batch_size={DQN['batch']}",
            f"algo.train_freq={DQN['train_freq']}",
            f"algo.learning_starts={DQN['learning_starts']}",
            f"algo.buffer_size={DQN['buffer']}",
            f"algo.lr={DQN['lr']}",
            f"algo.target_update_interval={DQN['target']}",
        ]
        n_envs = 1
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        agent = rlstudy.create(
            algo,
            GAME,
            run_dir=Path(tmp) / "run",
            quiet=True,
            num_envs=n_envs,
            total_steps=steps,
            device=device,
            overrides=[*common, *over, "checkpoint.save_replay=false"],
        )
        t0 = time.perf_counter()
        agent.train()
        wall = time.perf_counter() - t0
        out = {"steps": agent.global_step, "train_s": agent.train_seconds, "wall_s": wall}
        replay = getattr(agent._trainer, "replay", None)
        if replay is not None and hasattr(replay, "bytes_per_transition"):
            out["replay_bytes_per_transition"] = replay.bytes_per_transition()
        agent.close()
    out["sps"] = out["steps"] / out["train_s"]
    return out


def run_sb3(algo: str, steps: int, device: str = "cpu") -> dict[str, Any]:
    import ale_py
    import gymnasium as gym
    from stable_baselines3 import DQN as SB3DQN
    from stable_baselines3 import PPO as SB3PPO
    from stable_baselines3.common.env_util import make_atari_env
    from stable_baselines3.common.vec_env import VecFrameStack

    gym.register_envs(ale_py)
    kwargs = {"frameskip": 1, "repeat_action_probability": 0.25}
    if algo == "ppo":
        env = VecFrameStack(make_atari_env(GAME, n_envs=PPO["n_envs"], seed=0, env_kwargs=kwargs), 4)
        model = SB3PPO(
            "CnnPolicy",
            env,
            n_steps=PPO["n_steps"],
            n_epochs=PPO["epochs"],
            batch_size=PPO["batch"],
            learning_rate=PPO["lr"],
            clip_range=PPO["clip"],
            ent_coef=PPO["ent"],
            vf_coef=0.5,
            seed=0,
            device=device,
        )
    else:
        env = VecFrameStack(make_atari_env(GAME, n_envs=1, seed=0, env_kwargs=kwargs), 4)
        model = SB3DQN(
            "CnnPolicy",
            env,
            batch_size=DQN["batch"],
            train_freq=DQN["train_freq"],
            learning_starts=DQN["learning_starts"],
            buffer_size=DQN["buffer"],
            learning_rate=DQN["lr"],
            target_update_interval=DQN["target"],
            optimize_memory_usage=False,
            seed=0,
            device=device,
        )
    t0 = time.perf_counter()
    model.learn(steps)
    wall = time.perf_counter() - t0
    out = {
        "steps": int(model.num_timesteps),
        "train_s": wall,
        "wall_s": wall,
        "sps": model.num_timesteps / wall,
    }
    if algo == "dqn":
        rb = model.replay_buffer
        out["replay_bytes_per_transition"] = (
            rb.observations.nbytes
            + rb.next_observations.nbytes
            + rb.actions.nbytes
            + rb.rewards.nbytes
            + rb.dones.nbytes
        ) / rb.buffer_size
    return out


def run_ceiling(algo: str, steps: int, device: str = "cpu") -> dict[str, Any]:
    """The same work, bare: vector env steps with random actions + network passes."""
    import numpy as np
    import torch

    from rlstudy.config.schema import EnvConfig, NetConfig
    from rlstudy.envs.factory import make_vec_env
    from rlstudy.nets.cnn import NatureCNN

    n_envs = PPO["n_envs"] if algo == "ppo" else 1
    envs = make_vec_env(EnvConfig(id=GAME, num_envs=n_envs), seed=0)
    envs.reset(seed=0)
    n_act = int(envs.single_action_space.n)
    vec_steps = steps // n_envs
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(vec_steps):
        envs.step(rng.integers(0, n_act, n_envs))
    env_s = time.perf_counter() - t0
    dev = torch.device(device)
    net = torch.nn.Sequential(NatureCNN(4, 84, NetConfig().ortho_init), torch.nn.Linear(512, n_act + 1)).to(
        dev
    )
    opt = torch.optim.Adam(net.parameters(), lr=1e-4)
    obs = torch.randint(0, 255, (n_envs, 4, 84, 84), dtype=torch.uint8)
    sync = torch.cuda.synchronize if dev.type == "cuda" else (lambda: None)
    t0 = time.perf_counter()
    with torch.inference_mode():
        for _ in range(vec_steps):  # each step's observation crosses to the device, its action comes back
            net(obs.to(dev)).argmax(-1).cpu()
    act_s = time.perf_counter() - t0
    if algo == "ppo":
        updates = (
            (steps // (PPO["n_envs"] * PPO["n_steps"]))
            * PPO["epochs"]
            * (PPO["n_envs"] * PPO["n_steps"] // PPO["batch"])
        )
        batch, extra_forward = PPO["batch"], 0
    else:
        updates = max(steps - DQN["learning_starts"], 0) // DQN["train_freq"]
        batch, extra_forward = DQN["batch"], 1  # the target network's forward pass on next_obs
    x = torch.randint(0, 255, (batch, 4, 84, 84), dtype=torch.uint8)
    t0 = time.perf_counter()
    x = x.to(dev)
    for _ in range(updates):
        for _ in range(extra_forward):
            with torch.no_grad():
                net(x)
        loss = net(x).pow(2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    sync()
    update_s = time.perf_counter() - t0
    total = env_s + act_s + update_s
    return {
        "steps": steps,
        "env_s": env_s,
        "act_s": act_s,
        "update_s": update_s,
        "updates": updates,
        "train_s": total,
        "sps": steps / total,
    }


def worker(lib: str, algo: str, steps: int, threads: int, device: str = "cpu") -> None:
    import torch

    torch.set_num_threads(threads)
    fn = {"rlstudy": run_rlstudy, "sb3": run_sb3, "ceiling": run_ceiling}[lib]
    print(json.dumps(fn(algo, steps, device)))


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--ppo-steps", type=int, default=16_384)
    p.add_argument("--dqn-steps", type=int, default=6_000)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--device", default="cpu", choices=["cpu", "cuda"])
    p.add_argument("--out", type=Path, default=OUT)
    p.add_argument("--worker", nargs=3, metavar=("LIB", "ALGO", "STEPS"))
    a = p.parse_args()
    if a.worker:
        worker(a.worker[0], a.worker[1], int(a.worker[2]), a.threads, a.device)
        return 0
    results: dict[str, dict[str, Any]] = {}
    for algo, steps in (("ppo", a.ppo_steps), ("dqn", a.dqn_steps)):
        for lib in ("ceiling", "rlstudy", "sb3"):
            print(f"{algo} {lib} ...", file=sys.stderr, flush=True)
            cmd = [sys.executable, __file__, "--threads", str(a.threads), "--device", a.device]
            cmd += ["--worker", lib, algo, str(steps)]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                print(proc.stderr[-2000:], file=sys.stderr)
                return 1
            results[f"{algo}/{lib}"] = json.loads(proc.stdout.strip().splitlines()[-1])
            print(f"    {results[f'{algo}/{lib}']['sps']:.1f} steps/s", file=sys.stderr)
    lines = [
        f"### {GAME}: training steps/s at identical hyperparameters (torch threads {a.threads}, device {a.device})",
        "",
        "| algo | rlstudy | SB3 | ceiling | rlstudy / SB3 | rlstudy / ceiling | replay bytes/transition (rlstudy, SB3) |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for algo in ("ppo", "dqn"):
        r, s, c = (results[f"{algo}/{k}"] for k in ("rlstudy", "sb3", "ceiling"))
        mem = ""
        if "replay_bytes_per_transition" in r:
            mem = f"{r['replay_bytes_per_transition']:,.0f}, {s.get('replay_bytes_per_transition', 0):,.0f}"
        lines.append(
            f"| {algo} | {r['sps']:.1f} | {s['sps']:.1f} | {c['sps']:.1f} | {r['sps'] / s['sps']:.2f} | "
            f"{r['sps'] / c['sps']:.2f} | {mem} |"
        )
    print("\n".join(lines))
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(
        json.dumps(
            {
                "game": GAME,
                "threads": a.threads,
                "device": a.device,
                "ppo": PPO,
                "dqn": DQN,
                "results": results,
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
