from __future__ import annotations

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")


@pytest.fixture
def quiet_overrides() -> list[str]:
    """Overrides that keep short test runs fast: no TensorBoard, no periodic evaluation."""
    return ["log.tensorboard=false", "train.eval_every=null"]
