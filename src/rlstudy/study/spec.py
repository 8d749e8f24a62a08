"""Study files: a grid of runs (algorithm x env x intrinsic method x seed x any config key) stated once.

A study file is YAML validated as strictly as a run config (unknown keys fail with the nearest valid
name). ``expand`` turns it into cells, each with a stable id that is also its folder under the study
directory, ``ENV/ALGO-IM/sSEED`` (plus ``-key=value`` parts for extra axes), and the overrides that
build its run config. ``load_study`` resolves every cell's config and checks each algorithm against
its env's action space when the file is read, so an impossible grid fails before anything trains.

What the study itself decides for every cell (algorithm, env, intrinsic method, seed, budget, device,
evaluation protocol, checkpointing) is written in the study's own fields only: the config keys behind
them (``STUDY_OWNED``) are refused in ``set`` and as ``params`` axes, naming the field to use, so no
setting is overridden without a word. Names that match nothing are refused too, with the nearest
valid one: a ``budget.env`` or ``scores`` key or a reference's env outside ``grid.env``, an ``exclude``
rule that matches no cell. Two fields shape only the report: ``scores`` (the random and solved scores
an env's normalised score runs between, for the aggregate across envs) and ``report.x_axis`` (what
every curve is drawn against).

```yaml
name: smoke
config: thesis                    # a preset or a YAML file (relative to the study file), optional
set: ["log.tensorboard=false"]    # overrides for every cell
grid:
  algo: [ppo, dqn]
  env: [CartPole-v1, Pendulum-v1]
  intrinsic: [none]               # intrinsic.name of each cell
  seeds: 3                        # or a list [0, 1, 2]
  params: {algo.lr: [1e-3, 3e-4]} # any config key as an extra axis
budget: {steps: 100000, family: {atari: 1000000}, env: {CartPole-v1: 50000}}
eval: {every: 10000, episodes: 10, deterministic: true, epsilon: 0.05}
exclude: [{algo: dqn, env: Pendulum-v1}]
scores: {CartPole-v1: {random: 22, solved: 500}}   # normalised 0 and 1 (Atari: built-in human scores)
report: {x_axis: steps}           # or frames (steps x the env's frame skip), episodes
```
"""

from __future__ import annotations

import re
import typing
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, TypeVar

import gymnasium as gym
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from rlstudy.algos import ALGORITHMS
from rlstudy.envs.factory import check_env_id
from rlstudy.envs.families import FAMILIES, env_family
from rlstudy.errors import ConfigError, did_you_mean
from rlstudy.runconfig.load import build_config, env_imports, parse_override, presets, read_yaml

M = TypeVar("M", bound=BaseModel)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Grid(_Strict):
    algo: list[str] = Field(min_length=1)
    """Algorithms (``rlstudy list``)."""
    env: list[str] = Field(min_length=1)
    """Gymnasium env ids."""
    intrinsic: list[str] = Field(default_factory=lambda: ["none"], min_length=1)
    """Intrinsic-motivation method names; each cell sets ``intrinsic.name`` to one of them."""
    seeds: int | list[int] = 1
    """A count (seeds 0..n-1) or the list of seeds."""
    params: dict[str, list[Any]] = Field(default_factory=dict)
    """Extra axes: a dotted config key and its values, e.g. ``{algo.lr: [1e-3, 3e-4]}``."""

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v: int | list[int]) -> int | list[int]:
        if isinstance(v, int) and v < 1:
            raise ValueError("seeds must be a positive count or a list of seeds")
        if isinstance(v, list) and (not v or min(v) < 0 or len(set(v)) != len(v)):
            raise ValueError("seeds must be distinct non-negative integers")
        return v

    def seed_list(self) -> list[int]:
        return list(range(self.seeds)) if isinstance(self.seeds, int) else list(self.seeds)


class EnvBudget(_Strict):
    steps: int | None = Field(None, ge=1)
    """Environment steps (else the family's or ``budget.steps``)."""
    episodes: int | None = Field(None, ge=1)
    """Training episodes (else ``budget.episodes``)."""


