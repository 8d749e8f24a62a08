"""Build a RunConfig from defaults, YAML files, presets and ``--set a.b=value`` overrides.

Every failure is a ConfigError with one line that names the key path and the fix.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from rlstudy.algos import ALGORITHMS
from rlstudy.envs.factory import check_env_id, resolve_wrappers
from rlstudy.envs.families import FAMILIES, bare_env_id, env_family
from rlstudy.envs.toy import run_env_kwargs
from rlstudy.errors import ConfigError, did_you_mean
from rlstudy.intrinsic import INTRINSIC, drop_removed, parse_intrinsic
from rlstudy.runconfig.defaults import builtin_defaults
from rlstudy.runconfig.model import SECTIONS, RunConfig

TOP_KEYS = ("algo", "env", "train", "log", "checkpoint", "intrinsic", "by_algo", "by_intrinsic", "by_family")
SECTION_KEYS = TOP_KEYS[:-3]
"""The sections of a resolved config; ``by_algo`` / ``by_intrinsic`` / ``by_family`` only live in files
and presets."""


def presets() -> list[str]:
    """Names of the presets shipped with the package."""
    folder = resources.files("rlstudy.runconfig") / "presets"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """A new dict: ``over`` merged into ``base``, recursing into nested dicts."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def read_yaml(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file not found: {p} (presets: {', '.join(presets())})")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{p}:{where} is not valid YAML ({getattr(e, 'problem', e)})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: a config file must be a mapping of sections (algo, env, train, ...)")
    return data


def read_config_source(source: str | Path) -> dict[str, Any]:
    """A YAML file path, or the name of a shipped preset."""
    p = Path(source)
    if p.is_file():
        return read_yaml(p)
    if str(source) in presets():
        text = (resources.files("rlstudy.runconfig") / "presets" / f"{source}.yaml").read_text()
        return yaml.safe_load(text) or {}
    hint = did_you_mean(str(source), presets())
    raise ConfigError(f"config file not found: {source}{hint} (presets: {', '.join(presets())})")


def parse_override(item: str) -> dict[str, Any]:
    """``a.b.c=value`` -> {"a": {"b": {"c": value}}}; the value is read as YAML (numbers, bools, lists)."""
    if "=" not in item:
        raise ConfigError(f"--set expects KEY=VALUE, got {item!r} (e.g. --set algo.lr=1e-3)")
    key, raw = item.split("=", 1)
    parts = [p for p in key.strip().split(".") if p]
    if not parts:
        raise ConfigError(f"--set {item!r}: empty key")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    out: dict[str, Any] = {}
    node = out
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value
    return out


def _nested_model(model: type[BaseModel], field: str) -> type[BaseModel] | None:
    ann = model.model_fields[field].annotation
    return ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None


def check_keys(data: Any, model: type[BaseModel], path: str) -> None:
    """Unknown keys fail with the nearest valid name (before pydantic sees the data)."""
    if not isinstance(data, dict):
        return
    fields = model.model_fields
    for key, value in data.items():
        if key not in fields:
            where = f"{path}.{key}" if path else str(key)
            hint = did_you_mean(str(key), fields)
            raise ConfigError(f"unknown config key {where}{hint}; valid keys here: {', '.join(fields)}")
        sub = _nested_model(model, key)
        if sub is not None:
            check_keys(value, sub, f"{path}.{key}" if path else key)


