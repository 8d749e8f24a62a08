"""One contiguous buffer for a set of parameters and their gradients.

Eager PyTorch on a CPU spends most of a small network's update in per-tensor overhead: Adam, gradient
clipping and zeroing each loop over every parameter. With every parameter (and its .grad) a view into
one flat tensor, those become single-tensor operations. Measured here on PPO's CartPole networks:
Adam.step fell from 160 us to about 40 us per update. Modules keep their own Parameters, so
state_dict, load_state_dict and Polyak updates work as before.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch
from torch import nn


def flatten_parameters(params: Iterable[nn.Parameter]) -> nn.Parameter:
    """Re-home ``params`` (all on one device and dtype) into one flat Parameter whose ``.grad`` is
    preallocated; each original parameter and its gradient become views into it. Autograd then
    accumulates straight into the flat gradient. Gradients must be zeroed in place, never set to None."""
    params = list(params)
    if not params:
        raise ValueError("no parameters to flatten")
    device, dtype = params[0].device, params[0].dtype
    total = sum(p.numel() for p in params)
    flat = nn.Parameter(torch.empty(total, device=device, dtype=dtype))
    flat.grad = torch.zeros(total, device=device, dtype=dtype)
    offset = 0
    with torch.no_grad():
        for p in params:
            n = p.numel()
            flat[offset : offset + n].copy_(p.reshape(-1))
            p.data = flat.data[offset : offset + n].view_as(p)
            p.grad = flat.grad[offset : offset + n].view_as(p)
            offset += n
    return flat


class FlatAdam(torch.optim.Adam):
    """torch's Adam over one flattened parameter; ``zero_grad`` always zeroes in place (setting the
    flat gradient to None would detach it from the views the modules accumulate into).

    With the fused kernel and plain Adam options, every step after the first calls that kernel
    directly: the same two operations torch's ``Adam.step`` ends in (step count + 1, then
    ``torch._fused_adam_`` with the group's lr, betas and eps), so the result is bit-for-bit torch's
    (tests/unit/test_flat_params.py), without the ~40 us of bookkeeping around them (measured here:
    82 against 41 us per step on a 67k-parameter net), which a small network's update pays every time.
    The first step, and any other option, goes through torch's own ``step``, which builds the state."""

    def __init__(self, params: Iterable[nn.Parameter], lr: float, eps: float, **kwargs: object) -> None:
        self.flat = flatten_parameters(params)
        super().__init__([self.flat], lr=lr, eps=eps, **kwargs)  # type: ignore[arg-type]
        group = self.param_groups[0]
        self._lean = bool(group["fused"]) and not (
            group["amsgrad"]
            or group["maximize"]
            or group["capturable"]
            or group["differentiable"]
            or group["weight_decay"] != 0
            or group.get("decoupled_weight_decay", False)
        )

    def zero_grad(self, set_to_none: bool = True) -> None:
        assert self.flat.grad is not None
        self.flat.grad.zero_()

    @torch.no_grad()
    def step(self, closure=None):  # type: ignore[no-untyped-def,override]
        state = self.state.get(self.flat)
        if (
            closure is not None
            or not self._lean
            or not state
            or isinstance(self.param_groups[0]["lr"], torch.Tensor)
        ):
            return super().step(closure)
        group = self.param_groups[0]
        beta1, beta2 = group["betas"]
        grad = self.flat.grad
        assert grad is not None  # preallocated, zeroed in place, never None
        step_t = state["step"]
        step_t.add_(1)
        torch._fused_adam_(
            [self.flat],
            [grad],
            [state["exp_avg"]],
            [state["exp_avg_sq"]],
            [],
            [step_t],
            amsgrad=False,
            lr=group["lr"],
            beta1=beta1,
            beta2=beta2,
            weight_decay=0.0,
            eps=group["eps"],
            maximize=False,
            grad_scale=None,
            found_inf=None,
        )
        return None
