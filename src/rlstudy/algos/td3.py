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

import copy
from typing import Any, ClassVar, Literal

import gymnasium as gym
import torch
from pydantic import Field
from torch import nn

from rlstudy.algos.base import Algorithm
from rlstudy.algos.ddpg import ExplorationNoise
from rlstudy.config.schema import DeterministicActorConfig
from rlstudy.data.replay import Transitions
from rlstudy.nets.heads import DeterministicActor, TwinQ, frozen
from rlstudy.nets.target import polyak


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


def td3_actor_loss(q1_pi: torch.Tensor) -> dict[str, torch.Tensor]:
    """-mean Q1(s, mu(s)), (B,) in (the critics frozen by the caller)."""
    return {"loss_actor": -q1_pi.mean()}


class TD3(Algorithm):
    name = "td3"
    on_policy = False
    config_cls: ClassVar = TD3Config
    action_spaces = (gym.spaces.Box,)

    def __init__(self, cfg: TD3Config, obs_space, action_space, device, total_steps) -> None:
        super().__init__(cfg, obs_space, action_space, device, total_steps)
        self.cfg: TD3Config = cfg
        self.actor = DeterministicActor(obs_space, action_space, cfg.net).to(device)
        self.critic = TwinQ(obs_space, action_space, cfg.net).to(device)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_params = list(self.actor.parameters())
        self.critic_params = list(self.critic.parameters())
        self.actor_optimizer = self.adam(self.actor_params, cfg, lr=cfg.actor_lr)
        self.critic_optimizer = self.adam(self.critic_params, cfg)
        self.noise = ExplorationNoise(cfg.noise, cfg.noise_std, cfg.ou_theta, cfg.ou_dt, self.actor.scale)
        self.critic_updates = 0
        self.last_actor_loss = torch.zeros((), device=device)

    def act(
        self, obs: torch.Tensor, deterministic: bool = False
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        with torch.inference_mode():
            actions = self.actor(obs)
            if not deterministic:
                actions = (actions + self.noise(actions)).clamp(self.act_low, self.act_high)
        return actions, {}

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
            return td3_actor_loss(self.critic.q1(batch.obs, self.actor(batch.obs)))

    def update_targets(self) -> None:
        polyak(self.actor_target, self.actor, self.cfg.tau)
        polyak(self.critic_target, self.critic, self.cfg.tau)

    def update(self, batch: Transitions) -> dict[str, float]:
        cfg = self.cfg
        self.set_lr(self.critic_optimizer, self.scheduled(cfg.lr))
        self.set_lr(self.actor_optimizer, self.scheduled(cfg.lr if cfg.actor_lr is None else cfg.actor_lr))
        terms = self.critic_terms(batch)
        self.critic_optimizer.zero_grad(set_to_none=True)
        terms["loss_critic"].backward()
        self.clip_and_step(self.critic_optimizer, self.critic_params, cfg.max_grad_norm)
        self.critic_updates += 1
        if self.critic_updates % cfg.policy_delay == 0:
            actor = self.actor_terms(batch)
            self.actor_optimizer.zero_grad(set_to_none=True)
            actor["loss_actor"].backward()
            self.clip_and_step(self.actor_optimizer, self.actor_params, cfg.max_grad_norm)
            self.update_targets()
            self.last_actor_loss = actor["loss_actor"].detach()
        terms["loss_actor"] = self.last_actor_loss  # the latest actor loss, so every row has one
        return self.finite(terms)

    # --- state ----------------------------------------------------------------------------------
    def modules(self) -> dict[str, nn.Module]:
        return {
            "actor": self.actor,
            "critic": self.critic,
            "actor_target": self.actor_target,
            "critic_target": self.critic_target,
        }

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor": self.actor_optimizer, "critic": self.critic_optimizer}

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
