"""Play whole episodes with a fixed policy and report raw scores (no training-only transforms)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch


def eval_seed(seed: int, k: int) -> int:
    """Seed of the evaluation env: k = 0 for on-demand evaluations, k >= 1 for the k-th periodic one."""
    return (seed + 1) * 100_003 + k


@dataclass
class EvalResult:
    returns: list[float]
    lengths: list[int]
    action_counts: dict[int, int] = field(default_factory=dict)

    @property
    def mean_return(self) -> float:
        return float(np.mean(self.returns))

    @property
    def std_return(self) -> float:
        return float(np.std(self.returns))

    def as_dict(self) -> dict:
        return {
            "mean_return": self.mean_return,
            "std_return": self.std_return,
            "min_return": float(np.min(self.returns)),
            "max_return": float(np.max(self.returns)),
            "mean_length": float(np.mean(self.lengths)),
            "episodes": len(self.returns),
            "returns": list(self.returns),
            "lengths": list(self.lengths),
            "action_counts": {str(k): v for k, v in sorted(self.action_counts.items())},
        }


def run_episodes(
    envs: gym.vector.VectorEnv,
    act: Callable[[torch.Tensor], torch.Tensor],
    prepare: Callable[[np.ndarray], torch.Tensor],
    to_env: Callable[[torch.Tensor], np.ndarray],
    episodes: int,
    seed: int | None,
) -> EvalResult:
    """Play exactly ``episodes`` episodes spread evenly over the envs (env i plays its own share, so
    short episodes are not over-represented), with next-step autoreset handled as in training."""
    n = envs.num_envs
    targets = np.array([(episodes + i) // n for i in range(n)])
    done_count = np.zeros(n, dtype=int)
    ret = np.zeros(n)
    length = np.zeros(n, dtype=int)
    resetting = np.zeros(n, dtype=bool)
    returns: list[float] = []
    lengths: list[int] = []
    counts: dict[int, int] = {}
    discrete = isinstance(envs.single_action_space, gym.spaces.Discrete)
    obs, _ = envs.reset(seed=seed)
    while (done_count < targets).any():
        actions = act(prepare(obs))
        env_actions = to_env(actions)
        obs, rewards, terminated, truncated, _ = envs.step(env_actions)
        live = ~resetting & (done_count < targets)
        ret += np.where(live, rewards, 0.0)
        length += live
        if discrete:
            for a in env_actions[live].tolist():
                counts[int(a)] = counts.get(int(a), 0) + 1
        ended = np.logical_or(terminated, truncated) & live
        for i in np.flatnonzero(ended):
            returns.append(float(ret[i]))
            lengths.append(int(length[i]))
            done_count[i] += 1
        ret[ended] = 0.0
        length[ended] = 0
        resetting = np.logical_or(terminated, truncated)
    return EvalResult(returns, lengths, counts)
