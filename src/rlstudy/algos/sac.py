"""Soft Actor-Critic (Haarnoja et al. 2018, https://arxiv.org/abs/1801.01290, and the automatic
temperature of Haarnoja et al. 2018b, https://arxiv.org/abs/1812.05905), for Box actions.
Discrete actions: ``sac_discrete`` (algos/sac_discrete.py).

The policy is a tanh-squashed Gaussian, a = center + scale * tanh(u), u ~ N(mean(s), std(s)^2),
with log pi(a|s) from nets/heads.py (stable tanh correction), the density of the squashed action
tanh(u) in [-1, 1]^A whatever the env's bounds. For a batch
(s, a, r, s', terminated), with alpha the temperature:
    critic:  a' ~ pi(.|s'),  y = r + gamma * (1 - terminated) * [min_j Q'_j(s', a') - alpha log pi(a'|s')]
             L_Q = 1/2 sum_j mean (Q_j(s, a) - y)^2                    (targets under no_grad)
    actor:   a~ = center + scale * tanh(mean(s) + std(s) * eps),  eps ~ N(0, I)   (reparameterised)
             L_pi = mean [alpha log pi(a~|s) - min_j Q_j(s, a~)]       (critics frozen)
    alpha:   L_alpha = -mean log_alpha * (log pi(a~|s) + H_target)     (when alpha = "auto")
    targets: theta' <- tau * theta + (1 - tau) * theta' after every update.
H_target = -dim(A) is the heuristic of Haarnoja et al. 2018b for actions in [-1, 1]^A. Measuring
log-probs in env units instead would add alpha * sum log(scale) to every step's soft reward (on
Humanoid-v5, bounds +-0.4 in 17 dims, -15.6 alpha per step) and make staying alive a cost.
"""

from __future__ import annotations

import copy
from contextlib import AbstractContextManager
from typing import Any, ClassVar, Literal

import gymnasium as gym
import torch
from pydantic import Field, field_validator
from torch import nn

from rlstudy.algos.base import Algorithm, Temperature, check_temperature, gradient_step, lr_or_default
from rlstudy.config.schema import ContinuousOffPolicyConfig, NetConfig, Schedule, check_schedule
from rlstudy.data.replay import Transitions
from rlstudy.errors import RLStudyError
from rlstudy.nets.heads import TanhGaussianActor, TwinQ, frozen
from rlstudy.nets.target import polyak


class SACConfig(ContinuousOffPolicyConfig):
    name: Literal["sac"] = "sac"
    lr: Schedule = 3e-4
    """Adam learning rate of the critics, and of the actor and temperature unless set apart (or lin_X)."""
    alpha_lr: Schedule | None = None
    """Adam learning rate of log alpha; null uses lr."""
    net: NetConfig = Field(
        default_factory=lambda: NetConfig(hidden=[256, 256], activation="relu", ortho_init=False)
    )
    """Actor and critic MLP shapes (each gets its own); 256-256 ReLU as the paper and SB3."""
    alpha: float | Literal["auto"] = "auto"
    """Entropy temperature: a fixed value, or "auto" to tune log alpha towards target_entropy."""
    alpha_init: float = Field(1.0, gt=0.0)
    """auto: the initial temperature (SB3's default 1.0)."""
    target_entropy: float | Literal["auto"] = "auto"
    """auto: -dim(A); a number is an entropy of the squashed action in [-1, 1]^A, as SB3's."""
    sde: bool = False
    """Generalised state-dependent exploration (gSDE, Raffin et al. 2022, as SB3's ``use_sde`` except
    that z is detached, ``nets/heads.py`` TanhGaussianActor): the pre-tanh noise is z(s) @ W, z(s)
    the actor's last hidden layer and W a matrix per env drawn from
    N(0, exp(log_std)^2) and held, so exploration is smooth in the state and lasts over many steps
    (what a task like MountainCarContinuous needs); log_std is then a (hidden, A) parameter."""
    sde_sample_freq: int = Field(-1, ge=-1)
    """With ``sde``: draw new acting matrices every this many acting steps, across train_freq
    boundaries (SB3 also redraws at every boundary, so its matrices never outlive train_freq steps);
    -1 (or 0): at every train_freq boundary where the learner updates."""
    log_std_init: float = -3.0
    """With ``sde``: the initial value of every entry of log_std (SB3's SAC default -3)."""

    _positive_alpha = field_validator("alpha")(check_temperature)

    @field_validator("alpha_lr", mode="before")
    @classmethod
    def _optional_schedule(cls, v: Any) -> Schedule | None:
        return None if v is None else check_schedule(v)


def sac_critic_loss(q1: torch.Tensor, q2: torch.Tensor, target: torch.Tensor) -> dict[str, torch.Tensor]:
    """J_Q of both critics against the one soft target y (eq. 5 of Haarnoja et al.); all (B,)."""
    loss = 0.5 * (nn.functional.mse_loss(q1, target) + nn.functional.mse_loss(q2, target))
    return {"loss_critic": loss, "q1_mean": q1.detach().mean(), "q2_mean": q2.detach().mean()}


def sac_actor_loss(logp: torch.Tensor, q_pi: torch.Tensor, alpha: torch.Tensor) -> dict[str, torch.Tensor]:
    """J_pi = mean [alpha log pi(a~|s) - min_j Q_j(s, a~)] (eq. 12); logp and q_pi (B,), alpha ()."""
    return {"loss_actor": (alpha * logp - q_pi).mean(), "entropy": -logp.detach().mean()}


