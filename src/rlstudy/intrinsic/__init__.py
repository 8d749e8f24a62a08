"""Intrinsic-motivation rewards (plug-ins for every algorithm).

``INTRINSIC`` maps a method name to its (config class, module class); "none" adds nothing. Each method
is one file: ``curiosity.py`` (ICM), ``empowerment.py`` (MINE), ``rnd.py``, behind the contract in
``base.py``; ``normalize.py`` holds the intrinsic-return normaliser and ``combine_rewards``.
``IntrinsicSection`` is the discriminated union of the config classes (chosen by ``name``);
``parse_intrinsic`` validates a mapping into one with did-you-mean errors.
"""

from __future__ import annotations

from typing import Annotated, Any

import gymnasium as gym
import torch
from pydantic import Field, ValidationError

from rlstudy.errors import ConfigError, did_you_mean
from rlstudy.intrinsic.base import IMBatch, IntrinsicMethodConfig, IntrinsicReward, NoIntrinsicConfig
from rlstudy.intrinsic.curiosity import Curiosity, CuriosityConfig
from rlstudy.intrinsic.empowerment import Empowerment, EmpowermentConfig
from rlstudy.intrinsic.normalize import IntrinsicReturnNormalizer, combine_rewards, scale_intrinsic
from rlstudy.intrinsic.rnd import RND, RNDConfig

INTRINSIC: dict[str, tuple[type[IntrinsicMethodConfig], type[IntrinsicReward] | None]] = {
    "none": (NoIntrinsicConfig, None),
    "curiosity": (CuriosityConfig, Curiosity),
    "empowerment": (EmpowermentConfig, Empowerment),
    "rnd": (RNDConfig, RND),
}

IntrinsicSection = Annotated[
    NoIntrinsicConfig | CuriosityConfig | EmpowermentConfig | RNDConfig, Field(discriminator="name")
]
"""The ``intrinsic`` config section: one method's config, chosen by its ``name``."""


REMOVED: dict[tuple[str, str], str] = {
    ("curiosity", "lam"): (
        "intrinsic.lam was removed: it multiplied the ICM loss, which the module's own Adam optimises, "
        "and Adam ignores a constant loss weight (eq. 7's lambda weighs the policy loss, which the module "
        "does not see); leave it out (intrinsic.lr sets how fast the module learns)"
    ),
}
"""Keys a method once had, with why they went and what to use: refused in what a user writes, dropped
from a saved run's config.yaml (``drop_removed``), where they never acted."""


def drop_removed(data: dict[str, Any]) -> dict[str, Any]:
    """An ``intrinsic`` mapping without the keys in ``REMOVED`` (reading a saved config)."""
    name = str(data.get("name", "none"))
    return {k: v for k, v in data.items() if (name, k) not in REMOVED}


def parse_intrinsic(data: dict[str, Any] | None) -> IntrinsicMethodConfig:
    """Validate an ``intrinsic`` mapping (``{"name": "rnd", "update_proportion": 0.25}``) into its
    method's config; unknown methods, keys of another method and bad values raise ConfigError."""
    data = dict(data or {})
    name = str(data.get("name", "none"))
    if name not in INTRINSIC:
        raise ConfigError(
            f"unknown intrinsic method {name!r}{did_you_mean(name, INTRINSIC)}; available: {', '.join(INTRINSIC)}"
        )
    cfg_cls = INTRINSIC[name][0]
    fields = cfg_cls.model_fields
    for key in data:
        if key in INTRINSIC and key != "none":  # intrinsic.rnd.init_steps: a nested section per method
            own = [k for k in INTRINSIC[key][0].model_fields if k not in IntrinsicMethodConfig.model_fields]
            raise ConfigError(
                f"unknown config key intrinsic.{key}: choose the method with intrinsic.name={key} (or --im "
                f"{key}); its keys sit directly under intrinsic (e.g. intrinsic.{own[0]}), and a file may "
                f"carry values per method under by_intrinsic.{key}.intrinsic"
            )
        if (name, key) in REMOVED:
            raise ConfigError(REMOVED[(name, key)])
        if key not in fields:
            owners = [m for m, (c, _) in INTRINSIC.items() if m != name and key in c.model_fields]
            elsewhere = f"; {key!r} belongs to {' and '.join(owners)}" if owners else ""
            raise ConfigError(
                f"unknown config key intrinsic.{key} for method {name!r}{did_you_mean(str(key), fields)}"
                f"{elsewhere}; valid keys here: {', '.join(fields)}"
            )
    try:
        return cfg_cls.model_validate(data)
    except ValidationError as e:
        err = e.errors()[0]
        loc = ".".join(str(p) for p in err["loc"])
        msg = str(err["msg"]).removeprefix("Value error, ")
        if not loc:
            raise ConfigError(msg) from None
        raise ConfigError(f"invalid config value intrinsic.{loc}: {msg} (got {err.get('input')!r})") from None


def make_intrinsic(
    cfg: IntrinsicMethodConfig,
    obs_space: gym.Space,
    action_space: gym.Space,
    device: torch.device | str = "cpu",
    seed: int = 0,
) -> IntrinsicReward | None:
    """The module for ``cfg`` (None for "none"), its networks on ``device`` and seeded by ``seed``."""
    cls = INTRINSIC[cfg.name][1]
    return None if cls is None else cls(cfg, obs_space, action_space, device, seed)


__all__ = [
    "INTRINSIC",
    "IMBatch",
    "IntrinsicMethodConfig",
    "IntrinsicReturnNormalizer",
    "IntrinsicReward",
    "IntrinsicSection",
    "combine_rewards",
    "make_intrinsic",
    "parse_intrinsic",
    "scale_intrinsic",
]
