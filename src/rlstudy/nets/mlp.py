"""Multi-layer perceptrons."""

from __future__ import annotations

import math

from torch import nn

ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU}


def init_layer(layer: nn.Linear | nn.Conv2d, gain: float = math.sqrt(2), bias: float = 0.0) -> nn.Module:
    """Orthogonal weights with the given gain, constant bias (CleanRL / SB3 PPO initialisation)."""
    nn.init.orthogonal_(layer.weight, gain)
    if layer.bias is not None:
        nn.init.constant_(layer.bias, bias)
    return layer


def mlp(
    in_dim: int,
    hidden: list[int],
    out_dim: int | None,
    activation: str = "tanh",
    ortho_init: bool = False,
    out_gain: float = 1.0,
) -> nn.Sequential:
    """``in_dim -> hidden... -> out_dim`` with activations between layers (none after the last).

    With ``out_dim=None`` the network ends with the last hidden activation (an encoder).
    """
    act = ACTIVATIONS[activation]
    layers: list[nn.Module] = []
    last = in_dim
    for width in hidden:
        lin = nn.Linear(last, width)
        layers += [init_layer(lin) if ortho_init else lin, act()]
        last = width
    if out_dim is not None:
        lin = nn.Linear(last, out_dim)
        layers.append(init_layer(lin, out_gain) if ortho_init else lin)
    return nn.Sequential(*layers)


def mlp_out_dim(in_dim: int, hidden: list[int]) -> int:
    return hidden[-1] if hidden else in_dim
