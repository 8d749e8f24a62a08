"""Environments: the vector-env factory and the toy envs (registered with Gymnasium on import)."""

from rlstudy.envs.factory import check_env_id, make_vec_env
from rlstudy.envs.toy import register_toy_envs

register_toy_envs()

__all__ = ["check_env_id", "make_vec_env", "register_toy_envs"]
