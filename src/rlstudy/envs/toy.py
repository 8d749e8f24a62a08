"""Small envs for tests and examples, registered under the ``rlstudy/`` namespace.

Counter-v0 (transition bookkeeping), DeepSea-v0 and DeepSea<N>-v0 (deep exploration), Grid-v0 (a
deterministic grid whose empowerment is known) and Controllability-v0 (part of the observation obeys
the action, part is noise). Each keeps its state in a few numbers (``get_state`` / ``set_state``).
"""

from __future__ import annotations

import inspect
from typing import Any

import gymnasium as gym
import numpy as np


class CounterEnv(gym.Env):
    """Observation = 1000 * episode + t, so any transition that joins two episodes is visible.

    Episodes last 3 to 7 steps (drawn from the env's RNG) and end by termination or by truncation
    with equal chance; reward 1 per step. Episode numbers are local to each env instance and start
    again at 0 when the env is reset with a seed (so a seeded reset is reproducible).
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
        self.episode = 0 if seed is not None else self.episode + 1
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


class DeepSeaEnv(gym.Env):
    """bsuite's Deep Sea (Osband et al. 2019, https://arxiv.org/abs/1908.03568, appendix of bsuite's
    ``deep_sea``): an N x N grid, the agent starts top left and falls one row per step, moving one
    column left or right (clipped at the walls). Going right costs 0.01 / N; reward 1 comes only from
    going right in the bottom-right cell, so one action sequence of N in 2^N finds it. Which action
    means "right" is drawn per cell once from ``mapping_seed`` (bsuite's ``mapping_seed``), whatever
    seeds the env's resets get; without it, from the env's RNG at every seeded reset, so the envs of a
    vector env (seeds s, s + 1, ...) would each face a problem of their own behind the same
    observations. A run never builds it so: when its config is resolved, ``run_env_kwargs`` gives it
    the run's seed as ``mapping_seed`` (one problem per run seed, as bsuite; the mapping env 0 of a
    run drew before), so training and evaluation envs alike share it, unless
    ``env.kwargs.mapping_seed`` is set (null keeps the draw per seeded reset). Episodes last N steps and end by termination. Observation:
    one-hot (N, N) float32 of (row, column), all zeros after the last step; actions Discrete(2).
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self, size: int = 10, mapping_seed: int | None = None, render_mode: str | None = None
    ) -> None:
        if size < 1:
            raise ValueError(f"size must be >= 1, got {size}")
        self.size = int(size)
        self.mapping_seed = mapping_seed
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Box(0.0, 1.0, shape=(self.size, self.size), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(2)
        self.row = 0
        self.column = 0
        self.action_right = np.zeros((self.size, self.size), dtype=np.int64)
        """The action that moves right in each cell (row, column)."""
        self._mapped = False

    def _obs(self) -> np.ndarray:
        obs = np.zeros((self.size, self.size), dtype=np.float32)
        if self.row < self.size:
            obs[self.row, self.column] = 1.0
        return obs

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if self.mapping_seed is not None:
            if not self._mapped:
                rng = np.random.default_rng(self.mapping_seed)
                self.action_right = rng.integers(0, 2, size=(self.size, self.size)).astype(np.int64)
                self._mapped = True
        elif seed is not None or not self._mapped:
            self.action_right = self.np_random.integers(0, 2, size=(self.size, self.size)).astype(np.int64)
            self._mapped = True
        self.row, self.column = 0, 0
        return self._obs(), {}

    def step(self, action: Any):
        right = int(action) == int(self.action_right[self.row, self.column])
        reward = 0.0
        if right:
            if self.column == self.size - 1 and self.row == self.size - 1:
                reward += 1.0
            reward -= 0.01 / self.size
            self.column = min(self.column + 1, self.size - 1)
        else:
            self.column = max(self.column - 1, 0)
        self.row += 1
        return self._obs(), reward, self.row >= self.size, False, {}

    def get_state(self) -> dict[str, Any]:
        return {
            "row": self.row,
            "column": self.column,
            "mapping": self.action_right.tolist(),
            "mapped": self._mapped,
        }

    def set_state(self, s: dict[str, Any]) -> None:
        self.row, self.column = int(s["row"]), int(s["column"])
        self.action_right = np.asarray(s["mapping"], dtype=np.int64).reshape(self.size, self.size)
        self._mapped = bool(s["mapped"])


GRID_MOVES = np.array([[0, 0], [-1, 0], [1, 0], [0, -1], [0, 1]], dtype=np.int64)
"""Grid-v0's actions as (row, column) steps: stay, up, down, left, right."""


class GridEnv(gym.Env):
    """A deterministic size x size grid (default 5) with actions stay / up / down / left / right; a move
    into a wall stays put. No reward; episodes are truncated after ``max_steps``. The start cell is
    drawn uniformly from the env's RNG. Observation: one-hot (size * size,) float32 of the cell
    row * size + column. One-step empowerment is log 5 away from walls, log 4 at an edge, log 3 in a
    corner (the number of distinct cells one step reaches).
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, size: int = 5, max_steps: int = 50, render_mode: str | None = None) -> None:
        self.size = int(size)
        self.max_steps = int(max_steps)
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Box(0.0, 1.0, shape=(self.size * self.size,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(len(GRID_MOVES))
        self.pos = np.zeros(2, dtype=np.int64)
        self.t = 0

    def _obs(self) -> np.ndarray:
        obs = np.zeros(self.size * self.size, dtype=np.float32)
        obs[self.pos[0] * self.size + self.pos[1]] = 1.0
        return obs

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.pos = self.np_random.integers(0, self.size, size=2).astype(np.int64)
        self.t = 0
        return self._obs(), {}

    def step(self, action: Any):
        self.pos = np.clip(self.pos + GRID_MOVES[int(action)], 0, self.size - 1)
        self.t += 1
        return self._obs(), 0.0, False, self.t >= self.max_steps, {}

    def get_state(self) -> dict[str, Any]:
        return {"pos": [int(p) for p in self.pos], "t": self.t}

    def set_state(self, s: dict[str, Any]) -> None:
        self.pos = np.asarray(s["pos"], dtype=np.int64)
        self.t = int(s["t"])


class ControllabilityEnv(gym.Env):
    """Observation = [one-hot of the last action (n_actions,), one-hot of a noise symbol (n_noise,)],
    float32: the first part follows the action exactly, the second is redrawn uniformly every step from
    the env's RNG whatever the agent does. No reward; episodes are truncated after ``max_steps``.
    Empowerment of the first part is log n_actions, of the second 0.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self, n_actions: int = 4, n_noise: int = 4, max_steps: int = 50, render_mode: str | None = None
    ) -> None:
        self.n_actions, self.n_noise, self.max_steps = int(n_actions), int(n_noise), int(max_steps)
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Box(
            0.0, 1.0, shape=(self.n_actions + self.n_noise,), dtype=np.float32
        )
        self.action_space = gym.spaces.Discrete(self.n_actions)
        self.last = 0
        self.noise = 0
        self.t = 0

    def _obs(self) -> np.ndarray:
        obs = np.zeros(self.n_actions + self.n_noise, dtype=np.float32)
        obs[self.last] = 1.0
        obs[self.n_actions + self.noise] = 1.0
        return obs

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.last, self.t = 0, 0
        self.noise = int(self.np_random.integers(0, self.n_noise))
        return self._obs(), {}

    def step(self, action: Any):
        self.last = int(action)
        self.noise = int(self.np_random.integers(0, self.n_noise))
        self.t += 1
        return self._obs(), 0.0, False, self.t >= self.max_steps, {}

    def get_state(self) -> dict[str, Any]:
        return {"last": self.last, "noise": self.noise, "t": self.t}

    def set_state(self, s: dict[str, Any]) -> None:
        self.last, self.noise, self.t = int(s["last"]), int(s["noise"]), int(s["t"])


