"""The algorithm registry: name -> Algorithm class (each class names its config class)."""

from __future__ import annotations

from rlstudy.algos.base import Algorithm
from rlstudy.algos.dqn import DQN
from rlstudy.algos.ppo import PPO

ALGORITHMS: dict[str, type[Algorithm]] = {"ppo": PPO, "dqn": DQN}

__all__ = ["ALGORITHMS", "Algorithm"]
