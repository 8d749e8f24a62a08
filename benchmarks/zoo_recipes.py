"""Stable-Baselines3 recipes: rl-baselines3-zoo's tuned hyperparameters, written out as data, and a builder
that turns an entry into an SB3 model the way the zoo's ExperimentManager does.

Source: DLR-RM/rl-baselines3-zoo, ``hyperparams/<algo>.yml``, the entry named after the env (the file of each
entry is in its ``file`` field). The builder follows rl_zoo3/exp_manager.py: ``n_envs`` envs made with
``make_vec_env(env_id, n_envs, seed, vec_env_cls=DummyVecEnv)``; ``lin_<x>`` (learning rate, clip range) is
the zoo's ``linear_schedule(x)``, ``progress_remaining * x``; ``noise_type: normal`` with ``noise_std`` is
``NormalActionNoise(0, noise_std)`` on every action dimension; everything else goes to the algorithm's
constructor as it stands. ``n_timesteps`` is what the zoo passes to ``model.learn``.
"""

from __future__ import annotations

from typing import Any

_PENDULUM_TD3: dict[str, Any] = {
    "n_timesteps": 20_000,
    "policy": "MlpPolicy",
    "gamma": 0.98,
    "buffer_size": 200_000,
    "learning_starts": 10_000,
    "noise_type": "normal",
    "noise_std": 0.1,
    "gradient_steps": 1,
    "train_freq": 1,
    "learning_rate": 1e-3,
    "policy_kwargs": {"net_arch": [400, 300]},
}
ZOO: dict[tuple[str, str], dict[str, Any]] = {
    ("ppo", "CartPole-v1"): {
        "file": "hyperparams/ppo.yml",
        "n_envs": 8,
        "n_timesteps": 100_000,
        "policy": "MlpPolicy",
        "n_steps": 32,
        "batch_size": 256,
        "gae_lambda": 0.8,
        "gamma": 0.98,
        "n_epochs": 20,
        "ent_coef": 0.0,
        "learning_rate": "lin_0.001",
        "clip_range": "lin_0.2",
    },
    ("dqn", "CartPole-v1"): {
        "file": "hyperparams/dqn.yml",
        "n_timesteps": 50_000,
        "policy": "MlpPolicy",
        "learning_rate": 2.3e-3,
        "batch_size": 64,
        "buffer_size": 100_000,
        "learning_starts": 1_000,
        "gamma": 0.99,
        "target_update_interval": 10,
        "train_freq": 256,
        "gradient_steps": 128,
        "exploration_fraction": 0.16,
        "exploration_final_eps": 0.04,
        "policy_kwargs": {"net_arch": [256, 256]},
    },
    # the entry's ParallelTrainCallback is commented out in the file
    ("sac", "Pendulum-v1"): {
        "file": "hyperparams/sac.yml",
        "n_timesteps": 20_000,
        "policy": "MlpPolicy",
        "learning_rate": 1e-3,
    },
    ("td3", "Pendulum-v1"): {"file": "hyperparams/td3.yml", **_PENDULUM_TD3},
    ("ddpg", "Pendulum-v1"): {"file": "hyperparams/ddpg.yml", **_PENDULUM_TD3},
}
# keys of an entry that are not constructor arguments
_NOT_KWARGS = ("file", "n_envs", "n_timesteps", "policy", "noise_type", "noise_std")


def zoo_entry(algo: str, env_id: str) -> dict[str, Any]:
    try:
        return dict(ZOO[(algo, env_id)])
    except KeyError:
        raise KeyError(f"no rl-baselines3-zoo entry here for {algo} on {env_id}") from None


def linear_schedule(initial: float):
    """The zoo's ``lin_<x>``: SB3 calls it with progress_remaining, 1 -> 0 over the run."""

    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    return schedule


def sb3_model(
    algo: str, env_id: str, seed: int, device: str = "cpu", env: Any = None, **overrides: Any
) -> tuple[Any, int]:
    """The zoo's model for ``algo`` on ``env_id`` and its ``n_timesteps``. ``env`` (optional) replaces the
    zoo's ``make_vec_env`` envs; ``overrides`` replace entries of the recipe (before translation)."""
    import numpy as np
    import stable_baselines3
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import DummyVecEnv

    hp = {**zoo_entry(algo, env_id), **overrides}
    if env is None:
        env = make_vec_env(env_id, n_envs=hp.get("n_envs", 1), seed=seed, vec_env_cls=DummyVecEnv)
    kwargs = {k: v for k, v in hp.items() if k not in _NOT_KWARGS}
    for key, value in kwargs.items():
        if isinstance(value, str) and value.startswith("lin_"):
            kwargs[key] = linear_schedule(float(value[len("lin_") :]))
    if hp.get("noise_type") is not None:
        if hp["noise_type"] != "normal":
            raise ValueError(f"noise type {hp['noise_type']!r} not translated here")
        n = int(np.prod(env.action_space.shape))
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n), hp["noise_std"] * np.ones(n))
    cls = getattr(stable_baselines3, algo.upper())
    model = cls(hp["policy"], env, seed=seed, device=device, verbose=0, **kwargs)
    return model, int(hp["n_timesteps"])
