"""Captured env state, restored into a new vector env, continues the same trajectory bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from rlstudy.config.schema import EnvConfig
from rlstudy.envs.factory import make_vec_env
from rlstudy.envs.state import capture, restore
from rlstudy.io.checkpoint import decode, encode


def roll(envs, actions: list[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    out = []
    for a in actions:
        obs, r, term, trunc, _ = envs.step(a)
        out.append((obs.copy(), r.copy(), term.copy(), trunc.copy()))
    return out


@pytest.mark.parametrize(
    ("env_id", "num_envs", "steps"),
    [
        ("CartPole-v1", 3, 300),  # CartPole's own vector env; episodes end and reset inside the window
        ("Pendulum-v1", 2, 250),  # SyncVectorEnv, time limit 200 crossed
        ("Ant-v5", 1, 60),
        ("Humanoid-v5", 1, 60),
        ("ALE/SpaceInvaders-v5", 1, 60),
    ],
)
def test_capture_restore_continues_exactly(env_id: str, num_envs: int, steps: int) -> None:
    cfg = EnvConfig(
        id=env_id,
        num_envs=num_envs,
        max_episode_steps=40 if env_id == "CartPole-v1" else None,
        vectorization="sync"
        if env_id.startswith("ALE/")
        else "auto",  # the C++ fast path has no state access
    )
    a = make_vec_env(cfg, seed=3)
    a.reset(seed=3)
    roll(a, [a.action_space.sample() for _ in range(17)])
    saved = encode(capture(a))  # through the checkpoint encoding, as a real resume does
    actions = [a.action_space.sample() for _ in range(steps)]
    first = roll(a, actions)
    b = make_vec_env(cfg, seed=99)  # a different seed: everything must come from the captured state
    b.reset(seed=99)
    restore(b, decode(saved))
    second = roll(b, actions)
    for x, y in zip(first, second, strict=True):
        for u, v in zip(x, y, strict=True):
            np.testing.assert_array_equal(u, v)
    assert any(t.any() or tr.any() for _, _, t, tr in first) or env_id in (
        "Ant-v5",
        "Humanoid-v5",
        "ALE/SpaceInvaders-v5",
    )
    a.close()
    b.close()


def test_atari_fast_path_is_not_capturable() -> None:
    envs = make_vec_env(EnvConfig(id="ALE/SpaceInvaders-v5", vectorization="vector_entry_point"), seed=0)
    envs.reset(seed=0)
    assert capture(envs) is None  # the trainer then warns that resume is exact for the learner only
