"""Environments: the vector-env factory and the toy envs used by tests."""

from rlstudy.envs.factory import check_env_id, make_vec_env

__all__ = ["check_env_id", "make_vec_env"]
