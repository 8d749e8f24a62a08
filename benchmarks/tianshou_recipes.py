"""Tianshou 2.0.1 agents trained with Tianshou's own published recipes, measured with the benchmark protocol.

``tianshou_to_threshold`` trains SAC, TD3 or DDPG on Pendulum-v1 with the hyperparameters of Tianshou's
test/continuous scripts and reports the training seconds until a deterministic evaluation (separate plain
``gym.make`` env, evaluation time excluded from the clock) reaches the threshold, exactly as
bench_continuous.py does for rlstudy and SB3. ``tianshou_sac_run`` trains Tianshou's MuJoCo SAC recipe
(examples/mujoco/mujoco_sac.py) for a fixed number of env steps and reports its throughput and final return.

Training is a manual loop over Tianshou's own pieces (what ``OffPolicyTrainer`` does per training step):
``Collector.collect(n_step=step_per_collect)`` on a ``DummyVectorEnv``, then
``round(step_per_collect * update_per_step)`` calls of ``algorithm.update(buffer=..., sample_size=batch)``,
both inside ``policy_within_training_step(policy)``. Env steps are counted over all training envs. The clock
starts once the networks, envs, buffer and collector are built (as SB3's model is built before its clock).
Each call should run in a fresh process with ``torch.set_num_threads(1)``.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
import torch

if TYPE_CHECKING:
    from tianshou.algorithm.algorithm_base import OffPolicyAlgorithm, Policy
    from tianshou.data import Collector, ReplayBuffer

# Tianshou's published recipes, as used here. Sources (thu-ml/tianshou):
# - "sac": test/continuous/test_sac_with_il.py, the 2.0 version (tianshou.algorithm.SAC, AutoAlpha,
#   AdamOptimizerFactory): every value below is that script's default. Its ContinuousActorProbabilistic is
#   unbounded with a state-independent sigma (conditioned_sigma left at False); SACPolicy squashes with tanh
#   and scales to the action range (action_scaling=True, no bound method).
# - "ddpg": test/continuous/test_ddpg.py, the 2.0 version (tianshou.algorithm.DDPG): every value is that
#   script's default. The actor is ContinuousActorDeterministic(max_action=env max action), the policy keeps
#   its defaults (action_scaling=True, action_bound_method="clip"), exactly as the script builds it.
# - "td3": test/continuous/test_td3.py. No 2.0 version of this file was found; the values are the defaults of
#   its 1.x versions (commits 002ffd9e, 8ac36414), which agree with each other and share every setting with
#   test_ddpg.py except the TD3-specific ones. Note actor_lr is 1e-4 there (not 1e-3). Neither test script
#   collects random actions before training, so neither does this (start_timesteps 0).
# - "sac_mujoco": examples/mujoco/mujoco_sac.py, the 2.0 version: its defaults (auto_alpha off, so alpha
#   fixed at 0.2; actor with conditioned_sigma=True; 10,000 uniform random steps collected before training;
#   a plain ReplayBuffer for its single training env; obs_norm=False).
# Not part of the recipes: the benchmark's own evaluation protocol and stopping rule.
# what test_td3.py and test_ddpg.py share
_DETERMINISTIC_PENDULUM: dict[str, Any] = {
    "training_envs": 8,
    "step_per_collect": 8,
    "update_per_step": 0.125,
    "batch_size": 128,
    "hidden_sizes": [128, 128],
    "actor_lr": 1e-4,
    "critic_lr": 1e-3,
    "exploration_noise": 0.1,
    "gamma": 0.99,
    "tau": 0.005,
    "n_step": 3,
    "buffer_size": 20_000,
    "start_timesteps": 0,
}
RECIPES: dict[str, dict[str, Any]] = {
    "sac": {
        "source": "tianshou test/continuous/test_sac_with_il.py (2.0)",
        "training_envs": 10,
        "step_per_collect": 10,
        "update_per_step": 0.1,
        "batch_size": 128,
        "hidden_sizes": [128, 128],
        "actor_lr": 1e-3,
        "critic_lr": 1e-3,
        "auto_alpha": True,
        "alpha_lr": 3e-4,
        "target_entropy": "-action_dim",
        "conditioned_sigma": False,
        "gamma": 0.99,
        "tau": 0.005,
        "n_step": 3,
        "buffer_size": 20_000,
        "start_timesteps": 0,
    },
    "td3": {
        **_DETERMINISTIC_PENDULUM,
        "source": "tianshou test/continuous/test_td3.py (1.x defaults; no 2.0 copy found)",
        "policy_noise": 0.2,
        "noise_clip": 0.5,
        "update_actor_freq": 2,
    },
    "ddpg": {**_DETERMINISTIC_PENDULUM, "source": "tianshou test/continuous/test_ddpg.py (2.0)"},
    "sac_mujoco": {
        "source": "tianshou examples/mujoco/mujoco_sac.py (2.0)",
        "training_envs": 1,
        "step_per_collect": 1,
        "update_per_step": 1,
        "batch_size": 256,
        "hidden_sizes": [256, 256],
        "actor_lr": 1e-3,
        "critic_lr": 1e-3,
        "auto_alpha": False,
        "alpha": 0.2,
        "conditioned_sigma": True,
        "gamma": 0.99,
        "tau": 0.005,
        "n_step": 1,
        "buffer_size": 1_000_000,
        "start_timesteps": 10_000,
    },
}


def _seed(seed: int) -> None:
    np.random.seed(seed)
    torch.manual_seed(seed)


def _spec_env(env_id: str) -> gym.Env:
    """An env only read for its spaces."""
    env = gym.make(env_id)
    env.close()
    return env


def _build(algo: str, env: gym.Env, recipe: dict[str, Any]) -> OffPolicyAlgorithm:
    """The networks, policy and algorithm of a recipe, built the way Tianshou's scripts build them."""
    from tianshou.algorithm import DDPG, SAC, TD3
    from tianshou.algorithm.modelfree.ddpg import ContinuousDeterministicPolicy
    from tianshou.algorithm.modelfree.sac import AutoAlpha, SACPolicy
    from tianshou.algorithm.optim import AdamOptimizerFactory
    from tianshou.exploration import GaussianNoise
    from tianshou.utils.net.common import Net
    from tianshou.utils.net.continuous import (
        ContinuousActorDeterministic,
        ContinuousActorProbabilistic,
        ContinuousCritic,
    )
    from tianshou.utils.space_info import SpaceInfo

    info = SpaceInfo.from_env(env)
    obs_shape, act_shape = info.observation_info.obs_shape, info.action_info.action_shape
    hidden = recipe["hidden_sizes"]

    def critic() -> ContinuousCritic:
        net = Net(state_shape=obs_shape, action_shape=act_shape, hidden_sizes=hidden, concat=True)
        return ContinuousCritic(preprocess_net=net)

    actor_optim = AdamOptimizerFactory(lr=recipe["actor_lr"])
    critic_optim = AdamOptimizerFactory(lr=recipe["critic_lr"])
    common = {"tau": recipe["tau"], "gamma": recipe["gamma"], "n_step_return_horizon": recipe["n_step"]}
    if algo == "sac":
        actor = ContinuousActorProbabilistic(
            preprocess_net=Net(state_shape=obs_shape, hidden_sizes=hidden),
            action_shape=act_shape,
            unbounded=True,
            conditioned_sigma=recipe["conditioned_sigma"],
        )
        alpha: float | AutoAlpha = recipe.get("alpha", 0.2)
        if recipe["auto_alpha"]:
            alpha_optim = AdamOptimizerFactory(lr=recipe["alpha_lr"])
            alpha = AutoAlpha(target_entropy=-info.action_info.action_dim, log_alpha=0.0, optim=alpha_optim)
        return SAC(
            policy=SACPolicy(actor=actor, action_space=env.action_space),
            policy_optim=actor_optim,
            critic=critic(),
            critic_optim=critic_optim,
            critic2=critic(),
            critic2_optim=AdamOptimizerFactory(lr=recipe["critic_lr"]),
            alpha=alpha,
            **common,
        )
    actor_d = ContinuousActorDeterministic(
        preprocess_net=Net(state_shape=obs_shape, hidden_sizes=hidden),
        action_shape=act_shape,
        max_action=info.action_info.max_action,
    )
    policy = ContinuousDeterministicPolicy(
        actor=actor_d,
        exploration_noise=GaussianNoise(sigma=recipe["exploration_noise"]),
        action_space=env.action_space,
    )
    if algo == "td3":
        return TD3(
            policy=policy,
            policy_optim=actor_optim,
            critic=critic(),
            critic_optim=critic_optim,
            critic2=critic(),
            critic2_optim=AdamOptimizerFactory(lr=recipe["critic_lr"]),
            policy_noise=recipe["policy_noise"],
            update_actor_freq=recipe["update_actor_freq"],
            noise_clip=recipe["noise_clip"],
            **common,
        )
    if algo == "ddpg":
        return DDPG(
            policy=policy, policy_optim=actor_optim, critic=critic(), critic_optim=critic_optim, **common
        )
    raise ValueError(f"unknown algo {algo!r}; expected sac, td3 or ddpg")


