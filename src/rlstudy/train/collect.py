"""Stepping a vector env with a policy. Knows nothing of learning.

With ``life_loss_terminal`` (Atari's episodic-life trick) a lost life is reported as ``terminated``
to the learner while the game, the logged episode and its return go on to the real game over; with
``fire_after_life_loss`` too (games that wait for FIRE, as rl-baselines3-zoo's AtariWrapper) the next
step of that env presses FIRE whatever the policy chose: it counts as a game step (return, length,
global step) but, like the autoreset step, is ``valid = False`` for learning (nobody chose it).

Gymnasium 1.x vector envs autoreset on the NEXT step: after an env reports terminated or truncated,
its next ``step`` ignores the action and returns the first observation of a new episode (reward 0,
both flags False). That step is marked ``valid = False`` here, so no stored transition ever joins the
final observation of one episode to the first of the next. Episode returns are summed from the raw
rewards; the training reward (sign-clipped for Atari, optionally scaled) is returned beside them, and
its sum over the steps learning may use, before the reward scaler, is each episode's ``paid_ret``.
``raw_obs`` / ``raw_next_obs`` / ``raw_rewards`` are the same before the running normalisers (what an
off-policy replay stores, so old entries never carry old statistics); ``env_done`` is the env's own
episode end, which a lost life never is.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch

from rlstudy.data.normalize import ObsNormalizer, RewardScaler

Policy = Callable[[torch.Tensor], tuple[torch.Tensor, dict[str, torch.Tensor]]]
FIRE = 1  # ALE's action 1 in games whose meanings list it second (minimal and full action sets)


def obs_tensor(obs: np.ndarray | torch.Tensor, device: torch.device) -> torch.Tensor:
    """Observations as the networks take them: on ``device``, float64 as float32 (MuJoCo observes
    float64; networks and replay use float32, half the memory), other dtypes (uint8 frames) kept."""
    t = torch.as_tensor(obs, device=device)
    return t.float() if t.dtype == torch.float64 else t


@dataclass
class Episode:
    env: int
    ret: float
    length: int
    rooms: int | None = None  # distinct rooms visited (Montezuma's Revenge), when the env reports them
    paid_ret: float = 0.0
    """The extrinsic reward the learner is paid over the episode: sign-clipped with ``clip_reward``,
    before ``reward_scaler``, over valid steps (FIRE presses and autoreset steps pay nothing)."""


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
    raw_obs: torch.Tensor | None = None
    raw_next_obs: torch.Tensor | None = None
    raw_rewards: torch.Tensor | None = None
    env_done: torch.Tensor | None = None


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
        fire_after_life_loss: bool = False,
        resuming: bool = False,
    ) -> None:
        """``resuming``: a checkpoint's collector state replaces this first reset's, so its
        observations do not count in the normaliser's statistics (which hold the checkpoint's)."""
        self.envs = envs
        self.n = envs.num_envs
        self.device = device
        self.env_actions = env_actions
        self.obs_norm = obs_norm
        self.reward_scaler = reward_scaler
        self.clip_reward = clip_reward
        self.update_stats = update_stats
        self.life_loss_terminal = life_loss_terminal
        self.fire_after_life_loss = life_loss_terminal and fire_after_life_loss
        self.reset(seed, count=not resuming)

    def reset(self, seed: int | None, count: bool = True) -> None:
        """Start fresh episodes in every env; ``count``: their first observations update the
        observation normaliser (when it updates at all)."""
        obs, info = self.envs.reset(seed=seed)
        self.raw_obs, self.obs = self._prepare(obs, update=count)
        self.lives: np.ndarray | None = np.asarray(info["lives"]).copy() if "lives" in info else None
        self.rooms: list[set[int]] = [set() for _ in range(self.n)]
        self.resetting = np.zeros(self.n, dtype=bool)
        self.firing = np.zeros(self.n, dtype=bool)
        self.ep_return = np.zeros(self.n, dtype=np.float64)
        self.ep_paid = np.zeros(self.n, dtype=np.float64)
        self.ep_length = np.zeros(self.n, dtype=np.int64)

    def state_dict(self) -> dict:
        """The episodes in flight as the collector sees them (the envs' own state is captured apart)."""
        return {
            "obs": self.obs.clone(),
            "raw_obs": None if self.obs_norm is None else self.raw_obs.clone(),
            "resetting": self.resetting.copy(),
            "firing": self.firing.copy(),
            "ep_return": self.ep_return.copy(),
            "ep_paid": self.ep_paid.copy(),
            "ep_length": self.ep_length.copy(),
            "lives": None if self.lives is None else self.lives.copy(),
            "rooms": [sorted(r) for r in self.rooms],
        }

    def load_state_dict(self, s: dict) -> None:
        self.obs = s["obs"].to(self.device)
        self.raw_obs = self.obs if s.get("raw_obs") is None else s["raw_obs"].to(self.device)
        self.resetting = np.asarray(s["resetting"], dtype=bool).copy()
        self.firing = np.asarray(s.get("firing", np.zeros(self.n)), dtype=bool).copy()
        self.ep_return = np.asarray(s["ep_return"], dtype=np.float64).copy()
        paid = s.get("ep_paid")  # checkpoints before paid_ret: the episodes in flight count from 0
        self.ep_paid = np.zeros(self.n) if paid is None else np.asarray(paid, dtype=np.float64).copy()
        self.ep_length = np.asarray(s["ep_length"], dtype=np.int64).copy()
        self.lives = None if s.get("lives") is None else np.asarray(s["lives"]).copy()
        self.rooms = [set(r) for r in s.get("rooms", [[] for _ in range(self.n)])]

    def _prepare(self, obs: np.ndarray, update: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
        """(raw, normalised) observations on the device (the same tensor without a normaliser);
        they update the normaliser's statistics when ``update`` and ``update_stats`` both say so."""
        t = obs_tensor(obs, self.device)
        return t, t if self.obs_norm is None else self.obs_norm(t, update=update and self.update_stats)

    def step(self, policy: Policy) -> Step:
        obs, raw_obs = self.obs, self.raw_obs
        actions, extras = policy(obs)
        env_actions = self.env_actions(actions)
        firing = self.firing
        if firing.any():
            env_actions = env_actions.copy()  # may share memory with the policy's (CPU) actions
            env_actions[firing] = FIRE
            actions = actions.clone()
            actions[torch.as_tensor(firing, device=actions.device)] = FIRE
        next_obs_np, rewards, terminated, truncated, info = self.envs.step(env_actions)
        live = ~self.resetting  # a game step (counted in the episode), FIRE presses included
        valid = live & ~firing  # a step the policy chose: what learning may use
        rewards = np.asarray(rewards, dtype=np.float64)
        self.ep_return += np.where(live, rewards, 0.0)
        train_r = np.sign(rewards) if self.clip_reward else rewards
        self.ep_paid += np.where(valid, train_r, 0.0)
        self.ep_length += live
        if "room" in info:
            for i in np.flatnonzero(live):
                self.rooms[i].add(int(info["room"][i]))
        env_done = np.logical_or(terminated, truncated)
        ended = env_done & live
        episodes = []
        for i in np.flatnonzero(ended):
            rooms = len(self.rooms[i]) if "room" in info else None
            paid = float(self.ep_paid[i])
            episodes.append(Episode(int(i), float(self.ep_return[i]), int(self.ep_length[i]), rooms, paid))
            self.ep_return[i] = 0.0
            self.ep_paid[i] = 0.0
            self.ep_length[i] = 0
            self.rooms[i] = set()
        self.resetting = env_done
        learn_terminated = np.asarray(terminated, dtype=bool)
        self.firing = np.zeros(self.n, dtype=bool)
        if self.life_loss_terminal and "lives" in info:
            # training only: a lost life ends the stretch a return may bootstrap across; the game goes on
            lives = np.asarray(info["lives"])
            if self.lives is not None:
                lost = live & (lives < self.lives)
                learn_terminated = learn_terminated | lost
                if self.fire_after_life_loss:
                    self.firing = lost & ~env_done
            self.lives = lives.copy()
        raw_r = torch.as_tensor(train_r, dtype=torch.float32, device=self.device)
        term = torch.as_tensor(learn_terminated, device=self.device)
        trunc = torch.as_tensor(truncated, device=self.device)
        valid_t = torch.as_tensor(valid, device=self.device)
        r = raw_r if self.reward_scaler is None else self.reward_scaler(raw_r, term | trunc, valid_t)
        self.raw_obs, self.obs = self._prepare(next_obs_np)
        return Step(
            obs,
            actions,
            extras,
            r,
            term,
            trunc,
            self.obs,
            valid_t,
            bool(valid.all()),
            episodes,
            raw_obs=raw_obs,
            raw_next_obs=self.raw_obs,
            raw_rewards=raw_r,
            env_done=torch.as_tensor(env_done, device=self.device),
        )
