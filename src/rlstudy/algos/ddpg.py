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

import copy
import math
from typing import Any, ClassVar, Literal

import gymnasium as gym
import torch
from torch import nn

from rlstudy.algos.base import Algorithm
from rlstudy.config.schema import DeterministicActorConfig
from rlstudy.data.replay import Transitions
from rlstudy.nets.heads import DeterministicActor, QCritic, frozen
from rlstudy.nets.target import polyak


class DDPGConfig(DeterministicActorConfig):
    name: Literal["ddpg"] = "ddpg"


class ExplorationNoise:
    """Additive exploration noise (N, A) in env units, drawn from torch's global RNG.

    gaussian: eps_t ~ N(0, std^2)
    ou:       x_t+1 = x_t - theta * x_t * dt + std * sqrt(dt) * N(0, 1)   (mean-reverting to 0)
    Both are multiplied by ``scale`` (the half-range). The OU state runs on across episodes: ``act``
    does not see episode boundaries, so it is never reset (with theta = 0.15 and dt = 0.01 it forgets
    its past over ~700 steps); it is saved with the algorithm, so resume is exact.
    """

    def __init__(self, kind: str, std: float, theta: float, dt: float, scale: torch.Tensor) -> None:
        self.kind = kind
        self.std = std
        self.theta = theta
        self.dt = dt
        self.scale = scale
        self.state: torch.Tensor | None = None

    def __call__(self, actions: torch.Tensor) -> torch.Tensor:
        if self.kind == "gaussian":
            return torch.randn_like(actions) * (self.std * self.scale)
        if self.state is None or self.state.shape != actions.shape:
            self.state = torch.zeros_like(actions)
        eps = torch.randn_like(actions)
        self.state = self.state * (1.0 - self.theta * self.dt) + (self.std * math.sqrt(self.dt)) * eps
        return self.state * self.scale

    def state_dict(self) -> dict[str, Any]:
        return {"ou_state": None if self.state is None else self.state.clone()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        s = state.get("ou_state")
        self.state = None if s is None else s.clone().to(self.scale.device)


def ddpg_critic_loss(q: torch.Tensor, target: torch.Tensor) -> dict[str, torch.Tensor]:
    """Mean squared TD error between Q(s, a) and the (detached) target y, both (B,)."""
    return {"loss_critic": nn.functional.mse_loss(q, target), "q_mean": q.detach().mean()}


def ddpg_actor_loss(q_pi: torch.Tensor) -> dict[str, torch.Tensor]:
    """-mean Q(s, mu(s)) over the batch, (B,) in (the critic frozen by the caller)."""
    return {"loss_actor": -q_pi.mean()}


class DDPG(Algorithm):
    name = "ddpg"
    on_policy = False
    config_cls: ClassVar = DDPGConfig
    action_spaces = (gym.spaces.Box,)

    def __init__(self, cfg: DDPGConfig, obs_space, action_space, device, total_steps) -> None:
        super().__init__(cfg, obs_space, action_space, device, total_steps)
        self.cfg: DDPGConfig = cfg
        self.actor = DeterministicActor(obs_space, action_space, cfg.net).to(device)
        self.critic = QCritic(obs_space, action_space, cfg.net).to(device)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_params = list(self.actor.parameters())
        self.critic_params = list(self.critic.parameters())
        self.actor_optimizer = self.adam(self.actor_params, cfg, lr=cfg.actor_lr)
        self.critic_optimizer = self.adam(self.critic_params, cfg)
        self.noise = ExplorationNoise(cfg.noise, cfg.noise_std, cfg.ou_theta, cfg.ou_dt, self.actor.scale)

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
        with torch.no_grad():
            next_q = self.critic_target(batch.next_obs, self.actor_target(batch.next_obs))
            target = batch.rewards + batch.discount(self.cfg.gamma) * (1.0 - batch.terminated) * next_q
        return ddpg_critic_loss(self.critic(batch.obs, batch.actions), target)

    def actor_terms(self, batch: Transitions) -> dict[str, torch.Tensor]:
        with frozen(self.critic):
            return ddpg_actor_loss(self.critic(batch.obs, self.actor(batch.obs)))

    def update_targets(self) -> None:
        polyak(self.actor_target, self.actor, self.cfg.tau)
        polyak(self.critic_target, self.critic, self.cfg.tau)

    def update(self, batch: Transitions) -> dict[str, float]:
        cfg = self.cfg
        self.set_lr(self.critic_optimizer, self.scheduled(cfg.lr))
        self.set_lr(self.actor_optimizer, self.scheduled(cfg.lr if cfg.actor_lr is None else cfg.actor_lr))
        critic = self.critic_terms(batch)
        self.critic_optimizer.zero_grad(set_to_none=True)
        critic["loss_critic"].backward()
        self.clip_and_step(self.critic_optimizer, self.critic_params, cfg.max_grad_norm)
        actor = self.actor_terms(batch)
        self.actor_optimizer.zero_grad(set_to_none=True)
        actor["loss_actor"].backward()
        self.clip_and_step(self.actor_optimizer, self.actor_params, cfg.max_grad_norm)
        self.update_targets()
        return self.finite({**critic, **actor})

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
        return {"noise": self.noise.state_dict()}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        self.noise.load_state_dict(state.get("noise", {}))
