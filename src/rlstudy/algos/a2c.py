"""Advantage Actor-Critic (A2C): the synchronous version of A3C (Mnih et al. 2016,
https://arxiv.org/abs/1602.01783), with Stable-Baselines3's defaults.

N envs step in lockstep for ``n_steps``; then one gradient step on

    loss = -mean[ A_t log pi(a_t | s_t) ] + vf_coef * mean[ (G_t - V(s_t))^2 ] - ent_coef * mean[ H(pi(. | s_t)) ]

with A_t and G_t = A_t + V(s_t) from GAE (``returns.gae``). At ``gae_lambda`` = 1 (the default, as
in SB3) G_t is the n-step bootstrapped return of the paper: rewards to the end of the rollout (or of
the episode) plus the discounted V of the state reached; a termination bootstraps nothing, a
truncation bootstraps V(final observation). Means run over the valid steps only (Gymnasium's
autoreset steps are masked out). RMSprop (alpha 0.99, eps 1e-5, as SB3) or Adam; global gradient
clipping; the learning rate may follow a schedule (``lin_X``). The update is REINFORCE's
(``algos/reinforce.py``, ``RolloutGradient``) with these loss terms.
Discrete actions: categorical policy. Box actions: diagonal Gaussian with a state-independent log-std,
or gSDE (``sde``, ``nets/actor_critic.py``).
Two reward streams (``value_heads`` 2): two value heads as PPO's (``algos/ppo.py``), loss_value =
loss_value1 + loss_value2, and the policy follows A = A1 + (adv_coef2 / adv_coef) * A2: the env's
stream keeps weight 1, as in the one-head twin: A2C does not standardise its advantages by default,
so their scale is the size of the policy's step (``A2CConfig.adv_coef``).
"""

from __future__ import annotations

from typing import ClassVar, Literal

import torch
from pydantic import Field

from rlstudy.algos.ppo import TwoStreamConfig, stream_advantages
from rlstudy.algos.reinforce import RolloutGradient, explained_variance, masked_mean, masked_standardize
from rlstudy.data.rollout import Rollout
from rlstudy.nets.actor_critic import ActorCritic


class A2CConfig(TwoStreamConfig):
    name: Literal["a2c"] = "a2c"
    n_steps: int = Field(5, ge=1)
    """Steps per env in each rollout: the n of the n-step returns."""
    lr: float | str = 7e-4
    """Learning rate (constant or lin_X)."""
    optimizer: Literal["rmsprop", "adam"] = "rmsprop"
    """RMSprop (as the paper and SB3) or Adam (uses adam_eps)."""
    rmsprop_alpha: float = Field(0.99, gt=0.0, lt=1.0)
    """RMSprop smoothing constant of the squared-gradient average."""
    rmsprop_eps: float = Field(1e-5, gt=0.0)
    """RMSprop epsilon (PyTorch's form: added to the root, as SB3 uses it)."""
    gae_lambda: float = Field(1.0, ge=0.0, le=1.0)
    """GAE lambda; 1 gives the n-step bootstrapped returns of A2C."""
    ent_coef: float = Field(0.0, ge=0.0)
    """Entropy bonus weight."""
    vf_coef: float = Field(0.5, ge=0.0)
    """Value loss weight."""
    normalize_advantage: bool = False
    """Standardise the advantages over the valid steps of each rollout."""
    adv_coef: float = Field(2.0, ge=0.0)
    """With two value heads: the first stream's share of the policy's advantage, relative to
    ``adv_coef2`` (Burda et al.: 2 to 1). A2C follows A = A1 + (adv_coef2 / adv_coef) * A2: the first
    stream's advantage keeps weight 1, so a run with a second stream takes the same first-stream
    policy gradient as its one-head twin, in the same balance with the entropy bonus and the value
    loss, where adv_coef * A1 would double it against them and against the gradient-norm clip (the
    second head's value loss still adds to the clipped norm). PPO standardises its advantages, which
    leaves only the ratio in effect; A2C does not by default, so it is the ratio here as well (and
    with ``normalize_advantage`` the two forms are the same). 0: the policy follows adv_coef2 * A2
    alone."""
    adv_coef2: float = Field(1.0, ge=0.0)
    """With two value heads: the second stream's share, relative to ``adv_coef``; its advantage
    enters A2C's with weight adv_coef2 / adv_coef (0.5 by default)."""


