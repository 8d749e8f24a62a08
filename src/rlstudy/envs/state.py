"""Capture and restore the state of running environments, so a resumed run continues its episodes.

Supported: Gymnasium's classic-control envs and FrozenLake / CliffWalking (their state and RNG) in a
SyncVectorEnv or CartPole's own vector env, MuJoCo envs (the full integration state through ``mj_getState`` and the RNG),
ALE envs (``cloneState(include_rng=True)``), the pure-Python MiniGrid and MinAtar envs (their
attribute graph written as plain data by ``envs.objstate``, which builds back only their own classes
and NumPy's RNGs: ``PURE_PYTHON``), any env that defines ``get_state()`` / ``set_state()``,
and the wrappers' counters (time limit, order enforcing, Atari preprocessing, frame stacks) plus the
vector env's autoreset flags. ``capture`` returns None for anything else: the caller then says that
resume is exact for the learner but not for the episodes in flight.

The result is plain data (numbers, lists, dicts, numpy arrays, bytes); ``io.checkpoint`` encodes it.
"""

from __future__ import annotations

import copy
from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np

from rlstudy.envs.objstate import Unsupported, from_plain, to_plain

# Per unwrapped env class: the attributes that change while it runs (besides its RNG).
CLASSIC_STATE: dict[str, tuple[str, ...]] = {
    "CartPoleEnv": ("state", "steps_beyond_terminated"),
    "CartPoleVectorEnv": ("state", "steps", "prev_done", "steps_beyond_terminated", "low", "high"),
    "PendulumEnv": ("state", "last_u"),
    "MountainCarEnv": ("state",),
    "Continuous_MountainCarEnv": ("state",),
    "AcrobotEnv": ("state",),
    "FrozenLakeEnv": ("s", "lastaction"),
    "CliffWalkingEnv": ("s", "lastaction"),
}
# Per wrapper class: the counters it keeps.
WRAPPER_STATE: dict[str, tuple[str, ...]] = {
    "TimeLimit": ("_elapsed_steps",),
    "OrderEnforcing": ("_has_reset",),
    "AtariPreprocessing": ("lives", "game_over", "obs_buffer"),
    "FrameStackObservation": ("obs_queue",),
}
# MuJoCo quantities computed from the state that envs read before their next step (mj_step leaves
# them as computed at the start of its last substep, so they cannot be recomputed from qpos alone).
MUJOCO_DERIVED = (
    "xpos", "xquat", "xmat", "xipos", "ximat", "subtree_com", "cinert", "cvel", "cacc",
    "cfrc_int", "cfrc_ext", "qfrc_actuator", "sensordata", "site_xpos", "site_xmat", "geom_xpos", "geom_xmat",
)  # fmt: skip
# Wrappers with nothing to restore.
STATELESS_WRAPPERS = {
    "PassiveEnvChecker",
    "TransformReward",
    "TransformObservation",
    "ClipAction",
    "RescaleAction",
    "FireReset",
    "RoomInfo",
    "OneHotObservation",
    "ImageObservation",
    "PackedObservation",
    "ImgObsWrapper",  # MiniGrid's observation transforms; FlatObsWrapper's cache follows the mission
    "FlatObsWrapper",
    "FullyObsWrapper",
    "RGBImgObsWrapper",
    "RGBImgPartialObsWrapper",
    "OneHotPartialObsWrapper",
}
# Pure-Python env packages whose envs' state is their attributes (less spaces, rendering and the RNG,
# which is saved apart), written as plain data; only these packages' classes are built back.
PURE_PYTHON = ("minigrid", "minatar")
_NOT_STATE = {
    "action_space", "observation_space", "spec", "metadata", "render_mode", "window", "clock",
    "_np_random", "_np_random_seed", "mission_space",
}  # fmt: skip


def _rng_state(env: Any) -> dict[str, Any] | None:
    rng = getattr(env, "_np_random", None)
    return None if rng is None else copy.deepcopy(rng.bit_generator.state)


def _set_rng(env: Any, state: dict[str, Any] | None) -> None:
    if state is not None:
        env.np_random.bit_generator.state = state


