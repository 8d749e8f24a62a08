"""REINFORCE (Williams 1992, https://doi.org/10.1007/BF00992696): Monte-Carlo policy gradient.

    grad J = E[ sum_t grad log pi(a_t | s_t) * (G_t - b(s_t)) ],   G_t = r_t + gamma_t G_{t+1}

with reward-to-go returns G_t (``returns.discounted``), an optional learned value baseline b = V
(``baseline``; Williams' "reinforcement baseline", Sutton & Barto 2018 section 13.4), optional
standardisation of the weights G_t - b(s_t) within each rollout, and an entropy bonus.

The trainer collects fixed-length rollouts (``n_steps`` x N envs), so episodes start and end inside a
rollout and some are cut by its end. Where an episode was cut (by the rollout end, or by a time limit)
the tail of G_t is V(s_{t+1}) when there is a baseline, and 0 without one (pure Monte-Carlo within the
rollout: the cut episode's first steps then see a short return, so ``n_steps`` defaults to a length
that holds several whole CartPole episodes while they are short). A termination always ends G_t with 0.
One gradient step per rollout (the estimator is on-policy; reusing the data would bias it): the
update of ``RolloutGradient``, below, which A2C shares (``algos/a2c.py``).

A second reward stream (the rollout's ``rewards2``, whose returns do not stop at episode ends) adds
its Monte-Carlo return G2_t = sum_k gamma2^k r2_{t+k} to the end of the rollout (no episode cut,
autoreset steps skipped, tail 0: REINFORCE has one value head, which keeps learning the first
stream's return only) to the weight: G_t - b(s_t) + G2_t.
Discrete actions: categorical policy. Box actions: diagonal Gaussian with a state-independent log-std,
or gSDE (``sde``, ``nets/actor_critic.py``).
"""

from __future__ import annotations

from abc import abstractmethod
from contextlib import AbstractContextManager
from typing import Any, ClassVar, Literal

import torch
from pydantic import Field
from torch import nn

from rlstudy.algos.base import OnPolicyAlgorithm
from rlstudy.config.schema import OnPolicyConfig
from rlstudy.data.rollout import Rollout
from rlstudy.nets.actor_critic import ActorCritic
from rlstudy.returns import discounted, gae_continuing


class ReinforceConfig(OnPolicyConfig):
    name: Literal["reinforce"] = "reinforce"
    n_steps: int = Field(1024, ge=1)
    """Steps per env in each rollout; long enough to hold whole episodes (cut ones are bootstrapped
    by the baseline, or truncated without one)."""
    lr: float | str = 1e-3
    """Adam learning rate (constant or lin_X)."""
    max_grad_norm: float | None = Field(None, gt=0.0)
    """Clip the global gradient norm; null (the default) disables. Clipping the joint norm lets the
    baseline's loss on raw returns shrink the policy's step: on CartPole-v1 clipping at 0.5 took
    about twice as many steps to 450 (150k vs 55-95k over 3 seeds)."""
    baseline: bool = True
    """Learn a value baseline V(s) (subtracted from G_t) that also bootstraps cut episodes."""
    normalize_returns: bool = True
    """Standardise the policy-gradient weights G_t - b(s_t) (b = 0 without a baseline) over the
    valid steps of each rollout; the value baseline still learns the raw returns."""
    ent_coef: float = Field(0.0, ge=0.0)
    """Entropy bonus weight."""
    vf_coef: float = Field(0.5, ge=0.0)
    """Value (baseline) loss weight."""


