"""Twin Delayed DDPG (Fujimoto et al. 2018, https://arxiv.org/abs/1802.09477).

DDPG (see ddpg.py) with three changes against Q overestimation, for a batch (s, a, r, s', terminated):
  1. target policy smoothing (sec. 5.3): a' = clip(mu'(s') + clip(eps, -c, c) * scale, low, high),
     eps ~ N(0, sigma^2), sigma = 0.2 and c = 0.5 in units of the half-range scale = (high - low) / 2;
  2. clipped double Q (sec. 4.2): y = r + gamma * (1 - terminated) * min(Q1'(s', a'), Q2'(s', a')),
     L_Q = mean (Q1(s, a) - y)^2 + mean (Q2(s, a) - y)^2;
  3. delayed updates (sec. 5.2): every ``policy_delay``-th critic update, the actor steps on
     L_mu = -mean Q1(s, mu(s)) (critics frozen) and all targets move by Polyak averaging
     theta' <- tau * theta + (1 - tau) * theta'.
Exploration as in DDPG: Gaussian (or Ornstein-Uhlenbeck) noise on mu(s), clipped to the bounds.
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

import gymnasium as gym
import torch
from pydantic import Field
from torch import nn

from rlstudy.algos.base import Algorithm, gradient_step, lr_or_default
from rlstudy.algos.ddpg import ddpg_actor_loss
from rlstudy.algos.deterministic import DeterministicActorCritic
from rlstudy.config.schema import DeterministicActorConfig
from rlstudy.data.replay import Transitions
from rlstudy.nets.heads import TwinQ, frozen


class TD3Config(DeterministicActorConfig):
    name: Literal["td3"] = "td3"
    policy_delay: int = Field(2, ge=1)
    """Update the actor and the targets once every this many critic updates."""
    target_noise: float = Field(0.2, ge=0.0)
    """Target policy smoothing noise std, as a fraction of the half-range (high - low) / 2."""
    target_noise_clip: float = Field(0.5, ge=0.0)
    """Clip the smoothing noise to +- this fraction of the half-range."""


def td3_critic_loss(q1: torch.Tensor, q2: torch.Tensor, target: torch.Tensor) -> dict[str, torch.Tensor]:
    """Both critics regress on the one clipped double-Q target y; all (B,)."""
    loss = nn.functional.mse_loss(q1, target) + nn.functional.mse_loss(q2, target)
    return {"loss_critic": loss, "q1_mean": q1.detach().mean(), "q2_mean": q2.detach().mean()}


class TD3(DeterministicActorCritic[TwinQ], Algorithm):
    name = "td3"
    on_policy = False
    config_cls: ClassVar = TD3Config
    action_spaces = (gym.spaces.Box,)

    def __init__(self, cfg: TD3Config, obs_space, action_space, device, total_steps) -> None:
        super().__init__(cfg, obs_space, action_space, device, total_steps)
        self.cfg: TD3Config = cfg
        self.init_actor_critic(TwinQ, obs_space, action_space)  # mu, Q1 and Q2, their targets, Adams, noise
        self.critic_updates = 0
        self.last_actor_loss = torch.zeros((), device=device)

    # act (mu(s) + noise), update_targets (Polyak), modules and optimizers: algos/deterministic.py

    # --- the losses on a batch ------------------------------------------------------------------
    def critic_terms(self, batch: Transitions) -> dict[str, torch.Tensor]:
        cfg, scale = self.cfg, self.actor.scale
        with torch.no_grad():
            mu_next = self.actor_target(batch.next_obs)
            eps = (torch.randn_like(mu_next) * cfg.target_noise).clamp(
                -cfg.target_noise_clip, cfg.target_noise_clip
            )
            next_actions = (mu_next + eps * scale).clamp(self.act_low, self.act_high)
            q1_next, q2_next = self.critic_target(batch.next_obs, next_actions)
            target = batch.rewards + batch.discount(cfg.gamma) * (1.0 - batch.terminated) * torch.min(
                q1_next, q2_next
            )
        q1, q2 = self.critic(batch.obs, batch.actions)
        return td3_critic_loss(q1, q2, target)

    def actor_terms(self, batch: Transitions) -> dict[str, torch.Tensor]:
        with frozen(self.critic):
            return ddpg_actor_loss(self.critic.q1(batch.obs, self.actor(batch.obs)))  # -mean Q1(s, mu(s))

    def update(self, batch: Transitions) -> dict[str, float]:
        cfg = self.cfg
        terms = self.critic_terms(batch)
        gradient_step(self.critic_optimizer, terms["loss_critic"], self.scheduled(cfg.lr), cfg.max_grad_norm)
        self.critic_updates += 1
        if self.critic_updates % cfg.policy_delay == 0:
            actor = self.actor_terms(batch)
            actor_lr = self.scheduled(lr_or_default(cfg.actor_lr, cfg.lr))
            gradient_step(self.actor_optimizer, actor["loss_actor"], actor_lr, cfg.max_grad_norm)
            self.update_targets()
            self.last_actor_loss = actor["loss_actor"].detach()
        terms["loss_actor"] = self.last_actor_loss  # the latest actor loss, so every row has one
        return self.finite(terms)

    # --- state (nets and optimizers: algos/deterministic.py) -----------------------------------
    def extra_state(self) -> dict[str, Any]:
        return {
            "critic_updates": self.critic_updates,
            "last_actor_loss": self.last_actor_loss.clone(),
            "noise": self.noise.state_dict(),
        }

    def load_extra_state(self, state: dict[str, Any]) -> None:
        self.critic_updates = int(state.get("critic_updates", 0))
        if "last_actor_loss" in state:
            self.last_actor_loss = state["last_actor_loss"].clone().to(self.device)
        self.noise.load_state_dict(state.get("noise", {}))
