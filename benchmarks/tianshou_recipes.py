"""Tianshou 2.0.1 agents trained with Tianshou's own published recipes, measured with the benchmark protocol.

``tianshou_to_threshold`` trains PPO or DQN on CartPole-v1 (Tianshou's test/discrete scripts) or SAC, TD3 or
DDPG on Pendulum-v1 (its test/continuous scripts) and reports the training seconds until a deterministic
evaluation (separate plain ``gym.make`` env, evaluation time excluded from the clock) reaches the threshold,
exactly as bench_cartpole.py and bench_continuous.py do for rlstudy and SB3. ``tianshou_default_run`` is the
same recipe through Tianshou's ordinary entry point, ``algorithm.run_training(...TrainerParams)`` with the
script's test collector, for a whole budget (bench_peers.py). ``tianshou_sac_run`` trains Tianshou's MuJoCo
SAC recipe (examples/mujoco/mujoco_sac.py) for a fixed number of env steps and reports its throughput and
final return.

The timed-to-threshold training is a manual loop over Tianshou's own pieces (what ``OffPolicyTrainer`` and
``OnPolicyTrainer`` do per training step): ``Collector.collect(n_step=step_per_collect)`` on a
``DummyVectorEnv``, then (off-policy) ``round(step_per_collect * update_per_step)`` calls of
``algorithm.update(buffer=..., sample_size=batch)`` or (on-policy) one ``algorithm.update(buffer=...,
batch_size=batch, repeat=repeat_per_collect)`` and a buffer reset, all inside
``policy_within_training_step(policy)``. Env steps are counted over all training envs, warm-up collection
included. The clock starts once the networks, envs, buffer and collector are built (as SB3's model is
built before its clock). Each call should run in a fresh process.
"""

from __future__ import annotations

import math
import time
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
import torch

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator

    from tianshou.algorithm.algorithm_base import Algorithm, Policy
    from tianshou.data import Collector, InfoStats, ReplayBuffer

