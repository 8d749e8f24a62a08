"""One evaluation for every library: full episodes of ``predict(obs) -> action`` on a plain ``gym.make`` env.

``predict`` takes one observation as the env returns it and gives the action the env takes (each library's
deterministic policy: rlstudy ``agent.predict(obs, deterministic=True)``, SB3 ``model.predict(obs,
deterministic=True)[0]``, Tianshou ``tianshou_recipes.deterministic_predict``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

Predict = Callable[[Any], Any]


def episode_returns(predict: Predict, env: Any, episodes: int) -> list[float]:
    """Returns of ``episodes`` full episodes; each starts with an unseeded reset (seed the env once before)."""
    returns = []
    for _ in range(episodes):
        obs, _ = env.reset()
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(predict(obs))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return returns


def mean_return(predict: Predict, env_id: str, seed: int, episodes: int) -> tuple[float, float]:
    """Mean and std of the returns of ``episodes`` episodes on a fresh ``gym.make(env_id)`` seeded once with
    ``seed`` (pick seeds no training or periodic evaluation used)."""
    import gymnasium as gym

    env = gym.make(env_id)
    try:
        env.reset(seed=seed)
        returns = episode_returns(predict, env, episodes)
    finally:
        env.close()
    return float(np.mean(returns)), float(np.std(returns))
