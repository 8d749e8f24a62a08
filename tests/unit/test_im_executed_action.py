"""Intrinsic modules see the action the env executed: a Box learner's stored sample may lie outside
the action box (a Gaussian policy's), the env receives it clipped (``Algorithm.env_actions``), and
every module's rewards and updates are those of the clipped action."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from rlstudy.algos.base import Algorithm
from rlstudy.intrinsic import IMBatch, make_intrinsic, parse_intrinsic

VEC = gym.spaces.Box(-10.0, 10.0, shape=(6,), dtype=np.float32)
BOX = gym.spaces.Box(np.array([-2.0, 0.0], np.float32), np.array([2.0, 1.0], np.float32))


@pytest.mark.parametrize(
    ("method", "reward"),
    [("curiosity", None), ("empowerment", "state"), ("empowerment", "pointwise"), ("rnd", None)],
)
def test_module_sees_the_clipped_action(method: str, reward: str | None) -> None:
    g = torch.Generator().manual_seed(0)
    obs = torch.randn(32, 6, generator=g)
    stored = torch.randn(32, 2, generator=g) * 3.0  # many outside [-2, 2] x [0, 1]
    low, high = torch.as_tensor(BOX.low), torch.as_tensor(BOX.high)
    executed = torch.maximum(torch.minimum(stored, high), low)
    assert not torch.equal(stored, executed)
    nxt = obs + torch.cat([executed, executed, executed], dim=-1)
    extra = {} if reward is None else {"reward": reward}
    out = []
    for actions in (stored, executed):
        m = make_intrinsic(parse_intrinsic({"name": method, **extra}), VEC, BOX, seed=0)
        assert m is not None
        batch = IMBatch(obs, actions, nxt)
        r0, _ = m.reward_and_update(batch)
        out.append((r0, m.reward(batch)))
    for a, b in zip(out[0], out[1], strict=True):
        assert torch.equal(a, b)


def test_env_actions_is_the_clip_the_module_applies() -> None:
    """The learners' ``env_actions`` clips Box actions to the bounds: the module's rescaled features
    of a stored action equal those of what the env received."""
    m = make_intrinsic(parse_intrinsic({"name": "curiosity"}), VEC, BOX, seed=0)
    assert m is not None
    stored = torch.tensor([[3.0, -1.0], [-5.0, 0.5], [1.0, 2.0]])

    sent = torch.as_tensor(Algorithm.env_actions(_box(), stored))  # type: ignore[arg-type]
    torch.testing.assert_close(m.action_features(stored), m.action_features(sent))
    torch.testing.assert_close(m.action_features(sent), torch.tensor([[1.0, -1.0], [-1.0, 0.0], [0.5, 1.0]]))


def _box():  # noqa: ANN202
    class Stub:
        discrete = False
        act_low, act_high = torch.as_tensor(BOX.low), torch.as_tensor(BOX.high)

    return Stub()