# Tianshou's published recipes, as used here. Sources (thu-ml/tianshou, tag v2.0.1):
# - "ppo": test/discrete/test_ppo_discrete.py: every value below is that script's default. Actor and critic
#   share one Net (64-64) as the script builds them, orthogonal init, zero biases; Categorical, mode at
#   evaluation (deterministic_eval=True). 20 envs, 2,000 env steps per collect, 10 passes of batch 64.
# - "dqn": test/discrete/test_dqn.py: every value is that script's default, with its train_fn's epsilon
#   schedule (0.1 to 10k env steps, linear to 0.01 at 50k) and its initial collection of batch_size x
#   training_envs steps (with the training epsilon) before training. Its tests use eps 0.05 (the test
#   collector adds exploration noise); the benchmark's own evaluations are greedy.
# - "sac": test/continuous/test_sac_with_il.py (its SAC part; tianshou.algorithm.SAC, AutoAlpha,
#   AdamOptimizerFactory): every value below is that script's default. Its ContinuousActorProbabilistic is
#   unbounded with a state-independent sigma (conditioned_sigma left at False); SACPolicy squashes with tanh
#   and scales to the action range (action_scaling=True, no bound method).
# - "ddpg": test/continuous/test_ddpg.py: every value is that script's default. The actor is
#   ContinuousActorDeterministic(max_action=env max action), the policy keeps its defaults
#   (action_scaling=True, action_bound_method="clip"), exactly as the script builds it.
# - "td3": test/continuous/test_td3.py: every value is that script's default; it shares every setting with
#   test_ddpg.py except the TD3-specific ones. Note actor_lr is 1e-4 there (not 1e-3). Neither script
#   collects random actions before training, so neither does this (start_timesteps 0).
# - "sac_mujoco": examples/mujoco/mujoco_sac.py: its defaults (auto_alpha off, so alpha fixed at 0.2; actor
#   with conditioned_sigma=True; 10,000 uniform random steps collected before training; a plain
#   ReplayBuffer for its single training env; obs_norm=False).
# Every test script trains for at most epochs x epoch_num_steps env steps and stops early once a test
# (test_envs episodes, at the start and after each epoch) reaches reward_threshold: that cap is not a
# training length, so a whole-budget run (tianshou_default_run) takes its budget from the caller and no
# stop_fn. Not part of the recipes: the benchmark's own evaluation protocol and stopping rule.
# what test_td3.py and test_ddpg.py share
_DETERMINISTIC_PENDULUM: dict[str, Any] = {
    "training_envs": 8,
    "test_envs": 100,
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
    "epochs": 5,
    "epoch_num_steps": 20_000,
    "reward_threshold": -250,
}
RECIPES: dict[str, dict[str, Any]] = {
    "ppo": {
        "source": "tianshou test/discrete/test_ppo_discrete.py (v2.0.1)",
        "on_policy": True,
        "training_envs": 20,
        "test_envs": 100,
        "step_per_collect": 2000,
        "repeat_per_collect": 10,
        "batch_size": 64,
        "hidden_sizes": [64, 64],
        "lr": 3e-4,
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "vf_coef": 0.5,
        "ent_coef": 0.0,
        "eps_clip": 0.2,
        "max_grad_norm": 0.5,
        "return_scaling": False,
        "advantage_normalization": False,
        "recompute_advantage": False,
        "dual_clip": None,
        "value_clip": False,
        "buffer_size": 20_000,
        "epochs": 10,
        "epoch_num_steps": 50_000,
        "reward_threshold": 195,
    },
    "dqn": {
        "source": "tianshou test/discrete/test_dqn.py (v2.0.1)",
        "training_envs": 10,
        "test_envs": 100,
        "test_exploration_noise": True,
        "step_per_collect": 10,
        "update_per_step": 0.1,
        "batch_size": 64,
        "hidden_sizes": [128, 128, 128, 128],
        "lr": 1e-3,
        "gamma": 0.9,
        "n_step": 3,
        "target_update_freq": 320,
        "eps_train": 0.1,
        "eps_test": 0.05,
        "eps_schedule": "eps_train to 10k env steps, linear to 0.1 x eps_train at 50k, then constant",
        "initial_collect": "batch_size x training_envs",
        "buffer_size": 20_000,
        "epochs": 20,
        "epoch_num_steps": 10_000,
        "reward_threshold": 195,
    },
    "sac": {
        "source": "tianshou test/continuous/test_sac_with_il.py (v2.0.1)",
        "training_envs": 10,
        "test_envs": 100,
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
        "epochs": 10,
        "epoch_num_steps": 24_000,
        "reward_threshold": -250,
    },
    "td3": {
        **_DETERMINISTIC_PENDULUM,
        "source": "tianshou test/continuous/test_td3.py (v2.0.1)",
        "policy_noise": 0.2,
        "noise_clip": 0.5,
        "update_actor_freq": 2,
    },
    "ddpg": {**_DETERMINISTIC_PENDULUM, "source": "tianshou test/continuous/test_ddpg.py (v2.0.1)"},
    "sac_mujoco": {
        "source": "tianshou examples/mujoco/mujoco_sac.py (v2.0.1)",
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
ALGOS = ("ppo", "dqn", "sac", "td3", "ddpg")


def _seed(seed: int) -> None:
    np.random.seed(seed)
    torch.manual_seed(seed)


def _spec_env(env_id: str) -> gym.Env:
    """An env only read for its spaces."""
    env = gym.make(env_id)
    env.close()
    return env


def _build(algo: str, env: gym.Env, recipe: dict[str, Any]) -> Algorithm:
    """The networks, policy and algorithm of a recipe, built the way Tianshou's scripts build them."""
    from tianshou.algorithm import DDPG, DQN, PPO, SAC, TD3
    from tianshou.algorithm.modelfree.ddpg import ContinuousDeterministicPolicy
    from tianshou.algorithm.modelfree.dqn import DiscreteQLearningPolicy
    from tianshou.algorithm.modelfree.reinforce import DiscreteActorPolicy
    from tianshou.algorithm.modelfree.sac import AutoAlpha, SACPolicy
    from tianshou.algorithm.optim import AdamOptimizerFactory
    from tianshou.exploration import GaussianNoise
    from tianshou.utils.net.common import ActorCritic, Net
    from tianshou.utils.net.continuous import (
        ContinuousActorDeterministic,
        ContinuousActorProbabilistic,
        ContinuousCritic,
    )
    from tianshou.utils.net.discrete import DiscreteActor, DiscreteCritic
    from tianshou.utils.space_info import SpaceInfo

    info = SpaceInfo.from_env(env)
    obs_shape, act_shape = info.observation_info.obs_shape, info.action_info.action_shape
    hidden = recipe["hidden_sizes"]
    if algo == "ppo":  # test_ppo_discrete.py
        net = Net(state_shape=obs_shape, hidden_sizes=hidden)
        actor = DiscreteActor(preprocess_net=net, action_shape=act_shape)
        critic_v = DiscreteCritic(preprocess_net=net)
        for m in ActorCritic(actor, critic_v).modules():
            if isinstance(m, torch.nn.Linear):
                torch.nn.init.orthogonal_(m.weight)
                torch.nn.init.zeros_(m.bias)
        return PPO(
            policy=DiscreteActorPolicy(
                actor=actor,
                dist_fn=torch.distributions.Categorical,
                action_space=env.action_space,
                deterministic_eval=True,
            ),
            critic=critic_v,
            optim=AdamOptimizerFactory(lr=recipe["lr"]),
            gamma=recipe["gamma"],
            max_grad_norm=recipe["max_grad_norm"],
            eps_clip=recipe["eps_clip"],
            vf_coef=recipe["vf_coef"],
            ent_coef=recipe["ent_coef"],
            gae_lambda=recipe["gae_lambda"],
            return_scaling=recipe["return_scaling"],
            dual_clip=recipe["dual_clip"],
            value_clip=recipe["value_clip"],
            advantage_normalization=recipe["advantage_normalization"],
            recompute_advantage=recipe["recompute_advantage"],
        )
    if algo == "dqn":  # test_dqn.py
        q_net = Net(state_shape=obs_shape, action_shape=act_shape, hidden_sizes=hidden)
        return DQN(
            policy=DiscreteQLearningPolicy(
                model=q_net,
                action_space=env.action_space,
                observation_space=env.observation_space,
                eps_training=recipe["eps_train"],
                eps_inference=recipe["eps_test"],
            ),
            optim=AdamOptimizerFactory(lr=recipe["lr"]),
            gamma=recipe["gamma"],
            n_step_return_horizon=recipe["n_step"],
            target_update_freq=recipe["target_update_freq"],
        )

    def critic() -> ContinuousCritic:
        net = Net(state_shape=obs_shape, action_shape=act_shape, hidden_sizes=hidden, concat=True)
        return ContinuousCritic(preprocess_net=net)

    actor_optim = AdamOptimizerFactory(lr=recipe["actor_lr"])
    critic_optim = AdamOptimizerFactory(lr=recipe["critic_lr"])
    common = {"tau": recipe["tau"], "gamma": recipe["gamma"], "n_step_return_horizon": recipe["n_step"]}
    if algo == "sac":
        actor_p = ContinuousActorProbabilistic(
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
            policy=SACPolicy(actor=actor_p, action_space=env.action_space),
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
    raise ValueError(f"unknown algo {algo!r}; expected one of {', '.join(ALGOS)}")


def _vector_env(env_id: str, n: int, seed: int) -> Any:
    """A DummyVectorEnv of n envs, seeded as Tianshou's scripts do (env i reset with seed + i, its action
    space seeded likewise)."""
    from tianshou.env import DummyVectorEnv

    envs = DummyVectorEnv([lambda: gym.make(env_id) for _ in range(n)])
    envs.seed(seed)
    return envs


def _collector(
    algorithm: Algorithm, env_id: str, recipe: dict[str, Any], seed: int
) -> tuple[Collector, ReplayBuffer]:
    """Training envs, their buffer and collector (with exploration noise off-policy, as the scripts), reset."""
    from tianshou.data import Collector, ReplayBuffer, VectorReplayBuffer

    n = recipe["training_envs"]
    envs = _vector_env(env_id, n, seed)
    buffer = VectorReplayBuffer(recipe["buffer_size"], n) if n > 1 else ReplayBuffer(recipe["buffer_size"])
    collector = Collector(algorithm, envs, buffer, exploration_noise=not recipe.get("on_policy", False))
    collector.reset()
    return collector, buffer


def _set_exploration(algorithm: Algorithm, recipe: dict[str, Any], env_step: int) -> None:
    """test_dqn.py's train_fn, called before each collection: the training epsilon at ``env_step``."""
    if "eps_schedule" not in recipe:
        return
    eps = recipe["eps_train"]
    if env_step > 50_000:
        eps *= 0.1
    elif env_step > 10_000:
        eps -= (env_step - 10_000) / 40_000 * (0.9 * eps)
    algorithm.policy.set_eps_training(eps)  # type: ignore[attr-defined]


def _warm_up(algorithm: Algorithm, collector: Collector, recipe: dict[str, Any]) -> int:
    """What a recipe collects before its training loop; returns the env steps collected."""
    from tianshou.utils.torch_utils import policy_within_training_step

    done = 0
    if recipe.get("start_timesteps"):
        done += collector.collect(n_step=recipe["start_timesteps"], random=True).n_collected_steps
    if recipe.get("initial_collect"):  # test_dqn.py: batch_size x training_envs steps, training epsilon
        with policy_within_training_step(algorithm.policy):
            n = recipe["batch_size"] * recipe["training_envs"]
            done += collector.collect(n_step=n).n_collected_steps
    return done


def _train_step(
    algorithm: Algorithm, collector: Collector, buffer: ReplayBuffer, recipe: dict[str, Any], env_step: int
) -> int:
    """One training step as OffPolicyTrainer / OnPolicyTrainer does it: collect, then update; returns the
    env steps collected."""
    from tianshou.utils.torch_utils import policy_within_training_step

    with policy_within_training_step(algorithm.policy):
        _set_exploration(algorithm, recipe, env_step)
        n = collector.collect(n_step=recipe["step_per_collect"]).n_collected_steps
        if recipe.get("on_policy"):
            algorithm.update(
                buffer=buffer, batch_size=recipe["batch_size"], repeat=recipe["repeat_per_collect"]
            )
            collector.reset_buffer(keep_statistics=True)
        else:
            for _ in range(round(n * recipe["update_per_step"])):
                algorithm.update(buffer=buffer, sample_size=recipe["batch_size"])
    return n


@contextmanager
def deterministic_predict(policy: Policy) -> Iterator[Callable[[np.ndarray], np.ndarray]]:
    """``predict(obs) -> action`` of the deterministic policy, for one plain-env observation. Actions come
    from ``Policy.compute_action``: the policy's forward pass outside a training step, without exploration
    noise (SAC: the mode of the Gaussian, tanh-squashed; TD3/DDPG: the actor without noise; DQN: greedy;
    PPO: the mode of the Categorical), then ``map_action`` (bounding and scaling to the action space) as in
    collection."""
    from tianshou.utils.torch_utils import policy_within_training_step, torch_train_mode

    space = policy.action_space

    def predict(obs: np.ndarray) -> np.ndarray:
        act = policy.compute_action(obs)
        if isinstance(space, gym.spaces.Discrete):
            return np.asarray(act)
        return np.asarray(act, dtype=np.float32).reshape(space.shape)

    with torch.no_grad(), torch_train_mode(policy, enabled=False), policy_within_training_step(policy, False):
        yield predict


def _evaluate(policy: Policy, env: gym.Env, episodes: int) -> list[float]:
    """Returns of ``episodes`` full deterministic episodes; resets are unseeded (the env was seeded once by
    the caller)."""
    from evaluation import episode_returns

    with deterministic_predict(policy) as predict:
        return episode_returns(predict, env, episodes)


def tianshou_to_threshold(
    algo: str,
    seed: int,
    env_id: str = "Pendulum-v1",
    threshold: float = -200.0,
    eval_every: int = 2000,
    eval_episodes: int = 10,
    budget: int = 20000,
    final_episodes: int | None = None,
) -> dict[str, Any]:
    """Train Tianshou's ``algo`` recipe until a deterministic evaluation mean over ``eval_episodes`` episodes
    (every ``eval_every`` env steps, on an env seeded (seed + 1) * 100_003) reaches ``threshold``, or
    ``budget`` env steps.

    Returns reached, step (env steps at the hit, or None), seconds (training seconds to the hit, or in total
    when not reached; evaluations excluded), train_s (all training seconds), steps (env steps done), evals
    (step, training seconds, mean return of each evaluation) and final / final_std (mean and std over
    ``final_episodes``, default ``eval_episodes``, on a fresh env seeded 900_000 + seed)."""
    from evaluation import mean_return

    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; expected one of {', '.join(ALGOS)}")
    recipe = RECIPES[algo]
    _seed(seed)
    algorithm = _build(algo, _spec_env(env_id), recipe)
    eval_env = gym.make(env_id)
    eval_env.reset(seed=(seed + 1) * 100_003)

    collector, buffer = _collector(algorithm, env_id, recipe, seed)
    t0 = time.perf_counter()  # after construction (numba compiles the vector buffer once per process)
    spent = 0.0  # seconds spent evaluating, excluded from the clock
    steps = _warm_up(algorithm, collector, recipe)
    next_eval = eval_every
    hit: tuple[int, float] | None = None
    evals: list[dict[str, float]] = []
    while steps < budget:
        steps += _train_step(algorithm, collector, buffer, recipe, steps)
        if steps >= next_eval:
            next_eval = (steps // eval_every + 1) * eval_every
            t = time.perf_counter()
            train_s = t - t0 - spent
            mean = float(np.mean(_evaluate(algorithm.policy, eval_env, eval_episodes)))
            spent += time.perf_counter() - t
            evals.append({"global_step": steps, "wall_time_s": round(train_s, 4), "mean_return": mean})
            if mean >= threshold:
                hit = (steps, train_s)
                break
    total_train_s = time.perf_counter() - t0 - spent
    collector.close()
    eval_env.close()
    with deterministic_predict(algorithm.policy) as predict:
        final, final_std = mean_return(predict, env_id, 900_000 + seed, final_episodes or eval_episodes)
    return {
        "reached": hit is not None,
        "step": hit[0] if hit else None,
        "seconds": hit[1] if hit else total_train_s,
        "train_s": total_train_s,
        "steps": steps,
        "evals": evals,
        "final": final,
        "final_std": final_std,
    }


def tianshou_default_run(algo: str, env_id: str, seed: int, steps: int, save_to: Path) -> dict[str, Any]:
    """The recipe as its script runs it, through ``algorithm.run_training`` with the script's trainer
    parameters and test collector (test_envs envs, test_envs episodes at the start and after every epoch),
    for ``steps`` env steps: epochs of min(epoch_num_steps, steps) env steps, as many as reach ``steps``,
    without the script's stop_fn (and so without test_in_training, which needs it), TensorBoard logger or
    save_best_fn; quiet (no progress bars or prints, as the other libraries run here). The final
    algorithm's state_dict is saved to ``save_to`` (``load_algorithm`` reads it back). Returns steps (env
    steps collected, the warm-up included), the test episodes played and the epochs."""
    from tianshou.data import Collector
    from tianshou.trainer import OffPolicyTrainerParams, OnPolicyTrainerParams

    recipe = RECIPES[algo]
    _seed(seed)
    algorithm = _build(algo, _spec_env(env_id), recipe)
    collector, _buffer = _collector(algorithm, env_id, recipe, seed)
    test_envs = _vector_env(env_id, recipe["test_envs"], seed)
    test_collector = Collector(
        algorithm, test_envs, exploration_noise=recipe.get("test_exploration_noise", False)
    )
    warm = _warm_up(algorithm, collector, recipe)
    epoch_steps = min(recipe["epoch_num_steps"], steps)
    common: dict[str, Any] = {
        "training_collector": collector,
        "test_collector": test_collector,
        "max_epochs": math.ceil(steps / epoch_steps),
        "epoch_num_steps": epoch_steps,
        "collection_step_num_env_steps": recipe["step_per_collect"],
        "test_step_num_episodes": recipe["test_envs"],
        "batch_size": recipe["batch_size"],
        "verbose": False,
        "show_progress": False,
    }
    if "eps_schedule" in recipe:
        common["training_fn"] = lambda _epoch, env_step: _set_exploration(algorithm, recipe, env_step)
    params: Any
    if recipe.get("on_policy"):
        params = OnPolicyTrainerParams(**common, update_step_num_repetitions=recipe["repeat_per_collect"])
    else:
        params = OffPolicyTrainerParams(
            **common, update_step_num_gradient_steps_per_sample=recipe["update_per_step"]
        )
    info: InfoStats = algorithm.run_training(params)
    torch.save(algorithm.state_dict(), save_to)
    collector.close()
    test_collector.close()
    return {
        "steps": warm + int(info.train_step),
        "test_episodes": int(info.test_episode),
        "epochs": common["max_epochs"],
    }


def load_algorithm(algo: str, env_id: str, path: Path) -> Algorithm:
    """The algorithm ``tianshou_default_run`` saved, rebuilt from its recipe."""
    algorithm = _build(algo, _spec_env(env_id), RECIPES[algo])
    algorithm.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
    return algorithm


def tianshou_sac_run(env_id: str, steps: int, seed: int = 0) -> dict[str, Any]:
    """Train Tianshou's MuJoCo SAC recipe for ``steps`` env steps in total, the first ``start_timesteps``
    (10,000) of them uniform random actions collected before any update, as mujoco_sac.py does; no evaluation
    during training. Returns steps, train_seconds, sps and final (deterministic mean over 10 episodes on a
    fresh env seeded 900_000 + seed)."""
    from evaluation import mean_return

    recipe = RECIPES["sac_mujoco"]
    _seed(seed)
    algorithm = _build("sac", _spec_env(env_id), recipe)

    collector, buffer = _collector(algorithm, env_id, recipe, seed)
    t0 = time.perf_counter()  # after construction, as SB3's model is built before its timed learn()
    done = _warm_up(
        algorithm, collector, {**recipe, "start_timesteps": min(recipe["start_timesteps"], steps)}
    )
    while done < steps:
        done += _train_step(algorithm, collector, buffer, recipe, done)
    train_seconds = time.perf_counter() - t0
    collector.close()
    with deterministic_predict(algorithm.policy) as predict:
        final, _std = mean_return(predict, env_id, 900_000 + seed, 10)
    return {"steps": done, "train_seconds": train_seconds, "sps": done / train_seconds, "final": final}