def policy_weights(cfg: A2CConfig) -> tuple[float, float]:
    """The weights (w1, w2) of A = w1 * A1 + w2 * A2 with two value heads: (1, adv_coef2 / adv_coef),
    or (0, adv_coef2) when adv_coef is 0 (``A2CConfig.adv_coef``)."""
    if cfg.adv_coef == 0.0:
        return 0.0, cfg.adv_coef2
    return 1.0, cfg.adv_coef2 / cfg.adv_coef


def a2c_loss(
    rollout: Rollout,
    logp: torch.Tensor,
    entropy: torch.Tensor,
    value: torch.Tensor,
    cfg: A2CConfig,
) -> dict[str, torch.Tensor]:
    """The loss terms on one rollout. ``logp``, ``entropy``, ``value``: (T, N) from the current
    network at ``rollout.obs`` / ``rollout.actions`` (``value`` (T, N, 2) with two value heads);
    steps with ``rollout.valid`` False count nowhere.
    The total is loss_policy + vf_coef * loss_value + ent_coef * loss_entropy."""
    valid = rollout.valid
    streams = cfg
    if cfg.value_heads == 2:  # A = A1 + (adv_coef2 / adv_coef) * A2 (policy_weights)
        w1, w2 = policy_weights(cfg)
        streams = cfg.model_copy(update={"adv_coef": w1, "adv_coef2": w2})
    adv, ret, old_values = stream_advantages(rollout, streams, cfg.gae_lambda)
    if cfg.normalize_advantage:
        adv = masked_standardize(adv, valid)
    loss_policy = -masked_mean(adv.detach() * logp, valid)
    loss_entropy = -masked_mean(entropy, valid)
    if old_values is None:
        return {
            "loss_policy": loss_policy,
            "loss_value": masked_mean((ret.detach() - value).pow(2), valid),
            "loss_entropy": loss_entropy,
            "explained_variance": explained_variance(rollout.values, ret, valid),
        }
    sq = (ret.detach() - value).pow(2)
    # the second head learns on every step, the autoreset one included (V2 of an episode's final
    # observation, which its last step bootstraps from: returns.gae_continuing)
    value1, value2 = masked_mean(sq[..., 0], valid), sq[..., 1].mean()
    return {
        "loss_policy": loss_policy,
        "loss_value": value1 + value2,
        "loss_entropy": loss_entropy,
        "explained_variance": explained_variance(old_values[..., 0], ret[..., 0], valid),
        "loss_value1": value1,
        "loss_value2": value2,
        "explained_variance2": explained_variance(old_values[..., 1], ret[..., 1], torch.ones_like(valid)),
    }


class A2C(RolloutGradient):
    name = "a2c"
    config_cls: ClassVar = A2CConfig

    def __init__(self, cfg: A2CConfig, obs_space, action_space, device, total_steps) -> None:
        super().__init__(cfg, obs_space, action_space, device, total_steps)
        self.cfg: A2CConfig = cfg
        # PPO's separate actor and critic MLPs (from cfg.net and the Box-action exploration fields)
        self.policy = ActorCritic.for_config(obs_space, action_space, cfg, cfg.value_heads).to(device)
        if cfg.value_heads == 2:
            self.stored_extras = ("logp", "value", "value2")
        self.params = list(self.policy.parameters())
        self.optimizer: torch.optim.Optimizer
        if cfg.optimizer == "rmsprop":
            self.optimizer = torch.optim.RMSprop(
                self.params, lr=self.scheduled(cfg.lr), alpha=cfg.rmsprop_alpha, eps=cfg.rmsprop_eps
            )
        else:
            self.optimizer = self.adam(self.params, cfg)

    def loss_terms(
        self, rollout: Rollout, logp: torch.Tensor, entropy: torch.Tensor, value: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        return a2c_loss(rollout, logp, entropy, value, self.cfg)

    def total_loss(self, terms: dict[str, torch.Tensor]) -> torch.Tensor:
        cfg = self.cfg
        return terms["loss_policy"] + cfg.vf_coef * terms["loss_value"] + cfg.ent_coef * terms["loss_entropy"]
