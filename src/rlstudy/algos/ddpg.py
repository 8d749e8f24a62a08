"""Deep Deterministic Policy Gradient (Lillicrap et al. 2016, https://arxiv.org/abs/1509.02971),
in the form of Fujimoto et al. 2018 (https://arxiv.org/abs/1802.09477, "OurDDPG") that SB3 and the zoo use.

For a batch of transitions (s, a, r, s', terminated), with mu the actor and Q the critic:
    critic:   y   = r + gamma * (1 - terminated) * Q'(s', mu'(s'))     (target networks, no gradient)
              L_Q = mean (Q(s, a) - y)^2
    actor:    L_mu = -mean Q(s, mu(s))          (deterministic policy gradient; Q frozen, so the actor
                                                 loss moves only the actor)
    targets:  theta' <- tau * theta + (1 - tau) * theta'   after every update (Polyak averaging)
Truncated episodes bootstrap (only ``terminated`` stops the sum). The actor is
mu(s) = center + scale * tanh(MLP(s)), so its actions always lie within the Box bounds.
Exploration adds noise in units of the half-range ``scale = (high - low) / 2`` (0.1 means 10% of the
way from the centre to a bound, as Fujimoto et al. and CleanRL): Gaussian (default) or an
Ornstein-Uhlenbeck process (Lillicrap et al.), then clips to the bounds.
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

import gymnasium as gym
import torch
from torch import nn

from rlstudy.algos.base import Algorithm, gradient_step, lr_or_default
from rlstudy.algos.deterministic import DeterministicActorCritic
from rlstudy.config.schema import DeterministicActorConfig
from rlstudy.data.replay import Transitions
from rlstudy.nets.heads import QCritic, frozen


class DDPGConfig(DeterministicActorConfig):
    name: Literal["ddpg"] = "ddpg"


def ddpg_critic_loss(q: torch.Tensor, target: torch.Tensor) -> dict[str, torch.Tensor]:
    """Mean squared TD error between Q(s, a) and the (detached) target y, both (B,)."""
    return {"loss_critic": nn.functional.mse_loss(q, target), "q_mean": q.detach().mean()}


def ddpg_actor_loss(q_pi: torch.Tensor) -> dict[str, torch.Tensor]:
    """-mean Q(s, mu(s)) over the batch, (B,) in (the critic frozen by the caller)."""
    return {"loss_actor": -q_pi.mean()}


class DDPG(DeterministicActorCritic[QCritic], Algorithm):
    name = "ddpg"
    on_policy = False
    config_cls: ClassVar = DDPGConfig
    action_spaces = (gym.spaces.Box,)

    def __init__(self, cfg: DDPGConfig, obs_space, action_space, device, total_steps) -> None:
        super().__init__(cfg, obs_space, action_space, device, total_steps)
        self.cfg: DDPGConfig = cfg
        self.init_actor_critic(QCritic, obs_space, action_space)  # mu, Q, mu', Q', Adams, noise

    # act (mu(s) + noise), update_targets (Polyak), modules and optimizers: algos/deterministic.py

    # --- the losses on a batch ------------------------------------------------------------------
    def critic_terms(self, batch: Transitions) -> dict[str, torch.Tensor]:
        with torch.no_grad():
            next_q = self.critic_target(batch.next_obs, self.actor_target(batch.next_obs))
            target = batch.rewards + batch.discount(self.cfg.gamma) * (1.0 - batch.terminated) * next_q
        return ddpg_critic_loss(self.critic(batch.obs, batch.actions), target)

    def actor_terms(self, batch: Transitions) -> dict[str, torch.Tensor]:
        with frozen(self.critic):
            return ddpg_actor_loss(self.critic(batch.obs, self.actor(batch.obs)))

    def update(self, batch: Transitions) -> dict[str, float]:
        cfg = self.cfg
        critic = self.critic_terms(batch)
        gradient_step(self.critic_optimizer, critic["loss_critic"], self.scheduled(cfg.lr), cfg.max_grad_norm)
        actor = self.actor_terms(batch)
        actor_lr = self.scheduled(lr_or_default(cfg.actor_lr, cfg.lr))
        gradient_step(self.actor_optimizer, actor["loss_actor"], actor_lr, cfg.max_grad_norm)
        self.update_targets()
        return self.finite({**critic, **actor})

    # --- state (nets and optimizers: algos/deterministic.py) -----------------------------------
    def extra_state(self) -> dict[str, Any]:
        return {"noise": self.noise.state_dict()}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        self.noise.load_state_dict(state.get("noise", {}))
