"""Encoders chosen from the observation space, and the action-distribution maths the policies share."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from rlstudy.config.schema import NetConfig
from rlstudy.nets.cnn import Encoder, NatureCNN, ThesisCNN


def is_image_space(space: gym.Space) -> bool:
    """A uint8 Box of rank 3 (C, H, W) or (H, W, C) is treated as pixels."""
    return isinstance(space, gym.spaces.Box) and space.dtype == np.uint8 and len(space.shape) == 3


def flat_dim(space: gym.Space) -> int:
    if isinstance(space, gym.spaces.Discrete):
        return int(space.n)
    assert space.shape is not None
    return int(np.prod(space.shape))


class Flatten(Encoder):
    """Vector observations: flatten trailing dims and cast to float. Discrete ones: one-hot."""

    def __init__(self, space: gym.Space) -> None:
        super().__init__()
        self.discrete = isinstance(space, gym.spaces.Discrete)
        self.n = int(space.n) if isinstance(space, gym.spaces.Discrete) else 0
        self.out_dim = flat_dim(space)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if self.discrete:
            return nn.functional.one_hot(obs.long().reshape(-1), self.n).float()
        return obs.reshape(obs.shape[0], -1).float()


def make_encoder(space: gym.Space, net: NetConfig) -> Encoder:
    """The observation encoder; its ``out_dim`` attribute gives the feature width."""
    if is_image_space(space):
        assert space.shape is not None
        channels, screen = space.shape[0], space.shape[-1]
        if net.cnn == "nature":
            return NatureCNN(channels, screen, net.ortho_init)
        return ThesisCNN(channels, screen, net.ortho_init)
    return Flatten(space)


def categorical_sample(logits: torch.Tensor) -> torch.Tensor:
    """One sample per row by the Gumbel-max trick (cheaper than torch.distributions per step)."""
    u = torch.rand_like(logits).clamp_(1e-20, 1.0)
    return torch.argmax(logits - torch.log(-torch.log(u)), dim=-1)


def categorical_logp(logits: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """log pi(a|s) alone, shape (B,) (acting needs no entropy)."""
    return torch.log_softmax(logits, dim=-1).gather(-1, actions.long().unsqueeze(-1)).squeeze(-1)


def categorical_logp_entropy(
    logits: torch.Tensor, actions: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """log pi(a|s) and the entropy of a categorical with the given unnormalised logits, shape (B,)."""
    logp_all = torch.log_softmax(logits, dim=-1)
    logp = logp_all.gather(-1, actions.long().unsqueeze(-1)).squeeze(-1)
    entropy = -(logp_all.exp() * logp_all).sum(-1)
    return logp, entropy


_LOG_2PI = float(np.log(2.0 * np.pi))


def gaussian_logp_entropy(
    mean: torch.Tensor, log_std: torch.Tensor, actions: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Diagonal Gaussian: log-density of ``actions`` summed over action dims, and the entropy; (B,)."""
    log_std = log_std.expand_as(mean)
    z = (actions - mean) * torch.exp(-log_std)
    logp = (-0.5 * z.pow(2) - log_std - 0.5 * _LOG_2PI).sum(-1)
    entropy = (0.5 + 0.5 * _LOG_2PI + log_std).sum(-1)
    return logp, entropy
