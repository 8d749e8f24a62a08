from __future__ import annotations

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")


@pytest.fixture
def quiet_overrides() -> list[str]:
    """Overrides that keep short test runs fast: no TensorBoard, no periodic evaluation."""
    return ["log.tensorboard=false", "train.eval_every=null"]


@pytest.fixture
def one_torch_thread():
    """torch on one thread for the test (small tensors; the figures hold beside other work)."""
    import torch

    prev = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(prev)
