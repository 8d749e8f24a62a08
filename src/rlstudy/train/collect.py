"""Stepping a vector env with a policy. Knows nothing of learning.

With ``life_loss_terminal`` (Atari's episodic-life trick) a lost life is reported as ``terminated``
to the learner while the game, the logged episode and its return go on to the real game over.

Gymnasium 1.x vector envs autoreset on the NEXT step: after an env reports terminated or truncated,
its next ``step`` ignores the action and returns the first observation of a new episode (reward 0,
both flags False). That step is marked ``valid = False`` here, so no stored transition ever joins the
final observation of one episode to the first of the next. Episode returns are summed from the raw
rewards; the training reward (sign-clipped for Atari, optionally scaled) is returned beside them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch

from rlstudy.data.normalize import ObsNormalizer, RewardScaler

Policy = Callable[[torch.Tensor], tuple[torch.Tensor, dict[str, torch.Tensor]]]


@dataclass
class Episode:
    env: int
    ret: float
    length: int
    rooms: int | None = None  # distinct rooms visited (Montezuma's Revenge), when the env reports them


@dataclass
class Step:
    """One vector step, all (N, ...): the obs acted on, what happened, and the next obs."""

    obs: torch.Tensor
    actions: torch.Tensor
    extras: dict[str, torch.Tensor]
    rewards: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    next_obs: torch.Tensor
    valid: torch.Tensor
    all_valid: bool
    episodes: list[Episode] = field(default_factory=list)


class Collector:
    def __init__(
        self,
        envs: gym.vector.VectorEnv,
        device: torch.device,
        seed: int | None,
        env_actions: Callable[[torch.Tensor], np.ndarray],
        obs_norm: ObsNormalizer | None = None,
        reward_scaler: RewardScaler | None = None,
        clip_reward: bool = False,
        update_stats: bool = True,
        life_loss_terminal: bool = False,
    ) -> None:
        self.envs = envs
        self.n = envs.num_envs
        self.device = device
        self.env_actions = env_actions
        self.obs_norm = obs_norm
        self.reward_scaler = reward_scaler
        self.clip_reward = clip_reward
        self.update_stats = update_stats
        self.life_loss_terminal = life_loss_terminal
        self.reset(seed)

    def reset(self, seed: int | None) -> None:
        """Start fresh episodes in every env."""
        obs, info = self.envs.reset(seed=seed)
        self.obs = self._prepare(obs)
        self.lives: np.ndarray | None = np.asarray(info["lives"]).copy() if "lives" in info else None
        self.rooms: list[set[int]] = [set() for _ in range(self.n)]
        self.resetting = np.zeros(self.n, dtype=bool)
        self.ep_return = np.zeros(self.n, dtype=np.float64)
        self.ep_length = np.zeros(self.n, dtype=np.int64)

    def state_dict(self) -> dict:
        """The episodes in flight as the collector sees them (the envs' own state is captured apart)."""
        return {
            "obs": self.obs.clone(),
            "resetting": self.resetting.copy(),
            "ep_return": self.ep_return.copy(),
            "ep_length": self.ep_length.copy(),
            "lives": None if self.lives is None else self.lives.copy(),
            "rooms": [sorted(r) for r in self.rooms],
        }

    def load_state_dict(self, s: dict) -> None:
        self.obs = s["obs"].to(self.device)
        self.resetting = np.asarray(s["resetting"], dtype=bool).copy()
        self.ep_return = np.asarray(s["ep_return"], dtype=np.float64).copy()
        self.ep_length = np.asarray(s["ep_length"], dtype=np.int64).copy()
        self.lives = None if s.get("lives") is None else np.asarray(s["lives"]).copy()
        self.rooms = [set(r) for r in s.get("rooms", [[] for _ in range(self.n)])]

    def _prepare(self, obs: np.ndarray) -> torch.Tensor:
        t = torch.as_tensor(obs, device=self.device)
        if t.dtype == torch.float64:
            t = t.float()  # MuJoCo observes float64; networks and replay use float32 (half the memory)
        if self.obs_norm is not None:
            t = self.obs_norm(t, update=self.update_stats)
        return t

    def step(self, policy: Policy) -> Step:
        obs = self.obs
        actions, extras = policy(obs)
        next_obs_np, rewards, terminated, truncated, info = self.envs.step(self.env_actions(actions))
        valid = ~self.resetting
        rewards = np.asarray(rewards, dtype=np.float64)
        self.ep_return += np.where(valid, rewards, 0.0)
        self.ep_length += valid
        if "room" in info:
            for i in np.flatnonzero(valid):
                self.rooms[i].add(int(info["room"][i]))
        ended = np.logical_or(terminated, truncated) & valid
        episodes = []
        for i in np.flatnonzero(ended):
            rooms = len(self.rooms[i]) if "room" in info else None
            episodes.append(Episode(int(i), float(self.ep_return[i]), int(self.ep_length[i]), rooms))
            self.ep_return[i] = 0.0
            self.ep_length[i] = 0
            self.rooms[i] = set()
        self.resetting = np.logical_or(terminated, truncated)
        learn_terminated = np.asarray(terminated, dtype=bool)
        if self.life_loss_terminal and "lives" in info:
            # training only: a lost life ends the stretch a return may bootstrap across; the game goes on
            lives = np.asarray(info["lives"])
            if self.lives is not None:
                learn_terminated = learn_terminated | (valid & (lives < self.lives))
            self.lives = lives.copy()
        train_r = np.sign(rewards) if self.clip_reward else rewards
        r = torch.as_tensor(train_r, dtype=torch.float32, device=self.device)
        term = torch.as_tensor(learn_terminated, device=self.device)
        trunc = torch.as_tensor(truncated, device=self.device)
        valid_t = torch.as_tensor(valid, device=self.device)
        if self.reward_scaler is not None:
            r = self.reward_scaler(r, term | trunc, valid_t)
        self.obs = self._prepare(next_obs_np)
        return Step(obs, actions, extras, r, term, trunc, self.obs, valid_t, bool(valid.all()), episodes)
