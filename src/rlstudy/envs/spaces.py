"""The observation spaces rlstudy takes: Box as it is, Discrete one-hot encoded into a float32 Box (as
SB3's ``preprocess_obs`` does), anything else refused in one line naming the wrapper that would fit.

The encoding is a wrapper applied where every env is built (``make_vec_env``), so the nets, replay
and rollout buffers, the observation normaliser, intrinsic-motivation modules, checkpoints, exact
resume, evaluation and video all see a plain Box. Gymnasium 1.4 has no one-hot wrapper of its own:
``FlattenObservation`` one-hot encodes a Discrete too, but into an int64 Box.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from rlstudy.errors import RLStudyError

_FLAT_LEAVES = (gym.spaces.Box, gym.spaces.Discrete, gym.spaces.MultiDiscrete, gym.spaces.MultiBinary)


def _one_hot_space(space: gym.spaces.Discrete) -> gym.spaces.Box:
    return gym.spaces.Box(0.0, 1.0, shape=(int(space.n),), dtype=np.float32)


class OneHotObservation(gym.ObservationWrapper[np.ndarray, Any, Any]):
    """A Discrete(n, start) observation k as a float32 vector of n zeros with a one at k - start."""

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env)
        space = env.observation_space
        assert isinstance(space, gym.spaces.Discrete)
        self._n, self._start = int(space.n), int(space.start)
        self.observation_space = _one_hot_space(space)

    def observation(self, observation: Any) -> np.ndarray:
        out = np.zeros(self._n, dtype=np.float32)
        out[int(observation) - self._start] = 1.0
        return out


class OneHotVectorObservation(gym.vector.VectorObservationWrapper):
    """``OneHotObservation`` for a vector env built by its own ``vector_entry_point``."""

    def __init__(self, env: gym.vector.VectorEnv) -> None:
        super().__init__(env)
        space = env.single_observation_space
        assert isinstance(space, gym.spaces.Discrete)
        self._n, self._start = int(space.n), int(space.start)
        self.single_observation_space = _one_hot_space(space)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, env.num_envs)

    def observations(self, observations: Any) -> np.ndarray:
        index = np.asarray(observations, dtype=np.int64).reshape(-1) - self._start
        out = np.zeros((index.shape[0], self._n), dtype=np.float32)
        out[np.arange(index.shape[0]), index] = 1.0
        return out


def _flattenable(space: gym.Space[Any]) -> bool:
    if isinstance(space, _FLAT_LEAVES):
        return True
    if isinstance(space, gym.spaces.Tuple):
        return all(_flattenable(s) for s in space.spaces)
    if isinstance(space, gym.spaces.Dict):
        return all(_flattenable(s) for s in space.spaces.values())
    return False


def check_observation_space(space: gym.Space[Any], env_id: str) -> None:
    """Refuse, in one line, an observation space rlstudy cannot take (all but Box and Discrete)."""
    if isinstance(space, gym.spaces.Box | gym.spaces.Discrete):
        return
    kind = type(space).__name__
    if _flattenable(space):
        later = " (Dict observations are not supported yet)" if kind == "Dict" else ""
        fix = (
            "wrap the env in gymnasium.wrappers.FlattenObservation to make it a flat Box"
            " (register the wrapped env under its own id, e.g. in a module named as 'module:EnvId')"
        )
    else:
        later, fix = "", "no wrapper fits: rlstudy needs fixed-size observations"
    raise RLStudyError(
        f"{env_id}: observation space {space} is not supported{later}; rlstudy takes Box and "
        f"Discrete observations; {fix}"
    )


def adapt_observations(env: gym.Env[Any, Any], env_id: str) -> gym.Env[Any, Any]:
    """``env`` with its observations as rlstudy takes them, or an RLStudyError naming the space."""
    check_observation_space(env.observation_space, env_id)
    if isinstance(env.observation_space, gym.spaces.Discrete):
        return OneHotObservation(env)
    return env


def adapt_vector_observations(envs: gym.vector.VectorEnv, env_id: str) -> gym.vector.VectorEnv:
    """``adapt_observations`` for a whole vector env (one built by its own vector_entry_point)."""
    check_observation_space(envs.single_observation_space, env_id)
    if isinstance(envs.single_observation_space, gym.spaces.Discrete):
        return OneHotVectorObservation(envs)
    return envs