DEEP_SEA_SIZES = (10, 20, 30, 40)
"""Sizes also registered under their own ids, rlstudy/DeepSea<N>-v0."""


def run_env_kwargs(env_id: str, kwargs: dict[str, Any], run_seed: int) -> dict[str, Any]:
    """The ``env.kwargs`` of a run of seed ``run_seed``: for a toy env that takes ``mapping_seed``
    (Deep Sea), ``kwargs`` with ``mapping_seed: run_seed`` unless they (or the id's registration) give
    one, so every env the run builds from its config (the training vector env, evaluation, RND's
    warm-up, video) faces one problem, drawn from the run's seed; any other env's ``kwargs`` as given."""
    register_toy_envs()
    spec = gym.registry.get(env_id)
    if spec is None or not isinstance(spec.entry_point, str):
        return kwargs
    module, _, name = spec.entry_point.partition(":")
    if module != __name__ or "mapping_seed" in kwargs or "mapping_seed" in spec.kwargs:
        return kwargs
    if "mapping_seed" not in inspect.signature(globals()[name]).parameters:
        return kwargs
    return {**kwargs, "mapping_seed": int(run_seed)}


def register_toy_envs() -> None:
    """Register the toy envs with Gymnasium (idempotent)."""
    specs: dict[str, tuple[str, dict[str, Any]]] = {
        "rlstudy/Counter-v0": ("CounterEnv", {}),
        "rlstudy/DeepSea-v0": ("DeepSeaEnv", {}),
        "rlstudy/Grid-v0": ("GridEnv", {}),
        "rlstudy/Controllability-v0": ("ControllabilityEnv", {}),
        **{f"rlstudy/DeepSea{n}-v0": ("DeepSeaEnv", {"size": n}) for n in DEEP_SEA_SIZES},
    }
    for env_id, (cls, kwargs) in specs.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=f"rlstudy.envs.toy:{cls}", kwargs=kwargs)
