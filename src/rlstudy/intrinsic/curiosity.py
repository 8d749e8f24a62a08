"""Curiosity: the Intrinsic Curiosity Module (ICM; Pathak et al. 2017, https://arxiv.org/abs/1705.05363).

    phi            encoder of the module's own (not the policy's): a CNN on pixels (``cnn``: the Nature
                   CNN by default, or the ICM paper's small one), an MLP on vectors
    inverse g      a_hat = g(phi(s), phi(s'))           logits (Discrete) or the action (Box, in [-1, 1])
    forward f      phi_hat(s') = f(phi(s), a)
    L_inverse      cross-entropy of g's logits (one log-softmax, inside the loss); MSE for Box actions
    e(s, a, s')    288 * mean_k (f(phi(s), a) - phi(s'))_k^2   the squared forward error, as the
                   authors' code writes it (a mean over features times 288, their encoder's width),
                   so the weights below mean the same whatever phi's width (64 on vectors, 288 for
                   ``icm``, 512 for ``nature``)
    L_forward      1/2 e                                          (eq. 5)
    loss           (1 - beta) * L_inverse + beta * L_forward      (eq. 7 without its policy term)
    reward         r_int = eta / 2 * e                            (eq. 6: eta multiplies)

Eq. 7's lambda weighs the policy-gradient loss against the ICM loss; here the module has its own
Adam, which ignores a constant weight on its loss, so there is no lambda (the removed key is refused
with that reason).

``encoder_loss`` says what trains phi. ``both`` (the default): eq. 7 minimised over every parameter,
phi included, as the authors' code (no gradient stop in its forward loss), so phi is also pulled
towards features its forward model can predict, which holds them still while the inverse model
trains. ``inverse``: phi(s) and phi(s') are held fixed in L_forward and phi learns from the inverse
loss alone (the inverse-dynamics features of Burda et al. 2018, "Large-Scale Study of
Curiosity-Driven Learning"): it keeps what the agent's actions change and drops what they cannot
(section 2.2), but its features keep growing as the inverse model trains, and the forward error,
the reward, follows that growth as well as novelty (DQN on Deep Sea 20 within 60,000 steps:
``inverse`` found the reward on none of seeds 0-1, ``both`` on 2 of seeds 0-2;
tests/learning/test_exploration.py).
Pixels enter as uint8 and are scaled by 1/255 inside the encoder; the reward is not rescaled.
"""

from __future__ import annotations

from typing import Literal

import gymnasium as gym
import torch
from pydantic import Field
from torch import nn

from rlstudy.intrinsic.base import (
    IMBatch,
    IntrinsicMethodConfig,
    IntrinsicReward,
    PixelEncoder,
    make_im_encoder,
    seeded,
)
from rlstudy.nets.mlp import mlp

FORWARD_WIDTH = 288.0
"""The feature count the ICM authors' forward loss multiplies its mean by (their encoder's width)."""


class CuriosityConfig(IntrinsicMethodConfig):
    name: Literal["curiosity"] = "curiosity"
    """Curiosity (ICM, Pathak et al. 2017)."""
    beta: float = Field(0.2, ge=0.0, le=1.0)
    """Weight of the forward loss against the inverse loss: (1 - beta) L_inverse + beta L_forward
    (eq. 7). With ``encoder_loss: both`` it weighs the encoder's two gradients; with ``inverse`` the
    two losses train disjoint parameters, where Adam ignores a constant weight, so a beta other than
    the default is refused there unless ``max_grad_norm`` (one clip over all of them) is set."""
    eta: float = Field(1.0, gt=0.0)
    """Reward scale: r_int = eta / 2 * squared forward error in feature space (eq. 6). Under
    ``normalize: true`` the normaliser divides it out, so an eta other than 1 is refused there: size
    the bonus with ``coef``."""
    feature_dim: int = Field(64, ge=1)
    """Width of phi's features on vector observations (pixels: the CNN's width)."""
    hidden: list[int] = Field(default_factory=lambda: [128])
    """Hidden widths of the encoder MLP (vectors), the inverse and the forward model."""
    activation: Literal["tanh", "relu", "elu"] = "relu"
    """Activation between hidden layers."""
    encoder_loss: Literal["both", "inverse"] = "both"
    """What trains the encoder phi: ``both`` losses (eq. 7 over every parameter, as the ICM authors'
    code), or the ``inverse`` loss alone (phi held fixed in the forward loss: inverse-dynamics
    features, as Burda et al. 2018's large-scale study; rlstudy's only form before this option)."""
    cnn: PixelEncoder = "nature"
    """Encoder on pixels: ``nature`` (the Nature DQN CNN, 512 features), ``thesis`` (its thesis
    variant, 128) or ``icm`` (the ICM paper's four 32x3x3/2 ELU convolutions on 42x42 frames, 288)."""

    def inert(self, on_policy: bool) -> str | None:
        if self.scale_cancelled("eta"):
            return self.scale_refusal("eta", "eta / 2 * error")
        if self.changed("beta") and self.encoder_loss == "inverse" and self.max_grad_norm is None:
            return (
                "intrinsic.beta does nothing with intrinsic.encoder_loss=inverse and no max_grad_norm: the "
                "inverse and forward losses then train disjoint parameters and Adam ignores a constant "
                "weight on each; set encoder_loss=both (beta weighs the encoder's two gradients) or leave "
                "beta out"
            )
        return super().inert(on_policy)

    def inert_on(self, obs_space: gym.Space, action_space: gym.Space) -> str | None:
        return self._space_key(obs_space, pixels_only=("cnn",), vectors_only=("feature_dim",))