def _capture_core(env: Any) -> dict[str, Any] | None:
    """The unwrapped env's own state, or None when this kind of env is not supported."""
    name = type(env).__name__
    if hasattr(env, "get_state") and hasattr(env, "set_state"):
        return {"kind": "custom", "state": env.get_state(), "rng": _rng_state(env)}
    if name in CLASSIC_STATE:
        attrs = {a: copy.deepcopy(getattr(env, a)) for a in CLASSIC_STATE[name] if hasattr(env, a)}
        return {"kind": "classic", "attrs": attrs, "rng": _rng_state(env)}
    if (
        hasattr(env, "model")
        and hasattr(env, "data")
        and type(env).__module__.startswith("gymnasium.envs.mujoco")
    ):
        import mujoco

        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        buf = np.empty(mujoco.mj_stateSize(env.model, spec), dtype=np.float64)
        mujoco.mj_getState(env.model, env.data, buf, spec)
        derived = {k: getattr(env.data, k).copy() for k in MUJOCO_DERIVED}
        return {"kind": "mujoco", "integration": buf, "derived": derived, "rng": _rng_state(env)}
    if type(env).__module__.split(".")[0] in PURE_PYTHON:
        attrs = {k: v for k, v in vars(env).items() if k not in _NOT_STATE}
        try:
            plain = to_plain(attrs, PURE_PYTHON)
        except Unsupported:
            return None
        return {"kind": "objects", "attrs": plain, "rng": _rng_state(env)}
    if hasattr(env, "ale") and type(env).__name__ == "AtariEnv":
        return {
            "kind": "ale",
            "ale": bytes(env.ale.cloneState(include_rng=True).serialize()),
            "rng": _rng_state(env),
        }
    return None


def _restore_core(env: Any, s: dict[str, Any]) -> None:
    kind = s["kind"]
    if kind == "custom":
        env.set_state(s["state"])
    elif kind == "classic":
        for a, v in s["attrs"].items():
            setattr(env, a, copy.deepcopy(v))
    elif kind == "mujoco":
        import mujoco

        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        mujoco.mj_setState(env.model, env.data, s["integration"], spec)
        # mj_forward fills every derived quantity; setting the state again restores the solver's warm
        # start it rewrote; the saved derived arrays replace the recomputed ones (see MUJOCO_DERIVED).
        mujoco.mj_forward(env.model, env.data)
        mujoco.mj_setState(env.model, env.data, s["integration"], spec)
        for k, v in s["derived"].items():
            getattr(env.data, k)[...] = v
    elif kind == "objects":
        vars(env).update(from_plain(s["attrs"], PURE_PYTHON))
    elif kind == "ale":
        import ale_py

        env.ale.restoreState(ale_py.ALEState(s["ale"]))
    _set_rng(env, s["rng"])


def _capture_env(env: gym.Env) -> dict[str, Any] | None:
    wrappers: list[dict[str, Any]] = []
    w: Any = env
    while isinstance(w, gym.Wrapper):
        name = type(w).__name__
        if name in WRAPPER_STATE:
            attrs = {}
            for a in WRAPPER_STATE[name]:
                v = getattr(w, a)
                attrs[a] = list(v) if isinstance(v, deque) else copy.deepcopy(v)
            wrappers.append(attrs)
        elif name in STATELESS_WRAPPERS:
            wrappers.append({})
        else:
            return None
        w = w.env
    core = _capture_core(w)
    return None if core is None else {"wrappers": wrappers, "core": core}


def _restore_env(env: gym.Env, s: dict[str, Any]) -> None:
    w: Any = env
    i = 0
    while isinstance(w, gym.Wrapper):
        for a, v in s["wrappers"][i].items():
            old = getattr(w, a)
            if isinstance(old, deque):
                setattr(w, a, deque(copy.deepcopy(v), maxlen=old.maxlen))
            else:
                setattr(w, a, copy.deepcopy(v))
        w = w.env
        i += 1
    _restore_core(w, s["core"])


def capture(envs: gym.vector.VectorEnv) -> dict[str, Any] | None:
    """State of every sub-env and the vector env's autoreset flags; None when not capturable."""
    if isinstance(envs, gym.vector.SyncVectorEnv):
        subs = [_capture_env(e) for e in envs.envs]
        if any(s is None for s in subs):
            return None
        return {"kind": "sync", "subs": subs, "autoreset": envs._autoreset_envs.copy()}
    core = _capture_core(envs.unwrapped)
    if core is None or isinstance(envs, gym.vector.VectorWrapper):
        return None
    return {"kind": "vector", "core": core}


def restore(envs: gym.vector.VectorEnv, state: dict[str, Any]) -> None:
    if state["kind"] == "sync":
        assert isinstance(envs, gym.vector.SyncVectorEnv)
        for e, s in zip(envs.envs, state["subs"], strict=True):
            _restore_env(e, s)
        envs._autoreset_envs = np.asarray(state["autoreset"]).copy()
    else:
        _restore_core(envs.unwrapped, state["core"])