def _collector(
    algorithm: OffPolicyAlgorithm, env_id: str, recipe: dict[str, Any], seed: int
) -> tuple[Collector, ReplayBuffer]:
    """Training envs (DummyVectorEnv, seeded as Tianshou's scripts do), their buffer and collector, reset."""
    from tianshou.data import Collector, ReplayBuffer, VectorReplayBuffer
    from tianshou.env import DummyVectorEnv

    n = recipe["training_envs"]
    envs = DummyVectorEnv([lambda: gym.make(env_id) for _ in range(n)])
    envs.seed(seed)  # env i reset with seed + i, its action space seeded likewise
    buffer = VectorReplayBuffer(recipe["buffer_size"], n) if n > 1 else ReplayBuffer(recipe["buffer_size"])
    collector = Collector(algorithm, envs, buffer, exploration_noise=True)
    collector.reset()
    return collector, buffer


def _train_step(
    algorithm: OffPolicyAlgorithm, collector: Collector, buffer: ReplayBuffer, recipe: dict[str, Any]
) -> int:
    """One training step as OffPolicyTrainer does it: collect, then round(n * update_per_step) updates."""
    from tianshou.utils.torch_utils import policy_within_training_step

    with policy_within_training_step(algorithm.policy):
        n = collector.collect(n_step=recipe["step_per_collect"]).n_collected_steps
        for _ in range(round(n * recipe["update_per_step"])):
            algorithm.update(buffer=buffer, sample_size=recipe["batch_size"])
    return n


