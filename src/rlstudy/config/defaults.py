"""Built-in tuned defaults, per algorithm and environment family, then per env id.

Values follow rl-baselines3-zoo's tuned hyperparameters (hyperparams/<algo>.yml) where the zoo has them,
so that ``rlstudy train ALGO ENV`` learns well without a config file. Layering, lowest first:
schema defaults < family defaults < env-id defaults < config file < CLI flags < --set overrides.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

FAMILIES = ("classic", "atari", "mujoco")

FAMILY_DEFAULTS: dict[tuple[str, str], dict[str, Any]] = {
    ("ppo", "classic"): {
        "env": {"num_envs": 8},
        "algo": {"n_steps": 256, "batch_size": 64, "epochs": 10, "lr": 3e-4, "gae_lambda": 0.95},
    },
    # zoo atari: 8 envs, n_steps 128, 4 epochs, batch 256, lin_2.5e-4, clip lin_0.1, ent 0.01
    ("ppo", "atari"): {
        "env": {"num_envs": 8},
        "algo": {
            "n_steps": 128,
            "epochs": 4,
            "batch_size": 256,
            "lr": "lin_2.5e-4",
            "clip": "lin_0.1",
            "ent_coef": 0.01,
            "vf_coef": 0.5,
            "max_grad_norm": 0.5,
        },
        "train": {"eval_every": 100_000, "eval_episodes": 5},
    },
    # zoo mujoco (normalised obs and rewards, 1 env, 2048-step rollouts)
    ("ppo", "mujoco"): {
        "env": {"num_envs": 1, "normalize_obs": True, "normalize_reward": True},
        "algo": {
            "n_steps": 2048,
            "batch_size": 64,
            "epochs": 10,
            "lr": 3e-4,
            "gae_lambda": 0.95,
            "gamma": 0.99,
            "clip": 0.2,
            "ent_coef": 0.0,
            "log_std_init": 0.0,
        },
        "train": {"total_steps": 1_000_000, "eval_every": 50_000},
    },
    ("dqn", "classic"): {
        "env": {"num_envs": 1},
        "algo": {"lr": 1e-4, "buffer_size": 50_000, "learning_starts": 1_000, "batch_size": 64},
    },
    # zoo atari: buffer 100k, lr 1e-4, batch 32, learning_starts 100k, target every 1k, train every 4
    ("dqn", "atari"): {
        "env": {"num_envs": 1},
        "algo": {
            "lr": 1e-4,
            "buffer_size": 100_000,
            "batch_size": 32,
            "learning_starts": 100_000,
            "target_update_interval": 1_000,
            "train_freq": 4,
            "gradient_steps": 1,
            "epsilon": {"schedule": "linear", "start": 1.0, "end": 0.01, "decay_steps": 1_000_000},
        },
        "train": {"total_steps": 10_000_000, "eval_every": 250_000, "eval_episodes": 5},
    },
}

ENV_DEFAULTS: dict[tuple[str, str], dict[str, Any]] = {
    # zoo ppo.yml CartPole-v1
    ("ppo", "CartPole-v1"): {
        "env": {"num_envs": 8},
        "algo": {
            "n_steps": 32,
            "batch_size": 256,
            "gae_lambda": 0.8,
            "gamma": 0.98,
            "epochs": 20,
            "ent_coef": 0.0,
            "lr": "lin_0.001",
            "clip": "lin_0.2",
        },
        "train": {"total_steps": 100_000, "eval_every": 5_000, "eval_episodes": 20},
    },
    # zoo dqn.yml CartPole-v1 (exploration_fraction 0.16 of its 5e4 steps = 8,000 steps)
    ("dqn", "CartPole-v1"): {
        "env": {"num_envs": 1},
        "algo": {
            "lr": 2.3e-3,
            "batch_size": 64,
            "buffer_size": 100_000,
            "learning_starts": 1_000,
            "gamma": 0.99,
            "target_update_interval": 10,
            "train_freq": 256,
            "gradient_steps": 128,
            "epsilon": {"schedule": "linear", "start": 1.0, "end": 0.04, "decay_steps": 8_000},
            "net": {"hidden": [256, 256], "activation": "relu", "ortho_init": False},
        },
        "train": {"total_steps": 100_000, "eval_every": 5_000, "eval_episodes": 20},
    },
}


def is_atari(env_id: str) -> bool:
    return env_id.startswith("ALE/") or "NoFrameskip" in env_id


def env_family(env_id: str) -> str:
    """classic, atari or mujoco, from the id and the registered entry point."""
    if is_atari(env_id):
        return "atari"
    spec = gym.registry.get(env_id)
    entry = str(spec.entry_point) if spec is not None else ""
    return "mujoco" if "mujoco" in entry else "classic"


def builtin_defaults(algo: str, env_id: str) -> list[dict[str, Any]]:
    """The default layers for this pair, lowest first."""
    layers = []
    fam = FAMILY_DEFAULTS.get((algo, env_family(env_id)))
    if fam:
        layers.append(fam)
    spec = ENV_DEFAULTS.get((algo, env_id))
    if spec:
        layers.append(spec)
    return layers
