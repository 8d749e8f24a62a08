"""What DDPG and TD3 share: a deterministic actor mu(s) = center + scale * tanh(MLP(s)) and a critic,
each with a target copy moved by Polyak averaging, theta' <- tau * theta + (1 - tau) * theta', and an
Adam of its own; acting adds exploration noise to mu(s) and clips to the Box bounds.

Each algorithm mixes this in before Algorithm (``class TD3(DeterministicActorCritic[TwinQ], Algorithm)``,
one level below Algorithm) and keeps its losses and its update in its own file.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from typing import Any, Generic, TypeVar

import gymnasium as gym
import torch
from torch import nn

from rlstudy.config.schema import DeterministicActorConfig
from rlstudy.nets.heads import DeterministicActor
from rlstudy.nets.target import polyak

CriticT = TypeVar("CriticT", bound=nn.Module)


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


class DeterministicActorCritic(Generic[CriticT]):
    """The networks, optimizers, acting and target updates of DDPG and TD3 (the critic: one Q or twin Q).

    A mixin: it uses the Algorithm it is mixed into (``cfg``, ``device``, the bounds, ``adam``), and
    ``init_actor_critic`` builds its parts from that algorithm's ``__init__``.
    """

    cfg: DeterministicActorConfig
    device: torch.device
    act_low: torch.Tensor
    act_high: torch.Tensor
    adam: Callable[..., torch.optim.Adam]

    def init_actor_critic(
        self, critic_cls: type[CriticT], obs_space: gym.Space, action_space: gym.spaces.Box
    ) -> None:
        """mu, the critic, their frozen target copies, an Adam each (the actor's at ``actor_lr``) and
        the exploration noise."""
        cfg = self.cfg
        self.actor = DeterministicActor(obs_space, action_space, cfg.net).to(self.device)
        self.critic: CriticT = critic_cls(obs_space, action_space, cfg.net).to(self.device)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target: CriticT = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_params = list(self.actor.parameters())
        self.critic_params = list(self.critic.parameters())
        self.actor_optimizer = self.adam(self.actor_params, cfg, lr=cfg.actor_lr)
        self.critic_optimizer = self.adam(self.critic_params, cfg)
        self.noise = ExplorationNoise(cfg.noise, cfg.noise_std, cfg.ou_theta, cfg.ou_dt, self.actor.scale)

    def act(
        self, obs: torch.Tensor, deterministic: bool = False
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """mu(s); when exploring, mu(s) + noise clipped to the bounds."""
        with torch.inference_mode():
            actions = self.actor(obs)
            if not deterministic:
                actions = (actions + self.noise(actions)).clamp(self.act_low, self.act_high)
        return actions, {}

    def update_targets(self) -> None:
        polyak(self.actor_target, self.actor, self.cfg.tau)
        polyak(self.critic_target, self.critic, self.cfg.tau)

    def modules(self) -> dict[str, nn.Module]:
        return {
            "actor": self.actor,
            "critic": self.critic,
            "actor_target": self.actor_target,
            "critic_target": self.critic_target,
        }

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor": self.actor_optimizer, "critic": self.critic_optimizer}
