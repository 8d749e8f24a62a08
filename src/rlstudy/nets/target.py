"""Target networks: Polyak averaging (tau = 1 is a hard copy)."""

from __future__ import annotations

import torch
from torch import nn


@torch.no_grad()
def polyak(target: nn.Module, online: nn.Module, tau: float) -> None:
    """target <- tau * online + (1 - tau) * target for parameters; buffers are copied."""
    t_params: list[torch.Tensor] = list(target.parameters())
    o_params: list[torch.Tensor] = list(online.parameters())
    if tau == 1.0:
        torch._foreach_copy_(t_params, o_params)
    else:
        torch._foreach_lerp_(t_params, o_params, tau)
    for t, o in zip(target.buffers(), online.buffers(), strict=True):
        t.copy_(o)
