"""Configuration: typed models (schema.py), their loading (load.py), tuned defaults and presets."""

from rlstudy.config.load import build_config, dump_config, load_run_config, presets
from rlstudy.config.schema import RunConfig

__all__ = ["RunConfig", "build_config", "dump_config", "load_run_config", "presets"]
