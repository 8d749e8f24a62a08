"""make_vec_env: a Gymnasium vector env for any registered id, Atari and MuJoCo included.

Vector envs keep Gymnasium's default next-step autoreset: the step after an episode ends returns the
first observation of the next one with reward 0 and its action ignored. ``train/collect.py`` drops
that step from learning. Rewards stay raw here; the training-only transforms (sign clipping,
normalisation) happen in the collector, so episode returns are always the raw ones.
"""

from __future__ import annotations

import os
from collections.abc import Callable

import gymnasium as gym

from rlstudy.config.defaults import env_family, is_atari
from rlstudy.config.schema import EnvConfig
from rlstudy.envs.toy import register_toy_envs
from rlstudy.errors import RLStudyError, did_you_mean

_ALE_REGISTERED = False


def _register(env_id: str) -> None:
    global _ALE_REGISTERED
    register_toy_envs()
    if is_atari(env_id) and not _ALE_REGISTERED:
        import ale_py

        gym.register_envs(ale_py)
        _ALE_REGISTERED = True


def check_env_id(env_id: str) -> None:
    """Fail with close matches when the id is not registered."""
    _register(env_id)
    if env_id in gym.registry:
        return
    if not _ALE_REGISTERED:
        import ale_py

        gym.register_envs(ale_py)
    hint = did_you_mean(env_id, gym.registry.keys())
    raise RLStudyError(
        f"unknown environment id {env_id!r}{hint}; see gymnasium.pprint_registry() for all ids"
    )


def _atari_thunk(cfg: EnvConfig, render_mode: str | None) -> Callable[[], gym.Env]:
    from rlstudy.envs.atari import make_single

    return lambda: make_single(cfg, render_mode)


def _thunk(cfg: EnvConfig, render_mode: str | None) -> Callable[[], gym.Env]:
    def make() -> gym.Env:
        kwargs = dict(cfg.kwargs)
        if cfg.max_episode_steps is not None:
            kwargs["max_episode_steps"] = cfg.max_episode_steps
        return gym.make(cfg.id, render_mode=render_mode, **kwargs)

    return make


def make_vec_env(
    cfg: EnvConfig,
    seed: int | None = None,
    num_envs: int | None = None,
    render_mode: str | None = None,
) -> gym.vector.VectorEnv:
    """Build (and seed, when ``seed`` is given) the vector env described by ``cfg``. Training and
    evaluation use the same env: the training-only signals (life-loss terminations, FIRE after a lost
    life, reward clipping) are made by the collector."""
    check_env_id(cfg.id)
    n = num_envs or cfg.num_envs
    family = env_family(cfg.id)
    if family == "mujoco":
        os.environ.setdefault("MUJOCO_GL", "egl")
    spec = gym.registry[cfg.id]
    mode = cfg.vectorization
    if mode == "auto":
        # Montezuma's Revenge keeps the Gymnasium path, whose env exposes the RAM that gives the room
        native = (
            spec.vector_entry_point is not None and render_mode is None and "MontezumaRevenge" not in cfg.id
        )
        mode = "vector_entry_point" if native else "sync"
    try:
        if mode == "vector_entry_point" and family == "atari":
            from rlstudy.envs.atari import make_fast

            envs = make_fast(cfg, n)
        elif mode == "vector_entry_point":
            if spec.vector_entry_point is None:
                raise RLStudyError(f"{cfg.id} has no vectorised implementation; use env.vectorization=sync")
            kwargs = dict(cfg.kwargs)
            if cfg.max_episode_steps is not None:
                kwargs["max_episode_steps"] = cfg.max_episode_steps
            envs = gym.make_vec(cfg.id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
        else:
            thunk = _atari_thunk(cfg, render_mode) if family == "atari" else _thunk(cfg, render_mode)
            cls = gym.vector.AsyncVectorEnv if mode == "async" else gym.vector.SyncVectorEnv
            envs = cls([thunk for _ in range(n)])
    except TypeError as e:
        raise RLStudyError(f"cannot make {cfg.id} with env.kwargs={cfg.kwargs}: {e}") from None
    if seed is not None:
        envs.action_space.seed(seed)
    return envs
