"""How much of an environment an agent's evaluation episodes cover.

Two measures, one per kind of environment:

- **distinct states** (small envs: observations that are not images and hold at most
  ``MAX_HASHED_SIZE`` numbers): the number of different observations seen, after rounding every
  component to ``decimals`` places (default 1, a grid of 0.1) so that nearby continuous states count
  once. Observations are the raw ones the env returns (before any normalisation).
- **rooms visited** (Montezuma's Revenge): the set of room indices the player entered, read from the
  Atari RAM (address 3 holds the current room; the game starts in room 1) after every step.

Other environments (Atari games other than Montezuma's Revenge, large observations) report neither.
"""

from __future__ import annotations

from typing import Protocol

import gymnasium as gym
import numpy as np

from rlstudy.config.schema import EnvConfig

MAX_HASHED_SIZE = 1024
"""Observations with more numbers than this are not hashed (every state would look new)."""
ROOM_RAM_ADDRESS = 3
"""Montezuma's Revenge keeps the current room index at this RAM address."""


class Coverage(Protocol):
    """Told about each observation an evaluation env produces (env index ``i``, its observation)."""

    def observe(self, i: int, obs: np.ndarray) -> None: ...

    def summary(self) -> dict[str, int | list[int] | None]: ...


class StateCoverage:
    """Distinct observations after rounding each component to ``decimals`` places."""

    def __init__(self, decimals: int = 1) -> None:
        self.decimals = decimals
        self.seen: set[bytes] = set()

    def observe(self, i: int, obs: np.ndarray) -> None:
        # + 0.0 turns -0.0 (np.round(-0.04, 1)) into 0.0, so both signs of zero hash alike.
        key = np.round(np.asarray(obs, dtype=np.float64), self.decimals) + 0.0
        self.seen.add(key.tobytes())

    @property
    def count(self) -> int:
        return len(self.seen)

    def summary(self) -> dict[str, int | list[int] | None]:
        return {"distinct_states": self.count, "rooms_visited": None}


class RoomCoverage:
    """Montezuma's Revenge rooms entered, read from each sub-env's RAM (needs a SyncVectorEnv)."""

    def __init__(self, envs: gym.vector.VectorEnv) -> None:
        subs = getattr(envs, "envs", None)
        if subs is None:
            raise TypeError("RoomCoverage reads each env's RAM and needs a SyncVectorEnv")
        self.ales = [env.unwrapped.ale for env in subs]  # type: ignore[attr-defined]
        self.rooms: set[int] = set()

    def observe(self, i: int, obs: np.ndarray) -> None:
        self.rooms.add(int(self.ales[i].getRAM()[ROOM_RAM_ADDRESS]))

    def summary(self) -> dict[str, int | list[int] | None]:
        return {"distinct_states": None, "rooms_visited": sorted(self.rooms)}


def is_montezuma(env_id: str) -> bool:
    return "MontezumaRevenge" in env_id


def hashable_space(space: gym.Space) -> bool:
    """Small, non-image observation spaces, whose rounded observations are counted."""
    if isinstance(space, gym.spaces.Discrete | gym.spaces.MultiDiscrete | gym.spaces.MultiBinary):
        return True
    if not isinstance(space, gym.spaces.Box) or space.shape is None:
        return False
    image = space.dtype == np.uint8 and len(space.shape) == 3
    return not image and int(np.prod(space.shape)) <= MAX_HASHED_SIZE


def eval_env_config(cfg: EnvConfig) -> EnvConfig:
    """The env config evaluation builds from: Montezuma's Revenge needs Python sub-envs for its RAM."""
    if is_montezuma(cfg.id) and cfg.vectorization != "sync":
        return cfg.model_copy(update={"vectorization": "sync"})
    return cfg


def coverage_for(env_id: str, envs: gym.vector.VectorEnv, decimals: int = 1) -> Coverage | None:
    """The coverage measure that fits this env, or None."""
    if is_montezuma(env_id) and hasattr(envs, "envs"):
        return RoomCoverage(envs)
    if hashable_space(envs.single_observation_space):
        return StateCoverage(decimals)
    return None
