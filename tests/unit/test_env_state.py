"""Captured env state, restored into a new vector env, continues the same trajectory bit for bit."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch

from rlstudy.config.schema import EnvConfig
from rlstudy.envs.factory import make_vec_env
from rlstudy.envs.objstate import Unsupported, from_plain, to_plain
from rlstudy.envs.state import PURE_PYTHON, capture, restore
from rlstudy.io.checkpoint import decode, encode


def through_torch(x: object) -> object:
    """``x`` saved by torch and read back as a checkpoint is: weights_only, which runs no code."""
    buf = io.BytesIO()
    torch.save(x, buf)
    buf.seek(0)
    return torch.load(buf, weights_only=True)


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
        ("MiniGrid-KeyCorridorS3R1-v0", 2, 200),  # rooms that list their neighbours: a cyclic graph
        ("MiniGrid-DoorKey-5x5-v0", 2, 200),
        ("MinAtar/Breakout-v0", 2, 300),  # the game shares its RandomState with its Environment
    ],
)
def test_capture_restore_continues_exactly(env_id: str, num_envs: int, steps: int) -> None:
    cfg = EnvConfig(
        id=env_id,
        num_envs=num_envs,
        max_episode_steps=40 if env_id == "CartPole-v1" or env_id.startswith("MiniGrid") else None,
        vectorization="sync"
        if env_id.startswith("ALE/")
        else "auto",  # the C++ fast path has no state access
    )
    a = make_vec_env(cfg, seed=3)
    a.reset(seed=3)
    roll(a, [a.action_space.sample() for _ in range(17)])
    saved = through_torch(encode(capture(a)))  # the checkpoint's encoding and file, as a resume reads them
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
        "MinAtar/Breakout-v0",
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


class _Foreign:
    """A class outside the env packages: never written into env state, never built from it."""


def test_object_graphs_are_plain_data_with_shared_and_cyclic_references() -> None:
    from minigrid.core.roomgrid import Room
    from minigrid.core.world_object import Door, Key

    a, b = Room((0, 0), (3, 3)), Room((2, 0), (3, 3))
    door = Door("red", is_locked=True)
    a.neighbors, b.neighbors = [b], [a]  # a cycle
    a.doors, b.doors = [door], [door]  # one object seen twice
    rs = np.random.RandomState(5)
    graph = {"rooms": [a, b], "key": Key("red"), "rng": rs, "rng_again": rs, "n": np.int64(3)}
    plain = through_torch(encode(to_plain(graph, PURE_PYTHON)))
    back = from_plain(decode(plain), PURE_PYTHON)
    ra, rb = back["rooms"]
    assert ra.neighbors[0] is rb and rb.neighbors[0] is ra
    assert ra.doors[0] is rb.doors[0] and ra.doors[0].is_locked and ra.doors[0].color == "red"
    assert back["rng"] is back["rng_again"] and back["rng"].randint(1 << 30) == rs.randint(1 << 30)
    assert type(back["n"]) is np.int64 and back["n"] == 3
    assert type(back["key"]) is Key


def test_foreign_objects_are_neither_written_nor_built() -> None:
    with pytest.raises(Unsupported):
        to_plain({"f": lambda: 0}, PURE_PYTHON)
    with pytest.raises(Unsupported):
        to_plain({"o": _Foreign()}, PURE_PYTHON)
    forged = {"__obj__": 0, "cls": f"{__name__}:_Foreign", "attrs": []}
    with pytest.raises(ValueError, match="outside the packages"):
        from_plain(forged, PURE_PYTHON)
    forged = {"__obj__": 0, "cls": "minigrid.core.world_object:COLORS", "attrs": []}
    with pytest.raises(ValueError, match="not a class"):
        from_plain(forged, PURE_PYTHON)


def test_checkpoint_encoding_keeps_zero_d_arrays() -> None:
    back = decode(through_torch(encode({"s": np.asarray(2, dtype=np.int64), "v": np.arange(3.0)})))
    assert back["s"].shape == () and back["s"].dtype == np.int64 and back["v"].shape == (3,)
