"""The pixel encoders' input scaling: in-place division and 2x2 halving give the values of the plain
formulas, leave the caller's tensors alone, and the ICM paper's encoder has its published shape."""

from __future__ import annotations

import torch

from rlstudy.nets.cnn import ICMCNN, Halve, NatureCNN, scaled


def frames(shape: tuple[int, ...] = (3, 4, 84, 84), seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, shape, generator=g, dtype=torch.uint8)


def test_scaled_is_the_division_by_255_and_leaves_float_input_untouched() -> None:
    x = frames()
    assert torch.equal(scaled(x), x.float() / 255.0)  # bit for bit: the same kernel, in place
    f = x.float()
    copy = f.clone()
    assert torch.equal(scaled(f), copy / 255.0)
    assert torch.equal(f, copy)  # a float input is not divided in place


def test_halve_is_the_2x2_average() -> None:
    for shape in [(3, 4, 84, 84), (2, 1, 7, 10)]:  # odd sizes drop the last row, as avg_pool2d does
        x = frames(shape).float() / 255.0
        want = torch.nn.functional.avg_pool2d(x, 2)
        got = Halve()(x)
        assert got.shape == want.shape
        assert torch.allclose(got, want, atol=1e-6, rtol=0)


def test_icm_encoder_shape_gradients_and_cost() -> None:
    enc = ICMCNN(4)
    assert enc.out_dim == 288  # 32 channels x 3 x 3 after four stride-2 convolutions of 42x42
    x = frames()
    enc(x).sum().backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in enc.parameters())
    # about 29k weights against the Nature CNN's 1.7M (its dense layer alone has 1.6M)
    assert sum(p.numel() for p in enc.parameters()) < sum(p.numel() for p in NatureCNN(4).parameters()) / 50