class Budget(_Strict):
    steps: int = Field(100_000, ge=1)
    """Environment steps per cell (over all of its envs) unless a family or env entry says otherwise.
    With an episode budget: the most steps a cell may take, and the horizon its schedules anneal over."""
    episodes: int | None = Field(None, ge=1)
    """Training episodes per cell (every env's episodes count, as ``rlstudy train --episodes``): a
    cell ends at whichever of its step and episode budgets it reaches first. None: steps only."""
    family: dict[str, int] = Field(default_factory=dict)
    """Steps per env family: classic, atari, mujoco."""
    env: dict[str, int | EnvBudget] = Field(default_factory=dict)
    """Per env id (wins over the family): a number of steps, or ``{steps: N, episodes: M}``."""

    @field_validator("env", mode="before")
    @classmethod
    def _entries(cls, v: Any) -> Any:
        if not isinstance(v, dict):
            return v
        for key, entry in v.items():
            if isinstance(entry, dict):
                for k in entry:
                    if k not in EnvBudget.model_fields:
                        raise ValueError(
                            f"unknown key {k!r} in budget.env.{key}{did_you_mean(str(k), EnvBudget.model_fields)}"
                            "; valid: steps, episodes"
                        )
                    n = entry[k]
                    if n is not None and (not isinstance(n, int) or isinstance(n, bool) or n < 1):
                        raise ValueError(f"budget.env.{key}.{k} must be a positive integer, got {n!r}")
            elif not isinstance(entry, int) or isinstance(entry, bool):
                raise ValueError(
                    f"budget.env.{key} must be a number of steps or a mapping {{steps: N, episodes: M}}, "
                    f"got {entry!r}"
                )
        return v

    @field_validator("family", "env")
    @classmethod
    def _positive(cls, v: dict[str, Any]) -> dict[str, Any]:
        for key, steps in v.items():
            if isinstance(steps, int) and steps < 1:
                raise ValueError(f"the budget for {key} must be a positive number of steps, got {steps}")
        return v

    @field_validator("family")
    @classmethod
    def _families(cls, v: dict[str, int]) -> dict[str, int]:
        for key in v:
            if key not in FAMILIES:
                raise ValueError(f"unknown env family {key!r}{did_you_mean(key, FAMILIES)}")
        return v


class EvalProtocol(_Strict):
    every: int | None = Field(10_000, ge=1)
    """Periodic evaluation every this many env steps (scaled with the budget); null: none."""
    episodes: int = Field(10, ge=1)
    """Episodes per periodic evaluation and for the final evaluation of each cell."""
    deterministic: bool = True
    """Greedy/mean actions (true) or sampled ones, for every cell whatever its own default."""
    envs: int = Field(5, ge=1)
    """Parallel evaluation envs."""
    epsilon: float = Field(0.05, ge=0.0, le=1.0)
    """Sampled evaluation of epsilon-greedy learners (DQN) acts epsilon-greedily at this fixed rate,
    the same for every cell (``train.eval_epsilon``), not at each learner's training epsilon."""


class Reference(_Strict):
    env: str
    """Env id the score belongs to."""
    score: float
    """Published score (mean evaluation return)."""
    frames: int = Field(ge=1)
    """Training budget behind the score, in environment frames as the source counts them."""
    source: str
    """Where the score is published (paper, table)."""
    algo: str | None = None
    """Algorithm the score is for, if any."""


class ScoreRange(_Strict):
    """The two scores an env's normalised score runs between: (score - random) / (solved - random)."""

    random: float
    """Mean return of a uniformly random policy (normalised 0)."""
    solved: float
    """Mean return that counts as solving the env (normalised 1; for Atari, the human score)."""

    @model_validator(mode="after")
    def _apart(self) -> ScoreRange:
        if self.random == self.solved:
            raise ValueError(f"random and solved must differ (both {self.random:g})")
        return self


class ReportOptions(_Strict):
    x_axis: Literal["steps", "frames", "episodes"] = "steps"
    """What every curve of the report is drawn against: env steps, frames (steps x the frame skip of
    the cell's config, 4 for ALE v5 games by default, 1 elsewhere) or training episodes."""


