"""Soft Actor-Critic for discrete actions (Christodoulou 2019, https://arxiv.org/abs/1910.07207).

With |A| actions the policy is categorical and the critics output Q(s, .) for every action, so the
expectations over actions that continuous SAC samples are computed exactly. For a batch
(s, a, r, s', terminated), with pi(.|s) = softmax(logits(s)) and alpha the temperature:
    critic:  V(s') = sum_a' pi(a'|s') [min_j Q'_j(s', a') - alpha log pi(a'|s')]
             y = r + gamma * (1 - terminated) * V(s'),   L_Q = 1/2 sum_j mean (Q_j(s, a) - y)^2
    actor:   L_pi = mean_s sum_a pi(a|s) [alpha log pi(a|s) - min_j Q_j(s, a)]      (Q under no_grad)
    alpha:   L_alpha = -mean_s log_alpha * (H_target - H(pi(.|s)))                 (when "auto")
    targets: theta' <- tau * theta + (1 - tau) * theta' every ``target_update_interval`` updates.
H_target = target_entropy_scale * log |A| (the paper uses 0.98 of the maximum entropy; CleanRL 0.89).
"""

from __future__ import annotations

import copy
import math
from typing import Any, ClassVar, Literal

import gymnasium as gym
import torch
from pydantic import Field, field_validator
from torch import nn

from rlstudy.algos.base import Algorithm, Temperature, check_temperature, gradient_step, lr_or_default
from rlstudy.algos.dqn import QNetwork
from rlstudy.config.schema import NetConfig, OffPolicyConfig, Schedule, check_schedule
from rlstudy.data.replay import Transitions
from rlstudy.nets.heads import categorical_sample
from rlstudy.nets.target import polyak


class SACDiscreteConfig(OffPolicyConfig):
    name: Literal["sac_discrete"] = "sac_discrete"
    lr: Schedule = 3e-4
    """Adam learning rate of the critics, and of the actor and temperature unless set apart (or lin_X)."""
    actor_lr: Schedule | None = None
    """Adam learning rate of the actor; null uses lr."""
    alpha_lr: Schedule | None = None
    """Adam learning rate of log alpha; null uses lr."""
    adam_eps: float = Field(1e-8, gt=0.0)
    """Adam epsilon."""
    max_grad_norm: float | None = Field(None, gt=0.0)
    """Clip each network's global gradient norm; null disables."""
    net: NetConfig = Field(
        default_factory=lambda: NetConfig(hidden=[256, 256], activation="relu", ortho_init=False)
    )
    """Policy and critic shapes (each gets its own network; pixels: a CNN each)."""
    batch_size: int = Field(256, ge=1)
    """Transitions per gradient step."""
    train_freq: int = Field(1, ge=1)
    """Update every this many environment steps (counted over all envs)."""
    tau: float = Field(0.005, gt=0.0, le=1.0)
    """Polyak coefficient of the target critics (1 = hard copy, as the paper on Atari)."""
    target_update_interval: int = Field(1, ge=1)
    """Move the target critics every this many updates (the paper on Atari: tau 1 every 8000 steps)."""
    alpha: float | Literal["auto"] = "auto"
    """Entropy temperature: a fixed value, or "auto" to tune log alpha towards the target entropy."""
    alpha_init: float = Field(1.0, gt=0.0)
    """auto: the initial temperature."""
    target_entropy_scale: float = Field(0.98, gt=0.0, le=1.0)
    """auto: target entropy = this fraction of the maximum entropy log |A|."""

    _positive_alpha = field_validator("alpha")(check_temperature)

    @field_validator("actor_lr", "alpha_lr", mode="before")
    @classmethod
    def _optional_schedule(cls, v: Any) -> Schedule | None:
        return None if v is None else check_schedule(v)


def sac_discrete_critic_loss(
    q1: torch.Tensor, q2: torch.Tensor, target: torch.Tensor
) -> dict[str, torch.Tensor]:
    """Both critics' Q(s, a) (B,) regress on the soft target y (B,)."""
    loss = 0.5 * (nn.functional.mse_loss(q1, target) + nn.functional.mse_loss(q2, target))
    return {"loss_critic": loss, "q1_mean": q1.detach().mean(), "q2_mean": q2.detach().mean()}


def sac_discrete_actor_loss(
    logits: torch.Tensor, q_min: torch.Tensor, alpha: torch.Tensor
) -> dict[str, torch.Tensor]:
    """sum_a pi(a|s) [alpha log pi(a|s) - min_j Q_j(s, a)] averaged over s; logits and q_min (B, |A|)."""
    logp = torch.log_softmax(logits, dim=-1)
    probs = logp.exp()
    entropy = -(probs * logp).sum(-1)
    return {"loss_actor": (probs * (alpha * logp - q_min)).sum(-1).mean(), "entropy": entropy.mean()}


