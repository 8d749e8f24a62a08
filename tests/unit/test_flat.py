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