class StudySpec(_Strict):
    name: str = Field(min_length=1)
    """Study name (the default output folder is ``studies/<name>``)."""
    description: str = ""
    """Free text shown at the top of the report."""
    config: str | None = None
    """Base config for every cell: a preset name (``thesis``, ``walkers``) or a YAML file."""
    set: list[str] = Field(default_factory=list)
    """``key=value`` overrides applied to every cell."""
    grid: Grid
    """The axes."""
    budget: Budget = Field(default_factory=lambda: Budget())
    """Environment steps per cell."""
    eval: EvalProtocol = Field(default_factory=lambda: EvalProtocol())
    """One evaluation protocol pinned for every cell."""
    checkpoints: int = Field(10, ge=1)
    """Checkpoints per cell over its budget (resume restarts from the newest)."""
    scale: float = Field(1.0, gt=0.0)
    """Multiplies every budget and the evaluation interval (a quick look at 0.01)."""
    device: str = "cpu"
    """Device of every cell: cpu, cuda or auto (cells comparable: cpu by default)."""
    exclude: list[dict[str, Any]] = Field(default_factory=list)
    """Cells to skip: each entry matches on any of algo, env, intrinsic, seed and the params keys."""
    references: list[Reference] = Field(default_factory=list)
    """Published scores drawn beside the study's own, labelled by budget."""
    scores: dict[str, ScoreRange] = Field(default_factory=dict)
    """Per env id of the grid, the random and solved scores of its normalised score, for the report's
    aggregate across envs. Built in (``study.stats.score_range``): Atari games' published random
    and human scores, CartPole-v1 and Pendulum-v1's stated conventions; an entry here wins."""
    report: ReportOptions = Field(default_factory=lambda: ReportOptions())
    """How the report draws: ``x_axis`` of every curve."""


@dataclass(frozen=True)
class Cell:
    """One run of the grid."""

    env: str
    algo: str
    intrinsic: str
    seed: int
    steps: int
    params: tuple[tuple[str, Any], ...] = ()
    overrides: tuple[str, ...] = field(default=(), compare=False)
    episodes: int | None = None
    """Training episodes (None: the budget is ``steps`` alone, else ``steps`` is its cap)."""

    @property
    def id(self) -> str:
        """Stable and readable; also the cell's folder under the study directory."""
        extra = "".join(f"-{_slug(k.split('.')[-1])}={_slug(str(v))}" for k, v in self.params)
        return f"{_slug(self.env)}/{self.algo}-{self.intrinsic}{extra}/s{self.seed}"

    @property
    def group(self) -> str:
        """The cell's id without its seed: seeds of one group are replicates."""
        return self.id.rsplit("/", 1)[0]

    @property
    def variant(self) -> str:
        """``ALGO-IM`` (plus params): the name of a grid point within an env."""
        return self.group.split("/", 1)[1]

    def as_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "env": self.env,
            "algo": self.algo,
            "intrinsic": self.intrinsic,
            "seed": self.seed,
            "steps": self.steps,
            "episodes": self.episodes,
            "params": dict(self.params),
            "overrides": list(self.overrides),
        }


def _slug(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.=+-]+", "-", s).strip("-")


@dataclass
class Study:
    spec: StudySpec
    cells: list[Cell]
    base: str | None
    """The base config as ``rlstudy.create`` takes it: a preset name or an absolute file path."""
    source: Path | None = None

    def find(self, cell_id: str) -> Cell:
        for c in self.cells:
            if c.id == cell_id:
                return c
        raise ConfigError(f"no cell {cell_id!r} in study {self.spec.name}{did_you_mean(cell_id, self.ids())}")

    def ids(self) -> list[str]:
        return [c.id for c in self.cells]


def _check_keys(data: Any, model: type[BaseModel], path: str) -> None:
    if not isinstance(data, dict):
        return
    for key, value in data.items():
        if key not in model.model_fields:
            where = f"{path}.{key}" if path else str(key)
            raise ConfigError(
                f"unknown study key {where}{did_you_mean(str(key), model.model_fields)}; "
                f"valid keys here: {', '.join(model.model_fields)}"
            )
        ann = model.model_fields[key].annotation
        where = f"{path}.{key}" if path else str(key)
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            _check_keys(value, ann, where)
        elif typing.get_origin(ann) is dict and isinstance(value, dict):  # {name: model}: each entry
            item = typing.get_args(ann)[1]
            if isinstance(item, type) and issubclass(item, BaseModel):
                for name, entry in value.items():
                    _check_keys(entry, item, f"{where}.{name}")