class Curiosity(IntrinsicReward):
    """ICM over transitions (s, a, s'); reads ``obs`` and ``next_obs`` (what the learner sees)."""

    cfg: CuriosityConfig

    def __init__(
        self,
        cfg: CuriosityConfig,
        obs_space: gym.Space,
        action_space: gym.Space,
        device: torch.device | str = "cpu",
        seed: int = 0,
    ) -> None:
        super().__init__(cfg, obs_space, action_space, device, seed)
        with seeded(seed):
            self.encoder = make_im_encoder(obs_space, cfg.cnn, cfg.hidden, cfg.feature_dim, cfg.activation)
            d = self.encoder.out_dim
            self.inverse = mlp(2 * d, cfg.hidden, self.action_dim, cfg.activation)
            self.forward_model = mlp(d + self.action_dim, cfg.hidden, d, cfg.activation)
        self.nets = nn.ModuleDict(
            {"encoder": self.encoder, "inverse": self.inverse, "forward_model": self.forward_model}
        ).to(self.device)
        self.opt = self.adam(self.nets)

    def modules(self) -> dict[str, nn.Module]:
        return {"icm": self.nets}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"icm": self.opt}

    def _forward_error(self, phi: torch.Tensor, a: torch.Tensor, phi_next: torch.Tensor) -> torch.Tensor:
        """e = FORWARD_WIDTH * mean_k (f(phi(s), a) - phi(s'))_k^2 per transition, (B,)."""
        pred = self.forward_model(torch.cat([phi, a], dim=-1))
        return FORWARD_WIDTH * (pred - phi_next).pow(2).mean(-1)

    def _reward(self, batch: IMBatch) -> torch.Tensor:
        phi, phi_next = batch.encode_pair(self.encoder)
        return self.cfg.eta / 2.0 * self._forward_error(phi, self.action_features(batch.actions), phi_next)

    def _update(self, batch: IMBatch) -> dict[str, torch.Tensor | float]:
        phi, phi_next = batch.encode_pair(self.encoder)
        return self._learn(phi, phi_next, batch.actions)

    def _reward_and_update(self, batch: IMBatch) -> tuple[torch.Tensor, dict[str, torch.Tensor | float]]:
        # One encoder pass serves both: the reward is eta times the forward loss of each row.
        phi, phi_next = batch.encode_pair(self.encoder)
        with torch.no_grad():
            a = self.action_features(batch.actions)
            r = self.cfg.eta / 2.0 * self._forward_error(phi, a, phi_next)
        return r, self._learn(phi, phi_next, batch.actions)

    def _learn(
        self, phi: torch.Tensor, phi_next: torch.Tensor, actions: torch.Tensor
    ) -> dict[str, torch.Tensor | float]:
        """The ICM loss and one optimizer step from the encoded transitions."""
        cfg = self.cfg
        a = self.action_features(actions)
        out = self.inverse(torch.cat([phi, phi_next], dim=-1))
        if self.discrete:
            inverse_loss = nn.functional.cross_entropy(out, actions.long().reshape(-1))
        else:
            inverse_loss = (out - a).pow(2).sum(-1).mean()
        if cfg.encoder_loss == "inverse":
            phi, phi_next = phi.detach(), phi_next.detach()
        forward_loss = 0.5 * self._forward_error(phi, a, phi_next).mean()
        loss = (1.0 - cfg.beta) * inverse_loss + cfg.beta * forward_loss
        self.step(loss, self.opt, list(self.nets.parameters()))
        return {
            "loss_icm": loss.detach(),
            "loss_inverse": inverse_loss.detach(),
            "loss_forward": forward_loss.detach(),
        }