def _evaluate(policy: Policy, env: gym.Env, episodes: int) -> float:
    """Mean return of ``episodes`` full episodes with the deterministic policy; resets are unseeded (the env
    was seeded once by the caller). Actions come from ``Policy.compute_action``: the policy's forward pass
    outside a training step (SAC: the mode of the Gaussian, tanh-squashed; TD3/DDPG: the actor without
    exploration noise), then ``map_action`` (bounding and scaling to the action space) as in collection."""
    from tianshou.utils.torch_utils import policy_within_training_step, torch_train_mode

    returns = []
    with torch.no_grad(), torch_train_mode(policy, enabled=False), policy_within_training_step(policy, False):
        for _ in range(episodes):
            obs, _ = env.reset()
            total, done = 0.0, False
            while not done:
                act = np.asarray(policy.compute_action(obs), dtype=np.float32).reshape(env.action_space.shape)
                obs, reward, terminated, truncated, _ = env.step(act)
                total += float(reward)
                done = terminated or truncated
            returns.append(total)
    return float(np.mean(returns))


def _final_eval(policy: Policy, env_id: str, seed: int, episodes: int) -> float:
    env = gym.make(env_id)
    env.reset(seed=900_000 + seed)
    try:
        return _evaluate(policy, env, episodes)
    finally:
        env.close()


def tianshou_to_threshold(
    algo: str,
    seed: int,
    env_id: str = "Pendulum-v1",
    threshold: float = -200.0,
    eval_every: int = 2000,
    eval_episodes: int = 10,
    budget: int = 20000,
) -> dict[str, Any]:
    """Train Tianshou's ``algo`` ("sac", "td3" or "ddpg") recipe until a deterministic evaluation mean over
    ``eval_episodes`` episodes (every ``eval_every`` env steps) reaches ``threshold``, or ``budget`` steps.

    Returns reached, step (env steps at the hit, or None), seconds (training seconds to the hit, or in total
    when not reached; evaluations excluded) and final (mean return on a fresh env seeded 900_000 + seed)."""
    if algo not in ("sac", "td3", "ddpg"):
        raise ValueError(f"unknown algo {algo!r}; expected sac, td3 or ddpg")
    recipe = RECIPES[algo]
    _seed(seed)
    algorithm = _build(algo, _spec_env(env_id), recipe)
    eval_env = gym.make(env_id)
    eval_env.reset(seed=(seed + 1) * 100_003)

    collector, buffer = _collector(algorithm, env_id, recipe, seed)
    t0 = time.perf_counter()  # after construction (numba compiles the vector buffer once per process)
    spent = 0.0  # seconds spent evaluating, excluded from the clock
    steps, next_eval = 0, eval_every
    hit: tuple[int, float] | None = None
    while steps < budget:
        steps += _train_step(algorithm, collector, buffer, recipe)
        if steps >= next_eval:
            next_eval += eval_every
            t = time.perf_counter()
            train_s = t - t0 - spent
            mean = _evaluate(algorithm.policy, eval_env, eval_episodes)
            spent += time.perf_counter() - t
            if mean >= threshold:
                hit = (steps, train_s)
                break
    seconds = hit[1] if hit else time.perf_counter() - t0 - spent
    collector.close()
    eval_env.close()
    return {
        "reached": hit is not None,
        "step": hit[0] if hit else None,
        "seconds": seconds,
        "final": _final_eval(algorithm.policy, env_id, seed, eval_episodes),
    }


def tianshou_sac_run(env_id: str, steps: int, seed: int = 0) -> dict[str, Any]:
    """Train Tianshou's MuJoCo SAC recipe for ``steps`` env steps in total, the first ``start_timesteps``
    (10,000) of them uniform random actions collected before any update, as mujoco_sac.py does; no evaluation
    during training. Returns steps, train_seconds, sps and final (deterministic mean over 10 episodes on a
    fresh env seeded 900_000 + seed)."""
    recipe = RECIPES["sac_mujoco"]
    _seed(seed)
    algorithm = _build("sac", _spec_env(env_id), recipe)

    collector, buffer = _collector(algorithm, env_id, recipe, seed)
    t0 = time.perf_counter()  # after construction, as SB3's model is built before its timed learn()
    done = 0
    n_random = min(recipe["start_timesteps"], steps)
    if n_random > 0:
        done += collector.collect(n_step=n_random, random=True).n_collected_steps
    while done < steps:
        done += _train_step(algorithm, collector, buffer, recipe)
    train_seconds = time.perf_counter() - t0
    collector.close()
    return {
        "steps": done,
        "train_seconds": train_seconds,
        "sps": done / train_seconds,
        "final": _final_eval(algorithm.policy, env_id, seed, 10),
    }