def parse_file(data: Any, model: type[M], where: str, what: str = "study") -> M:
    """Validate a file's mapping as ``model`` (unknown keys named with the nearest valid one); every
    failure is one ConfigError line naming the key. ``what`` names the kind of file in the messages."""
    if not isinstance(data, dict):
        raise ConfigError(
            f"{where}: a {what} file must be a mapping ({', '.join(list(model.model_fields)[:4])}, ...)"
        )
    try:
        _check_keys(data, model, "")
    except ConfigError as e:
        raise ConfigError(
            f"{where}: " + str(e).replace("unknown study key", f"unknown {what} key", 1)
        ) from None
    try:
        return model.model_validate(data)
    except ValidationError as e:
        err = e.errors()[0]
        loc = ".".join(str(p) for p in err["loc"])
        msg = err["msg"].removeprefix("Value error, ")
        got = err.get("input")
        shown = "" if isinstance(got, dict) or err["type"] == "missing" else f" (got {got!r})"
        raise ConfigError(f"{where}: invalid {what} value {loc}: {msg}{shown}") from None


def parse_spec(data: Any, where: str = "study") -> StudySpec:
    """Validate a study mapping; every failure is one ConfigError line naming the key."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: a study file must be a mapping (name, grid, budget, ...)")
    return parse_file(data, StudySpec, where)


def budget_for(b: Budget, env_id: str, scale: float) -> int:
    """Environment steps of a run on ``env_id`` under budget ``b`` (its cap when it also has an
    episode budget)."""
    entry = b.env.get(env_id)
    steps = entry.steps if isinstance(entry, EnvBudget) else entry
    if steps is None:
        steps = b.family.get(env_family(env_id), b.steps)
    return max(1, round(steps * scale))


def episodes_for(b: Budget, env_id: str, scale: float) -> int | None:
    """Training episodes of a run on ``env_id`` under budget ``b``, or None for a budget in steps only."""
    entry = b.env.get(env_id)
    episodes = entry.episodes if isinstance(entry, EnvBudget) and entry.episodes else b.episodes
    return None if episodes is None else max(1, round(episodes * scale))


def _matches(cell: Cell, rule: dict[str, Any]) -> bool:
    values = {"algo": cell.algo, "env": cell.env, "intrinsic": cell.intrinsic, "seed": cell.seed}
    values.update(dict(cell.params))
    return all(k in values and values[k] == v for k, v in rule.items())


def _check_exclude(spec: StudySpec) -> None:
    valid = ["algo", "env", "intrinsic", "seed", *spec.grid.params]
    for rule in spec.exclude:
        for key in rule:
            if key not in valid:
                raise ConfigError(
                    f"unknown exclude key {key!r}{did_you_mean(str(key), valid)}; valid: {', '.join(valid)}"
                )


def flow(value: Any) -> str:
    """``value`` as one line of YAML (flow style, no document end marker): how an override's value
    is written (``key=<flow>``), read back as the same value."""
    text = yaml.safe_dump(value, default_flow_style=True).strip()
    return text.removesuffix("\n...").strip()


ONLY_KEYS = ("algo", "env", "intrinsic", "seed")
"""The cell fields ``rlstudy study --only`` selects on."""


def select_cells(cells: list[Cell], only: list[str] | tuple[str, ...] | None) -> list[Cell]:
    """The cells matching every ``KEY=VALUE[,VALUE...]`` filter (KEY one of ``ONLY_KEYS``; a value
    is a grid value as the study file writes it). A filter no cell matches is refused in one line
    naming the values the grid has, so a misspelt filter never runs nothing quietly."""
    chosen = list(cells)
    for item in only or ():
        key, sep, values = item.partition("=")
        key = key.strip()
        if not sep or not values.strip():
            raise ConfigError(
                f"--only {item!r}: write KEY=VALUE[,VALUE...] with KEY one of {', '.join(ONLY_KEYS)}"
            )
        if key not in ONLY_KEYS:
            raise ConfigError(
                f"--only {item!r}: unknown key {key!r}{did_you_mean(key, ONLY_KEYS)}; use one of {', '.join(ONLY_KEYS)}"
            )
        wanted = {v.strip() for v in values.split(",") if v.strip()}
        present = sorted({str(getattr(c, key)) for c in cells}, key=lambda v: (len(v), v))
        for v in sorted(wanted - set(present)):
            raise ConfigError(
                f"--only {item!r}: the grid has no {key} {v!r}{did_you_mean(v, present)}; it has {', '.join(present)}"
            )
        chosen = [c for c in chosen if str(getattr(c, key)) in wanted]
    return chosen


STUDY_OWNED: dict[str, tuple[str | None, str]] = {
    "algo.name": ("grid.algo", "write `grid: {{algo: {many}}}`"),
    "env.id": ("grid.env", "write `grid: {{env: {many}}}`"),
    "intrinsic.name": ("grid.intrinsic", "write `grid: {{intrinsic: {many}}}`"),
    "train.seed": ("grid.seeds", "write `grid: {{seeds: {many}}}` (a count or the list of seeds)"),
    "train.total_steps": (
        "budget.steps",
        "write `budget: {{steps: {one}}}` (or per env id: `budget: {{env: {{ENV_ID: N}}}}`)",
    ),
    "train.total_episodes": (
        "budget.episodes",
        "write `budget: {{episodes: {one}}}` (or per env id: `budget: {{env: {{ENV_ID: {{episodes: N}}}}}}`)",
    ),
    "train.device": ("device", "write `device: {one}` at the top of the study file"),
    "train.eval_every": ("eval.every", "write `eval: {{every: {one}}}`"),
    "train.eval_episodes": ("eval.episodes", "write `eval: {{episodes: {one}}}`"),
    "train.eval_deterministic": ("eval.deterministic", "write `eval: {{deterministic: {one}}}`"),
    "train.eval_envs": ("eval.envs", "write `eval: {{envs: {one}}}`"),
    "train.eval_epsilon": ("eval.epsilon", "write `eval: {{epsilon: {one}}}`"),
    "checkpoint.every_steps": (
        "checkpoints",
        "write `checkpoints: N`, the number of checkpoints per cell over its budget",
    ),
    "checkpoint.keep": ("checkpoints", "write `checkpoints: N` (a study keeps max(3, N) of them)"),
    "train.progress": (None, "cells never show progress bars (the study shows one live line); remove it"),
    "train.stop_at_return": (None, "every cell trains to its whole budget; remove it"),
    "train.torch_threads": (None, "the runner divides the CPUs among its workers (`--workers`); remove it"),
}
"""The config keys a study decides for every cell: the cell's axes and budget (passed to
``rlstudy.create`` beside the overrides), ``pinned_overrides``, ``train.device`` and the runner's
``train.torch_threads``; each with the study field that sets it (None: no field, the study fixes it)
and how to write that instead. ``set`` and ``grid.params`` may not name them."""


def _dotted(key: str, value: Any) -> Iterator[tuple[str, Any]]:
    """``key`` and, through nested mappings, every dotted key below it, with its value."""
    yield key, value
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _dotted(f"{key}.{k}", v)


Owned = dict[str, tuple[str | None, str]]
"""Config keys a file decides in its own fields: key -> (the field, or None; how to write it)."""


def owned_error(
    where: str,
    key: str,
    values: list[Any],
    owned: Owned = STUDY_OWNED,
    what: tuple[str, str] = ("study", "cell"),
) -> ConfigError:
    """The one line refusing ``key`` in ``where``: the field of the file that sets it, and how to
    write it there. ``what``: the kind of file and what it runs (``("study", "cell")``)."""
    field_name, how = owned[key]
    one = flow(values[0]) if values else "..."
    text = how.format(one=one, many=flow(values))
    if field_name is None:
        return ConfigError(f"{where}: {key} is fixed by the {what[0]} for every {what[1]}; {text}")
    return ConfigError(f"{where}: {key} is the {what[0]}'s `{field_name}` field; {text}")


def check_owned(
    items: list[str],
    axes: dict[str, list[Any]],
    owned: Owned = STUDY_OWNED,
    axes_field: str = "grid.params",
    what: tuple[str, str] = ("study", "cell"),
) -> None:
    """Refuse the keys of ``owned`` in the overrides ``items`` and as keys of ``axes`` (a key and the
    values it takes), also inside a section written as a mapping (``train={seed: 1}``): the file's
    own fields would override them silently."""
    for item in items:
        try:
            parsed = parse_override(item)
        except ConfigError as e:
            raise ConfigError(f"set: {e}") from None
        for top, value in parsed.items():
            for key, v in _dotted(str(top), value):
                if key in owned:
                    raise owned_error("set", key, [v], owned, what)
    for raw, values in axes.items():
        top = ".".join(p for p in raw.strip().split(".") if p)
        hits: dict[str, list[Any]] = {top: []} if top in owned else {}
        for value in values:
            for key, v in _dotted(top, value):
                if key in owned:
                    hits.setdefault(key, []).append(v)
        if hits:
            key = next(iter(hits))
            raise owned_error(axes_field, key, hits[key], owned, what)


def _check_owned(spec: StudySpec) -> None:
    """Refuse the keys of ``STUDY_OWNED`` in ``set`` and ``grid.params``."""
    check_owned(spec.set, spec.grid.params)


def _check_names(spec: StudySpec) -> None:
    """Env ids named outside the grid (budget.env and scores keys, references) must be envs of the
    grid."""
    envs = spec.grid.env
    listed = ", ".join(envs)
    for field_name, keys in (("budget.env", spec.budget.env), ("scores", spec.scores)):
        for env in keys:
            if env not in envs:
                raise ConfigError(
                    f"{field_name}: {env!r} is not in grid.env{did_you_mean(env, envs)}; grid.env: {listed}"
                )
    for i, ref in enumerate(spec.references):
        if ref.env not in envs:
            raise ConfigError(
                f"references[{i}].env: {ref.env!r} is not in grid.env{did_you_mean(ref.env, envs)}; "
                f"grid.env: {listed}"
            )


def _unmatched(spec: StudySpec, rule: dict[str, Any]) -> ConfigError:
    """The error for an exclude rule that matches no cell, naming the value that is not in the grid."""
    axes: dict[str, tuple[str, list[Any]]] = {
        "algo": ("grid.algo", list(spec.grid.algo)),
        "env": ("grid.env", list(spec.grid.env)),
        "intrinsic": ("grid.intrinsic", list(spec.grid.intrinsic)),
        "seed": ("grid.seeds", spec.grid.seed_list()),
        **{k: (f"grid.params.{k}", list(v)) for k, v in spec.grid.params.items()},
    }
    shown = f"exclude rule {flow(rule)} matches no cell"
    for key, value in rule.items():
        where, axis = axes[str(key)]
        if value in axis:
            continue
        names = [str(a) for a in axis]
        hint = did_you_mean(str(value), names)
        if str(value) in names:  # the same text, another type: a quoted number, say
            hint = f" (the grid holds {axis[names.index(str(value))]!r}: write it without quotes)"
        return ConfigError(f"{shown}: {key} {value!r} is not in {where}{hint}; {where}: {', '.join(names)}")
    return ConfigError(f"{shown}; drop it")


def protocol_overrides(ev: EvalProtocol, scale: float, episodes: int | None = None) -> list[str]:
    """The episode budget and evaluation protocol of a run, whatever its own defaults (a base
    config's ``train.total_episodes`` included)."""
    every = "null" if ev.every is None else str(max(1, round(ev.every * scale)))
    return [
        f"train.total_episodes={'null' if episodes is None else episodes}",
        f"train.eval_every={every}",
        f"train.eval_episodes={ev.episodes}",
        f"train.eval_deterministic={str(ev.deterministic).lower()}",
        f"train.eval_envs={min(ev.envs, ev.episodes)}",
        f"train.eval_epsilon={ev.epsilon!r}",
    ]


RUN_PINS = ("train.progress=false", "train.stop_at_return=null")
"""What every run a study (or a search) trains gets: no progress bar, the whole budget."""


def pinned_overrides(spec: StudySpec, steps: int, scale: float, episodes: int | None = None) -> list[str]:
    """The episode budget, evaluation protocol and checkpointing every cell gets, whatever its own
    defaults (a base config's ``train.total_episodes`` included)."""
    return [
        *protocol_overrides(spec.eval, scale, episodes),
        f"checkpoint.every_steps={max(1, steps // spec.checkpoints)}",
        f"checkpoint.keep={max(3, spec.checkpoints)}",
        *RUN_PINS,
    ]


def expand(spec: StudySpec, scale: float | None = None) -> list[Cell]:
    """Every cell of the grid in a fixed order (env, algo, intrinsic, params, seed), less ``exclude``.
    Refuses what the study would drop or contradict without a word: keys of ``STUDY_OWNED`` in
    ``set`` or ``params``, env ids outside the grid, exclude rules that match no cell."""
    import itertools

    _check_exclude(spec)
    _check_owned(spec)
    _check_names(spec)
    factor = spec.scale if scale is None else scale
    keys = list(spec.grid.params)
    combos = list(itertools.product(*(spec.grid.params[k] for k in keys))) if keys else [()]
    cells = []
    used = [False] * len(spec.exclude)
    for env in spec.grid.env:
        steps = budget_for(spec.budget, env, factor)
        episodes = episodes_for(spec.budget, env, factor)
        for algo in spec.grid.algo:
            for im in spec.grid.intrinsic:
                for combo in combos:
                    params = tuple(zip(keys, combo, strict=True))
                    for seed in spec.grid.seed_list():
                        over = [
                            *spec.set,
                            *(f"{k}={flow(v)}" for k, v in params),
                            f"intrinsic.name={im}",
                            f"train.device={spec.device}",
                            *pinned_overrides(spec, steps, factor, episodes),
                        ]
                        cell = Cell(env, algo, im, seed, steps, params, tuple(over), episodes)
                        hit = [_matches(cell, rule) for rule in spec.exclude]
                        used = [u or h for u, h in zip(used, hit, strict=True)]
                        if not any(hit):
                            cells.append(cell)
    for rule, u in zip(spec.exclude, used, strict=True):
        if not u:
            raise _unmatched(spec, rule)
    ids = [c.id for c in cells]
    dup = next((i for i in ids if ids.count(i) > 1), None)
    if dup is not None:
        raise ConfigError(f"two cells share the folder {dup}; give the params axes distinct values")
    if not cells:
        raise ConfigError(f"study {spec.name}: exclude leaves no cell to run")
    return cells


def action_space(env_id: str, cache: dict[str, Any], imports: list[str] | None = None) -> Any:
    """The action space of one env id (made once, closed at once), after the cell's ``env.imports``."""
    if env_id not in cache:
        check_env_id(env_id, imports or [])
        env = gym.make(env_id)
        cache[env_id] = env.action_space
        env.close()
    return cache[env_id]


def check_cells(study: Study) -> None:
    """Resolve each cell's config (unknown keys, bad values, unknown env ids) and refuse algorithms
    whose action spaces do not include their env's, naming every such cell."""
    spaces: dict[str, Any] = {}
    bad = []
    for c in study.cells:
        if c.algo not in ALGORITHMS:
            raise ConfigError(
                f"unknown algorithm {c.algo!r} in grid.algo{did_you_mean(c.algo, ALGORITHMS)}; "
                f"available: {', '.join(ALGORITHMS)}"
            )
        space = action_space(c.env, spaces, env_imports(study.base, list(c.overrides), c.algo))
        allowed = ALGORITHMS[c.algo].action_spaces
        if not isinstance(space, allowed):
            bad.append((c, type(space).__name__, " or ".join(s.__name__ for s in allowed)))
    if bad:
        shown = "; ".join(
            f"{c.id} ({c.algo} takes {want} actions, {c.env} has {have})" for c, have, want in bad
        )
        raise ConfigError(
            f"study {study.spec.name}: {len(bad)} incompatible cell(s): {shown}; "
            "drop them from the grid or add them to exclude"
        )
    seen = set()
    for c in study.cells:
        key = (c.env, c.algo, c.intrinsic, repr(c.params))
        if key in seen:
            continue
        seen.add(key)
        try:
            build_config(c.algo, c.env, study.base, list(c.overrides), total_steps=c.steps, seed=c.seed)
        except ConfigError as e:
            raise ConfigError(f"cell {c.id}: {e}") from None


def resolve_base(config: str | None, folder: Path, where: str) -> str | None:
    """A file's ``config`` as ``rlstudy.create`` takes it: a YAML file relative to ``folder`` (made
    absolute) or a preset name; None for none."""
    if config is None:
        return None
    candidate = folder / config
    if candidate.is_file():
        return str(candidate)
    if config in presets():
        return config
    raise ConfigError(
        f"{where}: config {config!r} is neither a file nor a preset"
        f"{did_you_mean(config, presets())} (presets: {', '.join(presets())})"
    )


def load_study(source: str | Path | dict[str, Any], scale: float | None = None, check: bool = True) -> Study:
    """Read, validate and expand a study file (or mapping). ``check`` resolves every cell's config
    and its action space (imports the algorithms and makes each env once)."""
    if isinstance(source, dict):
        data, where, folder = source, "study", Path.cwd()
        path = None
    else:
        path = Path(source)
        if not path.is_file():
            raise ConfigError(f"study file not found: {path}")
        data, where, folder = read_yaml(path), str(path), path.resolve().parent
    spec = parse_spec(data, where)
    if scale is not None and scale <= 0:
        raise ConfigError(f"--scale must be positive, got {scale:g}")
    study = Study(spec, expand(spec, scale), resolve_base(spec.config, folder, where), path)
    if check:
        check_cells(study)
    return study
