"""Flattened parameters train exactly like separate ones."""

from __future__ import annotations

import copy

import torch
from torch import nn

from rlstudy.nets.flat import FlatAdam


def test_flat_adam_matches_torch_adam() -> None:
    torch.manual_seed(0)
    net = nn.Sequential(nn.Linear(4, 16), nn.Tanh(), nn.Linear(16, 3))
    ref = copy.deepcopy(net)
    opt = FlatAdam(net.parameters(), lr=1e-2, eps=1e-5, fused=True)
    ref_opt = torch.optim.Adam(ref.parameters(), lr=1e-2, eps=1e-5)
    x = torch.randn(32, 4)
    for _ in range(5):
        for model, o in ((net, opt), (ref, ref_opt)):
            o.zero_grad()
            model(x).pow(2).mean().backward()
            torch.nn.utils.clip_grad_norm_(list(model.parameters()), 0.5)
            o.step()
    for a, b in zip(net.parameters(), ref.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-6, atol=1e-7)
    # the module's parameters and gradients are views of the flat buffers
    assert all(p.data_ptr() >= opt.flat.data_ptr() for p in net.parameters())
    assert opt.flat.grad is not None and float(opt.flat.grad.abs().sum()) > 0
    # load_state_dict writes through the views
    net.load_state_dict(ref.state_dict())
    torch.testing.assert_close(opt.flat[:64], torch.cat([p.reshape(-1) for p in ref.parameters()])[:64])


def test_flat_adam_direct_kernel_step_is_torch_fused_adam_bit_for_bit() -> None:
    """FlatAdam's own step (the fused kernel called directly after the first step) against torch's
    fused Adam over the same flat buffer: equal to the bit, also across a state_dict round trip and
    a learning-rate change between steps."""
    torch.manual_seed(1)
    net = nn.Sequential(nn.Linear(5, 32), nn.ReLU(), nn.Linear(32, 2))
    ref = copy.deepcopy(net)
    opt = FlatAdam(net.parameters(), lr=3e-3, eps=1e-8, fused=True)
    ref_flat = nn.Parameter(torch.cat([p.detach().reshape(-1) for p in ref.parameters()]))
    ref_opt = torch.optim.Adam([ref_flat], lr=3e-3, eps=1e-8, fused=True)
    assert opt._lean
    for k in range(12):
        g = torch.randn(ref_flat.shape, generator=torch.Generator().manual_seed(k))
        opt.flat.grad.copy_(g)  # type: ignore[union-attr]
        ref_flat.grad = g.clone()
        if k == 6:
            for o in (opt, ref_opt):
                o.param_groups[0]["lr"] = 1e-3
            again = FlatAdam(copy.deepcopy(net).parameters(), lr=1e-3, eps=1e-8, fused=True)
            again.load_state_dict(opt.state_dict())
            assert torch.equal(again.state[again.flat]["exp_avg"], opt.state[opt.flat]["exp_avg"])
        opt.step()
        ref_opt.step()
        assert torch.equal(opt.flat.detach(), ref_flat.detach()), k
        assert torch.equal(opt.state[opt.flat]["step"], ref_opt.state[ref_flat]["step"]), k