def sac_discrete_alpha_loss(
    log_alpha: torch.Tensor, entropy: torch.Tensor, target_entropy: float
) -> dict[str, torch.Tensor]:
    """-log_alpha * (H_target - H): alpha grows while the policy's entropy is below the target."""
    return {"loss_alpha": -log_alpha * (target_entropy - entropy.detach())}


class SACDiscrete(Algorithm):
    name = "sac_discrete"
    on_policy = False
    config_cls: ClassVar = SACDiscreteConfig
    action_spaces = (gym.spaces.Discrete,)

    def __init__(self, cfg: SACDiscreteConfig, obs_space, action_space, device, total_steps) -> None:
        super().__init__(cfg, obs_space, action_space, device, total_steps)
        self.cfg: SACDiscreteConfig = cfg
        n = int(action_space.n)
        self.policy = QNetwork(obs_space, n, cfg.net, dueling=False).to(device)  # read as logits
        self.q1 = QNetwork(obs_space, n, cfg.net, dueling=False).to(device)
        self.q2 = QNetwork(obs_space, n, cfg.net, dueling=False).to(device)
        self.q1_target = copy.deepcopy(self.q1).requires_grad_(False)
        self.q2_target = copy.deepcopy(self.q2).requires_grad_(False)
        self.actor_params = list(self.policy.parameters())
        self.critic_params = list(self.q1.parameters()) + list(self.q2.parameters())
        self.actor_optimizer = self.adam(self.actor_params, cfg, lr=cfg.actor_lr)
        self.critic_optimizer = self.adam(self.critic_params, cfg)
        self.temperature = Temperature(self, cfg.alpha, cfg.alpha_init, cfg.alpha_lr)  # alpha, its Adam
        self.target_entropy = cfg.target_entropy_scale * math.log(n)
        self.updates = 0

    def act(
        self, obs: torch.Tensor, deterministic: bool = False
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        with torch.inference_mode():
            logits = self.policy(obs)
            actions = logits.argmax(-1) if deterministic else categorical_sample(logits)
        return actions, {}

    # --- the losses on a batch ------------------------------------------------------------------
    def critic_terms(self, batch: Transitions, alpha: torch.Tensor) -> dict[str, torch.Tensor]:
        with torch.no_grad():
            logp_next = torch.log_softmax(self.policy(batch.next_obs), dim=-1)
            q_next = torch.min(self.q1_target(batch.next_obs), self.q2_target(batch.next_obs))
            v_next = (logp_next.exp() * (q_next - alpha * logp_next)).sum(-1)
            target = batch.rewards + batch.discount(self.cfg.gamma) * (1.0 - batch.terminated) * v_next
        taken = batch.actions.long().view(-1, 1)
        q1 = self.q1(batch.obs).gather(-1, taken).squeeze(-1)
        q2 = self.q2(batch.obs).gather(-1, taken).squeeze(-1)
        return sac_discrete_critic_loss(q1, q2, target)

    def actor_terms(self, batch: Transitions, alpha: torch.Tensor) -> dict[str, torch.Tensor]:
        with torch.no_grad():
            q_min = torch.min(self.q1(batch.obs), self.q2(batch.obs))
        return sac_discrete_actor_loss(self.policy(batch.obs), q_min, alpha)

    def update(self, batch: Transitions) -> dict[str, float]:
        cfg = self.cfg
        alpha = self.temperature.alpha
        terms = self.critic_terms(batch, alpha)
        gradient_step(self.critic_optimizer, terms["loss_critic"], self.scheduled(cfg.lr), cfg.max_grad_norm)
        actor = self.actor_terms(batch, alpha)
        actor_lr = self.scheduled(lr_or_default(cfg.actor_lr, cfg.lr))
        gradient_step(self.actor_optimizer, actor["loss_actor"], actor_lr, cfg.max_grad_norm)
        terms.update(actor)
        if self.temperature.learned:
            temperature = sac_discrete_alpha_loss(
                self.temperature.log_alpha, actor["entropy"], self.target_entropy
            )
            self.temperature.step(temperature["loss_alpha"], self.scheduled(self.temperature.lr))
            terms.update(temperature)
        self.updates += 1
        if self.updates % cfg.target_update_interval == 0:
            polyak(self.q1_target, self.q1, cfg.tau)
            polyak(self.q2_target, self.q2, cfg.tau)
        terms["alpha"] = alpha
        return self.finite(terms)

    # --- state ----------------------------------------------------------------------------------
    def modules(self) -> dict[str, nn.Module]:
        return {
            "policy": self.policy,
            "q1": self.q1,
            "q2": self.q2,
            "q1_target": self.q1_target,
            "q2_target": self.q2_target,
        }

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {
            "actor": self.actor_optimizer,
            "critic": self.critic_optimizer,
            **self.temperature.optimizers(),
        }

    def extra_state(self) -> dict[str, Any]:
        return {**self.temperature.state_dict(), "updates": self.updates}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        self.temperature.load_state_dict(state)
        self.updates = int(state.get("updates", self.updates))