def masked_mean(x: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Mean of ``x`` over the entries where ``valid`` is True, both (T, N); masked entries get no
    gradient (``torch.where``, so even a non-finite masked entry stays out)."""
    return torch.where(valid, x, 0.0).sum() / valid.sum().clamp(min=1)


def masked_standardize(x: torch.Tensor, valid: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """(x - mean) / (std + eps) with mean and (unbiased) std over the valid entries only."""
    n = valid.sum().clamp(min=2)
    mean = masked_mean(x, valid)
    var = torch.where(valid, (x - mean).pow(2), 0.0).sum() / (n - 1)
    return (x - mean) / (var.sqrt() + eps)


def explained_variance(pred: torch.Tensor, target: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """1 - Var(target - pred) / Var(target) over the valid steps (0 when the targets do not vary)."""
    var_t = masked_mean((target - masked_mean(target, valid)).pow(2), valid)
    err = target - pred
    var_e = masked_mean((err - masked_mean(err, valid)).pow(2), valid)
    return torch.where(var_t > 0, 1.0 - var_e / var_t.clamp(min=1e-12), 0.0)


def reinforce_loss(
    rollout: Rollout,
    logp: torch.Tensor,
    entropy: torch.Tensor,
    value: torch.Tensor,
    cfg: ReinforceConfig,
) -> dict[str, torch.Tensor]:
    """The loss terms on one rollout. ``logp``, ``entropy``, ``value``: (T, N) from the current
    network at ``rollout.obs`` / ``rollout.actions``; steps with ``rollout.valid`` False count nowhere.
    The total is loss_policy + vf_coef * loss_value + ent_coef * loss_entropy."""
    valid = rollout.valid
    tail = rollout.next_values if cfg.baseline else None  # bootstrap cut episodes only with a baseline
    ret = discounted(rollout.rewards, rollout.terminated, rollout.truncated, cfg.gamma, next_values=tail)
    weight = ret - rollout.values if cfg.baseline else ret  # G_t - b(s_t), b from the acting network
    if rollout.rewards2 is not None:  # a second stream: its return, not cut at episode ends, no tail
        zeros = torch.zeros_like(rollout.rewards2)
        weight = weight + gae_continuing(rollout.rewards2, zeros, zeros, valid, rollout.gamma2, 1.0)[0]
    if cfg.normalize_returns:
        weight = masked_standardize(weight, valid)
    terms = {
        "loss_policy": -masked_mean(weight.detach() * logp, valid),
        "loss_entropy": -masked_mean(entropy, valid),
        "return_mean": masked_mean(ret, valid).detach(),
    }
    if cfg.baseline:
        terms["loss_value"] = masked_mean((ret - value).pow(2), valid)
        terms["explained_variance"] = explained_variance(rollout.values, ret, valid)
    return terms


class RolloutGradient(OnPolicyAlgorithm):
    """What REINFORCE and A2C share: an actor-critic network ``policy`` (``nets/actor_critic.py``), one
    optimizer over its parameters, and one gradient step per rollout. ``update`` evaluates the network
    once on the whole rollout, hands the log-probabilities, entropies and values, (T, N) each (values
    (T, N, 2) with two value heads), to ``loss_terms``, steps on ``total_loss`` of the terms and returns
    the terms with ``grad_norm`` and ``lr``. A subclass builds ``policy``, ``params`` and ``optimizer``
    and defines the two loss methods."""

    policy: ActorCritic
    params: list[nn.Parameter]
    optimizer: torch.optim.Optimizer

    @abstractmethod
    def loss_terms(
        self, rollout: Rollout, logp: torch.Tensor, entropy: torch.Tensor, value: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        """The named loss terms on one rollout (the algorithm's pure loss function)."""

    @abstractmethod
    def total_loss(self, terms: dict[str, torch.Tensor]) -> torch.Tensor:
        """The loss the gradient step minimises, from the terms."""

    def act(
        self, obs: torch.Tensor, deterministic: bool = False
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        return self.policy.act(obs, deterministic)

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.policy.value(obs)

    def outside_training(self) -> AbstractContextManager[Any]:
        return self.policy.noise_kept()

    def update(self, rollout: Rollout) -> dict[str, float]:
        self.policy.reset_noise()  # gSDE: the next rollout explores with new noise matrices
        cfg = self.cfg
        lr = self.scheduled(cfg.lr)
        self.set_lr(self.optimizer, lr)
        T, N = rollout.T, rollout.N
        pi, value = self.policy(rollout.obs.reshape(T * N, *rollout.obs.shape[2:]))
        logp, entropy = self.policy.logp_entropy(
            pi, rollout.actions.reshape(T * N, *rollout.actions.shape[2:])
        )
        terms = self.loss_terms(
            rollout, logp.view(T, N), entropy.view(T, N), value.view(T, N, -1).squeeze(-1)
        )
        loss = self.total_loss(terms)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        terms["grad_norm"] = self.clip_and_step(self.optimizer, self.params, cfg.max_grad_norm)
        out = self.finite(terms)
        out["lr"] = lr
        return out

    def modules(self) -> dict[str, nn.Module]:
        return {"policy": self.policy}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"optimizer": self.optimizer}


class Reinforce(RolloutGradient):
    name = "reinforce"
    config_cls: ClassVar = ReinforceConfig

    def __init__(self, cfg: ReinforceConfig, obs_space, action_space, device, total_steps) -> None:
        super().__init__(cfg, obs_space, action_space, device, total_steps)
        self.cfg: ReinforceConfig = cfg
        # PPO's separate actor and critic MLPs (from cfg.net and the Box-action exploration fields);
        # without a baseline the critic is never trained or used.
        self.policy = ActorCritic.for_config(obs_space, action_space, cfg).to(device)
        self.params = list(self.policy.parameters())
        self.optimizer = self.adam(self.params, cfg)

    def act(
        self, obs: torch.Tensor, deterministic: bool = False
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        actions, extras = self.policy.act(obs, deterministic)
        if not self.cfg.baseline:
            extras["value"] = torch.zeros_like(extras["value"])  # pure Monte-Carlo: no V anywhere
        return actions, extras

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """V(s) for bootstrapping the rollout end; 0 without a baseline (pure Monte-Carlo)."""
        v = self.policy.value(obs)
        return v if self.cfg.baseline else torch.zeros_like(v)

    def loss_terms(
        self, rollout: Rollout, logp: torch.Tensor, entropy: torch.Tensor, value: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        return reinforce_loss(rollout, logp, entropy, value, self.cfg)

    def total_loss(self, terms: dict[str, torch.Tensor]) -> torch.Tensor:
        loss = terms["loss_policy"] + self.cfg.ent_coef * terms["loss_entropy"]
        if self.cfg.baseline:
            loss = loss + self.cfg.vf_coef * terms["loss_value"]
        return loss