def sac_alpha_loss(
    log_alpha: torch.Tensor, logp: torch.Tensor, target_entropy: float
) -> dict[str, torch.Tensor]:
    """J(alpha) = -mean log_alpha * (log pi + H_target) (2018b, eq. 18, in log alpha as the authors'
    code): alpha grows while the entropy -log pi is below the target and shrinks above it."""
    return {"loss_alpha": -(log_alpha * (logp.detach() + target_entropy)).mean()}


class SAC(Algorithm):
    name = "sac"
    on_policy = False
    config_cls: ClassVar = SACConfig
    action_spaces = (gym.spaces.Box,)

    @classmethod
    def check_spaces(cls, obs_space: gym.Space, action_space: gym.Space) -> None:
        if isinstance(action_space, gym.spaces.Discrete):
            raise RLStudyError(
                f"sac needs Box actions but this env has {action_space}; use sac_discrete for Discrete actions"
            )
        super().check_spaces(obs_space, action_space)

    def __init__(self, cfg: SACConfig, obs_space, action_space, device, total_steps) -> None:
        super().__init__(cfg, obs_space, action_space, device, total_steps)
        self.cfg: SACConfig = cfg
        self.actor = TanhGaussianActor(
            obs_space, action_space, cfg.net, cfg.sde, cfg.log_std_init, cfg.sde_sample_freq
        ).to(device)
        self.critic = TwinQ(obs_space, action_space, cfg.net).to(device)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_params = list(self.actor.parameters())
        self.critic_params = list(self.critic.parameters())
        self.actor_optimizer = self.adam(self.actor_params, cfg, lr=cfg.actor_lr)
        self.critic_optimizer = self.adam(self.critic_params, cfg)
        self.temperature = Temperature(self, cfg.alpha, cfg.alpha_init, cfg.alpha_lr)  # alpha, its Adam
        if cfg.target_entropy == "auto":
            self.target_entropy = -float(self.actor.scale.numel())
        else:
            self.target_entropy = float(cfg.target_entropy)

    def act(
        self, obs: torch.Tensor, deterministic: bool = False
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        with torch.inference_mode():
            actions = self.actor.mode(obs) if deterministic else self.actor.explore(obs)
        return actions, {}

    def outside_training(self) -> AbstractContextManager[Any]:
        return self.actor.noise.kept()

    # --- the losses on a batch ------------------------------------------------------------------
    def critic_terms(self, batch: Transitions, alpha: torch.Tensor) -> dict[str, torch.Tensor]:
        with torch.no_grad():
            next_actions, next_logp = self.actor.sample(batch.next_obs)
            q1_next, q2_next = self.critic_target(batch.next_obs, next_actions)
            next_v = torch.min(q1_next, q2_next) - alpha * next_logp
            target = batch.rewards + batch.discount(self.cfg.gamma) * (1.0 - batch.terminated) * next_v
        q1, q2 = self.critic(batch.obs, batch.actions)
        return sac_critic_loss(q1, q2, target)

    def actor_terms(
        self, batch: Transitions, alpha: torch.Tensor
    ) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
        """The actor's loss terms, and log pi of its fresh samples (B,) for the temperature loss."""
        actions, logp = self.actor.sample(batch.obs)
        with frozen(self.critic):
            q1, q2 = self.critic(batch.obs, actions)
        return sac_actor_loss(logp, torch.min(q1, q2), alpha), logp

    def update(self, batch: Transitions) -> dict[str, float]:
        cfg = self.cfg
        if cfg.sde:
            if cfg.sde_sample_freq <= 0:
                self.actor.noise.reset()  # the steps after this boundary explore with new matrices
            self.actor.draw_batch_noise()  # one W for this batch's targets and actor loss, as SB3
        alpha = self.temperature.alpha
        terms = self.critic_terms(batch, alpha)
        gradient_step(self.critic_optimizer, terms["loss_critic"], self.scheduled(cfg.lr), cfg.max_grad_norm)
        actor, logp = self.actor_terms(batch, alpha)
        actor_lr = self.scheduled(lr_or_default(cfg.actor_lr, cfg.lr))
        gradient_step(self.actor_optimizer, actor["loss_actor"], actor_lr, cfg.max_grad_norm)
        terms.update(actor)
        if self.temperature.learned:
            temperature = sac_alpha_loss(self.temperature.log_alpha, logp, self.target_entropy)
            self.temperature.step(temperature["loss_alpha"], self.scheduled(self.temperature.lr))
            terms.update(temperature)
        polyak(self.critic_target, self.critic, cfg.tau)
        terms["alpha"] = alpha
        return self.finite(terms)

    # --- state ----------------------------------------------------------------------------------
    def modules(self) -> dict[str, nn.Module]:
        return {"actor": self.actor, "critic": self.critic, "critic_target": self.critic_target}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {
            "actor": self.actor_optimizer,
            "critic": self.critic_optimizer,
            **self.temperature.optimizers(),
        }

    def extra_state(self) -> dict[str, Any]:
        state = self.temperature.state_dict()
        if self.cfg.sde:
            state["sde_noise"] = self.actor.noise.state_dict()
        return state

    def load_extra_state(self, state: dict[str, Any]) -> None:
        self.temperature.load_state_dict(state)
        if self.cfg.sde:
            self.actor.noise.load_state_dict(state["sde_noise"], self.device)
