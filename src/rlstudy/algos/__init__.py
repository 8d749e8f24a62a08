"""The algorithm registry: name -> Algorithm class (each class names its config class)."""

from __future__ import annotations

from rlstudy.algos.a2c import A2C
from rlstudy.algos.base import Algorithm
from rlstudy.algos.ddpg import DDPG
from rlstudy.algos.dqn import DQN
from rlstudy.algos.ppo import PPO
from rlstudy.algos.reinforce import Reinforce
from rlstudy.algos.sac import SAC
from rlstudy.algos.sac_discrete import SACDiscrete
from rlstudy.algos.td3 import TD3

ALGORITHMS: dict[str, type[Algorithm]] = {
    "ppo": PPO,
    "dqn": DQN,
    "ddpg": DDPG,
    "td3": TD3,
    "sac": SAC,
    "sac_discrete": SACDiscrete,
    "reinforce": Reinforce,
    "a2c": A2C,
}

__all__ = ["ALGORITHMS", "Algorithm"]