def _format_error(err: ValidationError, prefix: str) -> str:
    e = err.errors()[0]
    loc = ".".join(str(p) for p in e["loc"])
    where = f"{prefix}.{loc}" if prefix and loc else (prefix or loc)
    msg = e["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    got = e.get("input")
    shown = "" if isinstance(got, dict) else f" (got {got!r})"
    return f"invalid config value {where}: {msg}{shown}"


def validate(data: dict[str, Any], refuse_inert: bool = True) -> RunConfig:
    """Validate a fully merged dict into a RunConfig (the algorithm section chosen by algo.name).
    ``refuse_inert``: refuse intrinsic keys set where they cannot act (``IntrinsicMethodConfig.inert``);
    a saved run's config is read without that check, so runs made before a refusal still load."""
    for key in data:
        if key not in SECTION_KEYS:
            raise ConfigError(
                f"unknown config key {key}{did_you_mean(str(key), SECTION_KEYS)}; "
                f"valid sections: {', '.join(SECTION_KEYS)}"
            )
    algo = dict(data.get("algo") or {})
    name = algo.get("name")
    if name is None:
        raise ConfigError("no algorithm given: pass ALGO on the command line or set algo.name in the config")
    if name not in ALGORITHMS:
        raise ConfigError(
            f"unknown algorithm {name!r}{did_you_mean(str(name), ALGORITHMS)}; available: {', '.join(ALGORITHMS)}"
        )
    algo_cls = ALGORITHMS[name].config_cls
    check_keys(algo, algo_cls, "algo")
    for section, model in SECTIONS.items():
        check_keys(data.get(section, {}), model, section)
    raw_im = data.get("intrinsic")
    if raw_im is not None and not isinstance(raw_im, dict):
        raise ConfigError("intrinsic must be a mapping such as {name: rnd}, or set --im NAME")
    im_cfg = parse_intrinsic(raw_im)
    refusal = im_cfg.inert(ALGORITHMS[name].on_policy) if refuse_inert else None
    if refusal is not None:
        raise ConfigError(refusal)
    if "value_heads" in algo_cls.model_fields:  # derived: a second head for a second reward stream
        two = ALGORITHMS[name].on_policy and im_cfg.name != "none" and not im_cfg.episodic
        algo["value_heads"] = 2 if two else 1
    try:
        algo_cfg = algo_cls.model_validate(algo)
    except ValidationError as e:
        raise ConfigError(_format_error(e, "algo")) from None
    rest = {k: v for k, v in data.items() if k not in ("algo", "intrinsic")}
    try:
        return RunConfig.model_validate({**rest, "algo": algo_cfg, "intrinsic": im_cfg})
    except ValidationError as e:
        raise ConfigError(_format_error(e, "")) from None


def _select_algo(data: dict[str, Any], algo: str | None) -> dict[str, Any]:
    """Fold a file's ``by_algo.<name>`` section (presets carry values per algorithm) into it."""
    data = dict(data)
    by_algo = data.pop("by_algo", None) or {}
    if not isinstance(by_algo, dict):
        raise ConfigError("by_algo must map algorithm names to config sections")
    name = algo or (data.get("algo") or {}).get("name")
    if name in by_algo:
        data = deep_merge(data, by_algo[name])
    return data


def _select_family(data: dict[str, Any], env_id: str) -> dict[str, Any]:
    """Fold a file's ``by_family.<family>`` section (values for one env family: a study's MiniGrid cells
    seeing the full grid, say, while its MinAtar cells keep theirs) into it, for ``env_id``'s family.
    Its ``env.imports`` is refused: the family of an id is known only once the imports registered it."""
    data = dict(data)
    by_family = data.pop("by_family", None) or {}
    if not isinstance(by_family, dict):
        raise ConfigError(f"by_family must map env families ({', '.join(FAMILIES)}) to config sections")
    for key, section in by_family.items():
        if key not in FAMILIES:
            raise ConfigError(
                f"unknown env family by_family.{key}{did_you_mean(str(key), FAMILIES)}; "
                f"families: {', '.join(FAMILIES)}"
            )
        if not isinstance(section, dict):
            raise ConfigError(f"by_family.{key} must be a config section such as {{env: {{...}}}}")
        if "imports" in (section.get("env") or {}):
            raise ConfigError(
                f"by_family.{key}.env.imports cannot be read before the env id is registered; "
                "set env.imports at the top of the file"
            )
    section = by_family.get(env_family(env_id))
    return deep_merge(data, section) if section else data


def _select_intrinsic(data: dict[str, Any], method: str) -> dict[str, Any]:
    """Fold a layer's ``by_intrinsic.<method>`` section into it (presets and built-in defaults carry
    values per IM method)."""
    data = dict(data)
    by_im = data.pop("by_intrinsic", None) or {}
    if not isinstance(by_im, dict):
        raise ConfigError("by_intrinsic must map intrinsic method names to config sections")
    if method in by_im:
        data = merge_layer(data, by_im[method])
    return data


def _im_name(layer: dict[str, Any]) -> str | None:
    im = layer.get("intrinsic")
    return str(im["name"]) if isinstance(im, dict) and "name" in im else None


ImDefaults = Callable[[str], dict[str, Any]]
"""A method's built-in values for the run at hand (the ``by_intrinsic`` sections of its default
layers), as an ``intrinsic`` mapping without ``name``."""


def merge_layer(
    base: dict[str, Any], over: dict[str, Any], im_defaults: ImDefaults | None = None
) -> dict[str, Any]:
    """``deep_merge``, except that a layer naming another intrinsic method than the earlier section
    names starts that method's section afresh: from its built-in values (``im_defaults``), then of
    the earlier section the values somebody set (such as ``coef``): it drops the old method's own
    keys and the keys still at the old method's defaults (schema and built-in), so a fully resolved
    config of one method (a saved config.yaml) never leaks its defaults into another. A section that
    names no method is somebody's own writing and is merged whole, so that a misspelt key or another
    method's key in it is refused by the schema, not dropped."""
    new, old = _im_name(over), _im_name(base)
    if (
        new is not None
        and old is not None
        and new != old
        and isinstance(base.get("intrinsic"), dict)
        and new in INTRINSIC
        and old in INTRINSIC
    ):
        new_fields, old_fields = INTRINSIC[new][0].model_fields, INTRINSIC[old][0].model_fields
        old_builtin = im_defaults(old) if im_defaults else {}
        kept = im_defaults(new) if im_defaults else {}
        for k, v in base["intrinsic"].items():
            if k == "name" or (k in old_fields and k not in new_fields):
                continue
            if k in old_builtin:
                if v == old_builtin[k]:
                    continue
            elif k in old_fields and v == old_fields[k].get_default(call_default_factory=True):
                continue
            kept[k] = v
        base = {**base, "intrinsic": kept}
    return deep_merge(base, over)


def _builtin_im_defaults(algo: str, env_id: str) -> ImDefaults:
    """``ImDefaults`` of the built-in default layers of (algo, env_id)."""

    def values(method: str) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for layer in builtin_defaults(algo, env_id):
            section = ((layer.get("by_intrinsic") or {}).get(method) or {}).get("intrinsic") or {}
            out = deep_merge(out, section)
        out.pop("name", None)
        return out

    return values


def _layers_imports(layers: list[Any]) -> list[str]:
    """``env.imports`` as the last layer that sets it has it (lists replace when layers merge)."""
    imports: Any = []
    for layer in layers:
        env = layer.get("env") if isinstance(layer, dict) else None
        if isinstance(env, dict) and "imports" in env:
            imports = env["imports"]
    if not isinstance(imports, list) or not all(isinstance(i, str) for i in imports):
        raise ConfigError(
            f"env.imports must be a list of 'module' or 'module:function' names, got {imports!r} "
            "(e.g. --set 'env.imports=[minatar.gym:register_envs]')"
        )
    return imports


def env_imports(
    config: str | Path | dict[str, Any] | RunConfig | None = None,
    overrides: list[str] | dict[str, Any] | None = None,
    algo: str | None = None,
) -> list[str]:
    """The ``env.imports`` that ``build_config(algo, ..., config, overrides)`` applies before it checks
    the env id (for callers that make an env by id alone, e.g. a study's probes of its cells' envs)."""
    if isinstance(config, RunConfig):
        file_data: dict[str, Any] = config.model_dump(mode="json")
    elif isinstance(config, dict):
        file_data = config
    else:
        file_data = read_config_source(config) if config is not None else {}
    layers = [overrides] if isinstance(overrides, dict) else [parse_override(o) for o in overrides or []]
    return _layers_imports([_select_algo(file_data, algo), *layers])


def build_config(
    algo: str | None = None,
    env_id: str | None = None,
    config: str | Path | dict[str, Any] | RunConfig | None = None,
    overrides: list[str] | dict[str, Any] | None = None,
    **flags: Any,
) -> RunConfig:
    """Resolve the full config. ``flags`` are the CLI's shorthands: total_steps, seed, num_envs, device,
    quiet, and intrinsic (a method name or an ``intrinsic`` mapping, applied before ``overrides``).
    A file's or built-in default's ``by_intrinsic.<method>`` folds in for the method the layers end
    up naming."""
    if isinstance(config, RunConfig):
        file_data: dict[str, Any] = config.model_dump(mode="json")
    elif isinstance(config, dict):
        file_data = copy.deepcopy(config)
    elif config is not None:
        file_data = read_config_source(config)
    else:
        file_data = {}
    file_data = _select_algo(file_data, algo)
    override_layers = (
        [overrides] if isinstance(overrides, dict) else [parse_override(o) for o in overrides or []]
    )
    im_flag = flags.get("intrinsic")
    im_layer: dict[str, Any] = {}
    if isinstance(im_flag, str):
        im_layer = {"intrinsic": {"name": im_flag}}
    elif isinstance(im_flag, dict):
        im_layer = {"intrinsic": copy.deepcopy(im_flag)}
    elif im_flag is not None:
        raise ConfigError(f"intrinsic must be a method name or a mapping, got {im_flag!r}")
    name = algo or (file_data.get("algo") or {}).get("name")
    env = env_id or (file_data.get("env") or {}).get("id")
    if name is None:
        raise ConfigError("no algorithm given: pass ALGO on the command line or set algo.name in the config")
    if env is None:
        raise ConfigError("no environment given: pass ENV_ID on the command line or set env.id in the config")
    # before the check: the imports (from the layers that can set them) register the id
    check_env_id(str(env), _layers_imports([file_data, im_layer, *override_layers]))
    file_data = _select_family(file_data, str(env))
    layers = [*builtin_defaults(str(name), str(env)), file_data, im_layer, *override_layers]
    method = "none"
    for layer in layers:
        method = _im_name(layer) or method
    file_data = _select_intrinsic(file_data, method)
    im_defaults = _builtin_im_defaults(str(name), str(env))
    merged: dict[str, Any] = {}
    for layer in builtin_defaults(str(name), str(env)):
        merged = merge_layer(merged, _select_intrinsic(layer, method))
    merged = merge_layer(merged, file_data, im_defaults)
    flag_data: dict[str, Any] = {"algo": {"name": name}, "env": {"id": env}}
    for key, section, field in (
        ("total_steps", "train", "total_steps"),
        ("seed", "train", "seed"),
        ("device", "train", "device"),
        ("num_envs", "env", "num_envs"),
    ):
        if flags.get(key) is not None:
            flag_data.setdefault(section, {})[field] = flags[key]
    if flags.get("quiet"):
        flag_data.setdefault("train", {})["progress"] = False
    merged = deep_merge(merged, flag_data)
    for layer in (im_layer, *override_layers):
        merged = merge_layer(merged, layer, im_defaults)
    cfg = validate(merged)
    resolve_wrappers(cfg.env.wrappers)  # an entry that does not import fails before any run folder
    # Deep Sea: one action mapping per run, drawn from the run's seed, for every env built from the
    # config (training, evaluation, warm-up, video); an explicit env.kwargs.mapping_seed wins
    kwargs = run_env_kwargs(bare_env_id(cfg.env.id), cfg.env.kwargs, cfg.train.seed)
    if kwargs != cfg.env.kwargs:
        cfg.env.kwargs = kwargs
    return cfg


def load_run_config(path: str | Path) -> RunConfig:
    """Read a run's saved config.yaml back into a RunConfig (keys since removed, which never acted,
    are dropped: ``intrinsic.REMOVED``)."""
    data = read_yaml(path)
    if isinstance(data.get("intrinsic"), dict):
        data["intrinsic"] = drop_removed(data["intrinsic"])
    return validate(data, refuse_inert=False)


def dump_config(cfg: RunConfig) -> str:
    return yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False)
