"""Image encoders for stacked Atari frames: uint8 (N, C, 84, 84) in, features out.

Observations stay uint8 in storage; the scaling to [0, 1] happens here, inside the network.
"""

from __future__ import annotations

import torch
from torch import nn

from rlstudy.nets.mlp import init_layer


class Encoder(nn.Module):
    """Maps observations (B, *obs) to features (B, out_dim)."""

    out_dim: int


class ImageEncoder(Encoder):
    """A CNN over uint8 frames."""


class ConvTrunk(ImageEncoder):
    """Mnih et al. 2015's convolutions (32x8/4, 64x4/2, 64x3/1, ReLU), then the dense layers
    ``dense_sizes`` (ReLU); subclasses name the sizes."""

    dense_sizes: tuple[int, ...] = ()

    def __init__(self, in_channels: int, screen: int = 84, ortho_init: bool = True) -> None:
        super().__init__()
        wrap = init_layer if ortho_init else (lambda m: m)
        self.convs = nn.Sequential(
            wrap(nn.Conv2d(in_channels, 32, 8, stride=4)),
            nn.ReLU(),
            wrap(nn.Conv2d(32, 64, 4, stride=2)),
            nn.ReLU(),
            wrap(nn.Conv2d(64, 64, 3, stride=1)),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            width = self.convs(torch.zeros(1, in_channels, screen, screen)).shape[1]
        layers: list[nn.Module] = []
        for size in self.dense_sizes:
            layers += [wrap(nn.Linear(width, size)), nn.ReLU()]
            width = size
        self.dense = nn.Sequential(*layers)
        self.out_dim = width

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.dense(self.convs(obs.float() / 255.0))


class NatureCNN(ConvTrunk):
    """Mnih et al. 2015: the convolutions, then dense 512."""

    dense_sizes = (512,)


class ThesisCNN(ConvTrunk):
    """The thesis variant: the same three convolutions, then dense 3136 -> 256 -> 128."""

    dense_sizes = (256, 128)
