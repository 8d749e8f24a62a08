"""Small envs for tests and examples, registered under the ``rlstudy/`` namespace."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


class CounterEnv(gym.Env):
    """Observation = 1000 * episode + t, so any transition that joins two episodes is visible.

    Episodes last 3 to 7 steps (drawn from the env's RNG) and end by termination or by truncation
    with equal chance; reward 1 per step. Episode numbers are local to each env instance.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, render_mode: str | None = None) -> None:
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Box(0.0, 1e9, shape=(1,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(2)
        self.episode = -1
        self.t = 0
        self.length = 0
        self.ends_by_termination = True

    def _obs(self) -> np.ndarray:
        return np.array([1000.0 * self.episode + self.t], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.episode += 1
        self.t = 0
        self.length = int(self.np_random.integers(3, 8))
        self.ends_by_termination = bool(self.np_random.integers(0, 2))
        return self._obs(), {}

    def get_state(self) -> dict[str, Any]:
        return {"episode": self.episode, "t": self.t, "length": self.length, "term": self.ends_by_termination}

    def set_state(self, s: dict[str, Any]) -> None:
        self.episode, self.t, self.length = int(s["episode"]), int(s["t"]), int(s["length"])
        self.ends_by_termination = bool(s["term"])

    def step(self, action: Any):
        self.t += 1
        end = self.t >= self.length
        terminated = end and self.ends_by_termination
        truncated = end and not self.ends_by_termination
        return self._obs(), 1.0, terminated, truncated, {}


def register_toy_envs() -> None:
    if "rlstudy/Counter-v0" not in gym.registry:
        gym.register("rlstudy/Counter-v0", entry_point="rlstudy.envs.toy:CounterEnv")
