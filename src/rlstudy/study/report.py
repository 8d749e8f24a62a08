"""A study's report: report.md with PNGs beside it, a self-contained report.html (figures embedded
as base64) and report.json (every number behind every table, as numbers), read only from the study
folder.

This module loads the cells, assembles the tables and writes the sentences from the numbers, and
renders Markdown, HTML and JSON; the statistics are in ``rlstudy.study.stats`` (seed-paired effects
and interactions with bootstrap intervals, rliable's IQM, mean and probability of improvement, ties,
Jensen-Shannon divergences and their noise floor) and the drawing in ``rlstudy.study.figures``.

Sections follow the questions a study asks:

1. reward process: what the learner was paid per training episode: the extrinsic return (the game's
   score), the intrinsic reward as paid (``intrinsic_paid``: weighted by the method's coef and
   divided by its normaliser's scale) and the intrinsic share of the reward paid, intrinsic /
   (|extrinsic| + |intrinsic|) with the extrinsic reward as paid (``extrinsic_paid``: sign-clipped on
   Atari); mean over seeds with a min-max band, and the share at the end of training per variant;
2. performance: final evaluation per (algorithm, IM) per env (mean and IQM over seeds), learning
   curves (IQM of the periodic evaluations), probability of improvement over ``none`` (table and
   rliable's figure), published reference scores; across envs, on normalised scores (Atari: human
   normalised; others: min-max to the random and solved scores of ``stats.CLASSIC_SCORES`` or the
   study's ``scores``), rliable's IQM, mean, median and optimality gap with stratified bootstrap
   intervals over runs x envs, and its performance profile;
3. behaviour: action shares over training (actions.csv; mean over seeds, min-max band), the final
   evaluations' action distributions (per variant, and per algorithm with a bar per IM method and
   the seeds' spread as error bars, as the thesis's figures 5.1-5.3), action entropy, the
   Jensen-Shannon divergence of each IM variant's actions from its no-IM twin (same env, algorithm,
   params and seed) beside the divergence between seeds of the twin itself (the noise floor), rooms
   visited (Montezuma's Revenge) and distinct states (small envs);
4. on- vs off-policy: the seed-paired effect of each IM method on each algorithm, and the interaction
   (effect on an on-policy learner minus effect on an off-policy one), per env and over envs;
then loss curves, cost (wall time, steps per second) and failed cells. Intervals are shown from
``stats.MIN_SEEDS_FOR_INTERVAL`` seeds; a sentence calls a difference positive or negative only when
its interval excludes zero, and says so when the data cannot tell. None is fixed in advance.

Every curve is drawn against the study's ``report.x_axis``: env steps (default), frames (steps x the
frame skip in each cell's config.yaml) or training episodes. Cells continued after their budget grew
(``grown_from`` in status.json) are named at the top: their schedules were re-planned over the new
total mid-run, which no fresh run at that budget does.
"""

from __future__ import annotations

import base64
import html
import json
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rlstudy.algos import ALGORITHMS
from rlstudy.envs.families import is_atari
from rlstudy.errors import RLStudyError
from rlstudy.io.logging import read_csv
from rlstudy.study import figures, stats
from rlstudy.study.runner import read_cells, read_status
from rlstudy.study.stats import Estimate

CURVE_REPS = 500

PerSeed = dict[int, float]


@dataclass
class CellData:
    info: dict[str, Any]
    status: dict[str, Any]
    final: dict[str, Any] | None
    episodes: list[dict[str, str]]
    evals: list[dict[str, str]]
    updates: list[dict[str, str]]
    actions: list[dict[str, str]] = field(default_factory=list)
    """actions.csv: per update, the count of each action taken since the previous one."""
    config: dict[str, Any] = field(default_factory=dict)
    """The cell's config.yaml as read ({} without one)."""

    @property
    def env(self) -> str:
        return str(self.info["env"])

    @property
    def variant(self) -> str:
        return str(self.info["id"]).split("/")[1]

    @property
    def seed(self) -> int:
        return int(self.info["seed"])

    @property
    def done(self) -> bool:
        return self.status.get("state") == "done" and self.final is not None


def load_cells(study_dir: Path) -> tuple[dict[str, Any], list[CellData]]:
    import yaml

    meta = read_cells(study_dir)
    cells = []
    for info in meta["cells"]:
        run_dir = study_dir / info["id"]
        status = read_status(run_dir)
        final = None
        if status.get("final_eval"):
            path = run_dir / status["final_eval"]["path"]
            if path.is_file():
                final = json.loads(path.read_text())
        cells.append(
            CellData(
                info,
                status,
                final,
                read_csv(run_dir / "episodes.csv"),
                read_csv(run_dir / "evals.csv"),
                read_csv(run_dir / "updates.csv"),
                read_csv(run_dir / "actions.csv"),
                _read_yaml(run_dir / "config.yaml", yaml),
            )
        )
    return meta, cells


def _read_yaml(path: Path, yaml: Any) -> dict[str, Any]:
    try:
        return dict(yaml.safe_load(path.read_text()) or {}) if path.is_file() else {}
    except (OSError, ValueError, yaml.YAMLError):
        return {}


# --- the x-axis of every curve -----------------------------------------------------------------
X_AXES = {
    "steps": "env steps",
    "frames": "frames (env steps x frame skip)",
    "episodes": "training episodes",
}


def frame_skip(c: CellData) -> int:
    """Frames per env step of a cell: ``env.atari.frame_skip`` of its config for Atari games (4, the
    config's default, when not written), 1 for every other env."""
    if not is_atari(c.env):
        return 1
    atari = (c.config.get("env") or {}).get("atari") or {}
    return int(atari.get("frame_skip", 4))


@dataclass(frozen=True)
class Axis:
    """The study's x-axis (``report.x_axis``): where a cell's global steps go on it."""

    kind: str = "steps"

    @property
    def label(self) -> str:
        return X_AXES[self.kind]

    def map(self, c: CellData) -> figures.XMap:
        """Global steps of cell ``c`` -> positions: the steps, steps x frame skip, or the number of
        training episodes the cell had finished by then (from its episodes.csv)."""
        if self.kind == "frames":
            k = frame_skip(c)
            return lambda steps: np.asarray(steps, dtype=float) * k
        if self.kind == "episodes":
            ends = np.sort(np.array([float(r["global_step"]) for r in c.episodes]))

            def episodes(steps: np.ndarray) -> np.ndarray:
                return np.searchsorted(ends, np.asarray(steps, dtype=float), side="right").astype(float)

            return episodes
        return lambda steps: np.asarray(steps, dtype=float)

    def top(self, group: list[CellData]) -> float:
        """The end of the axis for a group of cells: the largest budget (in frames: x frame skip),
        or the most training episodes any of them finished."""
        if self.kind == "episodes":
            return float(max((len(c.episodes) for c in group), default=1) or 1)
        if self.kind == "frames":
            return float(max(int(c.info["steps"]) * frame_skip(c) for c in group))
        return float(max(int(c.info["steps"]) for c in group))


# --- the study's numbers -----------------------------------------------------------------------
@dataclass(frozen=True)
class Variant:
    """A grid point within an env: ``ALGO-IM`` plus any params suffix (``-lr=0.001``)."""

    name: str
    algo: str
    im: str
    params: str
    param_values: tuple[tuple[str, Any], ...] = ()

    @property
    def twin(self) -> str:
        """The same algorithm and params without intrinsic motivation."""
        return f"{self.algo}-none{self.params}"

    @property
    def kind(self) -> str | None:
        if self.algo not in ALGORITHMS:
            return None
        return "on-policy" if ALGORITHMS[self.algo].on_policy else "off-policy"


def _variant_of(c: CellData) -> Variant:
    name = c.variant
    algo, im = str(c.info.get("algo", "")), str(c.info.get("intrinsic", ""))
    head = f"{algo}-{im}"
    if not algo or not name.startswith(head):  # cells.json without the fields: read the name
        algo, _, rest = name.partition("-")
        im = rest.partition("-")[0]
        head = f"{algo}-{im}"
    params = tuple(sorted((str(k), v) for k, v in (c.info.get("params") or {}).items()))
    return Variant(name, algo, im, name[len(head) :], params)


@dataclass
class StudyData:
    """Per (env, variant): the finished cells and their per-seed numbers."""

    envs: list[str]
    variants: dict[str, Variant]
    cells: dict[str, dict[str, list[CellData]]]
    final: dict[str, dict[str, PerSeed]]
    entropy: dict[str, dict[str, PerSeed]]
    shares: dict[str, dict[str, dict[int, np.ndarray]]]

    @classmethod
    def of(cls, envs: list[str], done: list[CellData]) -> StudyData:
        variants: dict[str, Variant] = {}
        cells: dict[str, dict[str, list[CellData]]] = {e: {} for e in envs}
        for c in done:  # the variants in the order the study lists them, seeds ascending
            variants.setdefault(c.variant, _variant_of(c))
            cells[c.env].setdefault(c.variant, [])
        for c in sorted(done, key=lambda c: c.seed):
            cells[c.env][c.variant].append(c)
        final = {e: {v: _per_seed(g, "mean_return") for v, g in by.items()} for e, by in cells.items()}
        entropy = {e: {v: _per_seed(g, "action_entropy") for v, g in by.items()} for e, by in cells.items()}
        shares: dict[str, dict[str, dict[int, np.ndarray]]] = {}
        for e, by in cells.items():
            shares[e] = {}
            for v, g in by.items():
                keys = sorted({k for c in g for k in (c.final or {}).get("action_counts") or {}}, key=int)
                per = {}
                for c in g:
                    s = stats.action_shares((c.final or {}).get("action_counts") or {}, keys)
                    if s is not None:
                        per[c.seed] = s
                if per:
                    shares[e][v] = per
        return cls(envs, variants, cells, final, entropy, shares)

    def twin_of(self, env: str, variant: str) -> str | None:
        """The no-IM twin of an IM variant, if the env has it."""
        v = self.variants[variant]
        if v.im == "none" or v.twin not in self.cells.get(env, {}):
            return None
        return v.twin


def _per_seed(group: list[CellData], key: str) -> PerSeed:
    out: PerSeed = {}
    for c in group:
        value = (c.final or {}).get(key)
        if value is not None:
            out[c.seed] = float(value)
    return out


@dataclass(frozen=True)
class Effect:
    """The seed-paired effect of an IM variant against its no-IM twin on one env."""

    env: str
    variant: Variant
    twin: str
    estimate: Estimate
    unpaired: tuple[int, ...]

    def row(self) -> dict[str, Any]:
        e = self.estimate
        return {
            "env": self.env,
            "algo": self.variant.algo,
            "im": self.variant.im,
            "params": dict(self.variant.param_values),
            "variant": self.variant.name,
            "baseline": self.twin,
            "kind": self.variant.kind,
            "seeds": e.n,
            "seed_ids": list(e.seeds),
            "unpaired_seeds": list(self.unpaired),
            "effect": e.value,
            "ci_low": e.low,
            "ci_high": e.high,
        }


@dataclass(frozen=True)
class Interaction:
    """(effect of IM on the on-policy learner) - (effect on the off-policy one), seed-paired."""

    env: str  # an env id, or "all": per seed the mean over envs
    on: Variant
    off: Variant
    estimate: Estimate
    normalised: bool = False
    """On an "all" row: each env's differences divided by its score range first (top - random), so
    envs of different scales weigh alike; False: raw returns averaged (an env had no range)."""

    def row(self) -> dict[str, Any]:
        e = self.estimate
        return {
            "env": self.env,
            "on": self.on.algo,
            "off": self.off.algo,
            "im": self.on.im,
            "params": dict(self.on.param_values),
            "seeds": e.n,
            "seed_ids": list(e.seeds),
            "effect": e.value,
            "ci_low": e.low,
            "ci_high": e.high,
            "normalised": self.normalised,
        }


def effects(data: StudyData) -> list[Effect]:
    """One per env x IM variant (algorithm, IM method, params) with a no-IM twin: final return."""
    out = []
    for env in data.envs:
        for name in data.cells[env]:
            twin = data.twin_of(env, name)
            if twin is None:
                continue
            x, y = data.final[env][name], data.final[env][twin]
            unpaired = tuple(sorted(set(x) ^ set(y)))
            out.append(Effect(env, data.variants[name], twin, stats.paired_effect(x, y), unpaired))
    return out


def interactions(
    data: StudyData, ranges: Mapping[str, stats.ScoreRange | None] | None = None
) -> list[Interaction]:
    """Per env, then over envs ("all"), one per (on-policy, off-policy) pair of algorithms run with the
    same IM method and params, each with its no-IM twin. On the "all" rows each env's per-seed
    differences are divided by its score range (``ranges``) when every env there has one: a
    difference of normalised scores, so a 0-to-1 task and a 0-to-40 game weigh alike."""
    per_env: dict[tuple[str, str], dict[str, dict[int, float]]] = {}
    pairs: dict[tuple[str, str], tuple[Variant, Variant]] = {}
    out = []
    for env in data.envs:
        with_twin = [data.variants[v] for v in data.cells[env] if data.twin_of(env, v) is not None]
        for on in (v for v in with_twin if v.kind == "on-policy"):
            for off in (v for v in with_twin if v.kind == "off-policy"):
                if (on.im, on.params) != (off.im, off.params):
                    continue
                f = data.final[env]
                diffs = stats.interaction_differences(f[on.name], f[on.twin], f[off.name], f[off.twin])
                out.append(Interaction(env, on, off, stats.seed_mean(diffs)))
                per_env.setdefault((on.name, off.name), {})[env] = diffs
                pairs[(on.name, off.name)] = (on, off)
    for key, by_env in per_env.items():
        on, off = pairs[key]
        spans = {env: r.top - r.random for env in by_env if (r := (ranges or {}).get(env)) is not None}
        if len(spans) == len(by_env) and all(x > 0 for x in spans.values()):
            scaled = {env: {k: d / spans[env] for k, d in diffs.items()} for env, diffs in by_env.items()}
            out.append(Interaction("all", on, off, stats.across_tasks(scaled), normalised=True))
        else:
            out.append(Interaction("all", on, off, stats.across_tasks(by_env)))
    return out


# --- the report as blocks, rendered to Markdown, HTML and JSON -----------------------------------
@dataclass(frozen=True)
class Num:
    """A number shown with ``digits`` decimals; in report.json the number itself."""

    value: float | int | None
    digits: int = 2


@dataclass(frozen=True)
class CI:
    """An interval cell: ``[low, high]``, or n/a with the seed count where there is none; in
    report.json two columns, ``<header> low`` and ``<header> high``."""

    estimate: Estimate
    digits: int = 2


def ci_text(e: Estimate, digits: int = 2) -> str:
    if e.low is None or e.high is None:
        return f"n/a ({stats.no_interval_reason(e.n)})"
    return f"[{e.low:.{digits}f}, {e.high:.{digits}f}]"


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, CI):
        return ci_text(v.estimate, v.digits)
    if isinstance(v, Num):
        v, digits = v.value, v.digits
        if v is None:
            return "-"
        return "nan" if isinstance(v, float) and math.isnan(v) else f"{v:.{digits}f}"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.2f}"
    return str(v)


def _number(v: Any) -> Any:
    """A JSON-ready value: numbers as numbers (nan and inf as null), containers recursively."""
    if isinstance(v, Num):
        v = v.value
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {str(k): _number(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_number(x) for x in v]
    return v


@dataclass
class Report:
    blocks: list[tuple[Any, ...]] = field(default_factory=list)
    tables: dict[str, dict[str, Any]] = field(default_factory=dict)
    figures: list[Path] = field(default_factory=list)

    def h(self, level: int, text: str) -> None:
        self.blocks.append(("h", level, text))

    def p(self, text: str) -> None:
        self.blocks.append(("p", text))

    def table(self, key: str, headers: list[str], rows: list[list[Any]]) -> None:
        """Rows of str, int, Num, CI or None. report.json gets the numbers under the same headers, each
        CI column split into ``<header> low`` and ``<header> high``."""
        is_ci = [any(isinstance(r[j], CI) for r in rows) for j in range(len(headers))]
        json_headers: list[str] = []
        for h, ci in zip(headers, is_ci, strict=True):
            json_headers += [f"{h.strip()} low", f"{h.strip()} high"] if ci else [h]
        json_rows = []
        for r in rows:
            out: list[Any] = []
            for v, ci in zip(r, is_ci, strict=True):
                if ci:
                    e = v.estimate if isinstance(v, CI) else Estimate(None)
                    out += [_number(e.low), _number(e.high)]
                else:
                    out.append(_number(v))
            json_rows.append(out)
        self.tables[key] = {"headers": json_headers, "rows": json_rows}
        self.blocks.append(("table", headers, [[_cell(v) for v in r] for r in rows]))

    def img(self, path: Path, caption: str) -> None:
        self.figures.append(path)
        self.blocks.append(("img", path, caption))

    def markdown(self) -> str:
        out = []
        for b in self.blocks:
            if b[0] == "h":
                out.append("#" * b[1] + " " + b[2])
            elif b[0] == "p":
                out.append(b[1])
            elif b[0] == "table":
                out.append("| " + " | ".join(b[1]) + " |")
                out.append("|" + "---|" * len(b[1]))
                out.extend("| " + " | ".join(r) + " |" for r in b[2])
            else:
                out.append(f"![{b[2]}]({b[1].name})\n\n*{b[2]}*")
            out.append("")
        return "\n".join(out)

    def html(self, title: str) -> str:
        body = []
        for b in self.blocks:
            if b[0] == "h":
                body.append(f"<h{b[1]}>{html.escape(b[2])}</h{b[1]}>")
            elif b[0] == "p":
                body.append(f"<p>{html.escape(b[1])}</p>")
            elif b[0] == "table":
                head = "".join(f"<th>{html.escape(h)}</th>" for h in b[1])
                rows = "".join(
                    "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in b[2]
                )
                body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
            else:
                data = base64.b64encode(b[1].read_bytes()).decode()
                body.append(
                    f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(b[2])}">'
                    f"<figcaption>{html.escape(b[2])}</figcaption></figure>"
                )
        style = (
            "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}"
            "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px;"
            "text-align:right}th{background:#eee}td:first-child{text-align:left}"
            "img{max-width:100%}figcaption{font-style:italic;color:#555}"
        )
        return (
            f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}'
            f"</title><style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
        )


# --- words -------------------------------------------------------------------------------------
def names(items: list[str]) -> str:
    """``a``, ``a and b``, ``a, b and c``."""
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def seeds_text(n: int) -> str:
    return f"{n} seed" if n == 1 else f"{n} seeds"


def _with_ci(e: Estimate, digits: int = 2, sign: bool = True, unit: str = "") -> str:
    """``+1.23 (95% CI [0.50, 2.00], 5 seeds)``, or ``+1.23 (2 seeds, no interval)``."""
    assert e.value is not None
    value = (f"{e.value:+.{digits}f}" if sign else f"{e.value:.{digits}f}") + (f" {unit}" if unit else "")
    if not e.has_interval:
        return f"{value} ({seeds_text(e.n)}, no interval)"
    return f"{value} (95% CI {ci_text(e, digits)}, {seeds_text(e.n)})"


def _value_ci(e: Estimate, digits: int = 2) -> str:
    """``1.23, 95% CI [0.50, 2.00]``, or just ``1.23`` without an interval."""
    assert e.value is not None
    return f"{e.value:.{digits}f}" + (f", 95% CI {ci_text(e, digits)}" if e.has_interval else "")


def cannot_tell(e: Estimate, what: str, ref: str = "zero") -> str:
    """The clause for an estimate whose interval does not settle ``what``."""
    if not e.has_interval:
        return (
            f"with {seeds_text(e.n)} there is no interval (it needs {stats.MIN_SEEDS_FOR_INTERVAL}), "
            f"so the data cannot tell {what}"
        )
    return f"the interval includes {ref}, so the data cannot tell {what}"


# --- the report --------------------------------------------------------------------------------
def write_report(study_dir: str | Path, out: str | Path | None = None) -> list[Path]:
    """Write report.md, report.html, report.json and the figures; returns their paths."""
    folder = Path(study_dir)
    if not (folder / "cells.json").is_file():
        raise RLStudyError(f"{folder} is not a study folder (no cells.json)")
    try:
        import rliable  # noqa: F401
    except ImportError:
        raise RLStudyError(
            "the report needs rliable: pip install -c constraints.txt -e '.[report]'"
        ) from None
    dest = Path(out) if out is not None else folder / "report"
    dest.mkdir(parents=True, exist_ok=True)
    meta, cells = load_cells(folder)
    spec = _read_spec(folder)
    rep = Report()
    name = meta.get("name", folder.name)
    rep.h(1, f"Study {name}")
    if spec.get("description"):
        rep.p(str(spec["description"]).strip())
    states: dict[str, int] = {}
    for c in cells:
        s = c.status.get("state", "pending") if not c.done else "done"
        states[s] = states.get(s, 0) + 1
    axis = Axis(str((spec.get("report") or {}).get("x_axis") or "steps"))
    if axis.kind not in X_AXES:
        raise RLStudyError(f"report.x_axis {axis.kind!r} in study.yaml: use one of {', '.join(X_AXES)}")
    rep.p(
        f"{len(cells)} cells ({', '.join(f'{v} {k}' for k, v in sorted(states.items()))}); scale "
        f"{spec.get('scale', 1)}; evaluation: {_protocol(spec)}. Curves are drawn against {axis.label}."
    )
    grown = _grown_sentence(cells)
    if grown:
        rep.p(grown)
    rep.p(_statistics_note())
    envs = list(dict.fromkeys(c.env for c in cells))
    done = [c for c in cells if c.done]
    data = StudyData.of(envs, done)
    colours = figures.variant_colours(data.variants)
    js = _js_scores(data)
    _reward_process(rep, dest, data, colours, axis)
    normalised = _performance(rep, dest, data, spec, colours, axis)
    actions = _behaviour(rep, dest, data, js, colours, axis)
    found = effects(data)
    stated = spec.get("scores") or {}
    inter = interactions(data, {env: stats.score_range(env, stated) for env in data.envs})
    _on_off_policy(rep, data, found, inter)
    _losses(rep, dest, data, colours, axis)
    _cost(rep, cells)
    _failed(rep, cells)
    md = dest / "report.md"
    md.write_text(rep.markdown())
    page = dest / "report.html"
    page.write_text(rep.html(f"Study {name}"))
    path = dest / "report.json"
    doc = {
        "study": name,
        "cells": {"total": len(cells), "states": states, "list": [_cell_json(c) for c in cells]},
        "x_axis": axis.kind,
        "statistics": {
            "confidence": stats.CONFIDENCE,
            "bootstrap_reps": stats.BOOTSTRAP_REPS,
            "bootstrap_seed": stats.BOOTSTRAP_SEED,
            "min_seeds_for_interval": stats.MIN_SEEDS_FOR_INTERVAL,
            "iqm_differs_from_mean_from_seeds": stats.IQM_MIN_SEEDS,
            "tie_rel_tol": stats.TIE_REL_TOL,
        },
        "tables": rep.tables,
        "scores": {
            "final_return": _scores_json(data.final),
            "action_entropy": _scores_json(data.entropy),
            "js_from_twin": _scores_json(js),
            "normalised": _scores_json(normalised),
        },
        "actions": actions,
        "effects": [e.row() for e in found],
        "interaction": [i.row() for i in inter],
    }
    path.write_text(json.dumps(_number(doc), indent=1, allow_nan=False))
    return [md, page, path, *rep.figures]


def _budget(entry: Any) -> dict[str, int | None]:
    """A budget as ``{steps, episodes}``: status.json's ``grown_from`` entries are such mappings, or
    plain step counts in folders written before episode budgets."""
    if isinstance(entry, dict):
        steps, episodes = entry.get("steps"), entry.get("episodes")
        return {
            "steps": None if steps is None else int(steps),
            "episodes": None if episodes is None else int(episodes),
        }
    return {"steps": int(entry), "episodes": None}


def _budget_text(b: dict[str, int | None]) -> str:
    parts = [f"{b['steps']:,d} steps"] if b["steps"] is not None else []
    parts += [f"{b['episodes']:,d} episodes"] if b["episodes"] is not None else []
    return " / ".join(parts) or "?"


def _grown(c: CellData) -> list[dict[str, int | None]]:
    """The budgets a cell was planned for before it grew, oldest first ([] for a cell that never grew)."""
    return [_budget(b) for b in c.status.get("grown_from") or []]


def _cell_json(c: CellData) -> dict[str, Any]:
    grown = _grown(c)
    return {
        "id": c.info["id"],
        "env": c.env,
        "variant": c.variant,
        "seed": c.seed,
        "state": c.status.get("state", "pending") if not c.done else "done",
        "steps": int(c.info["steps"]),
        "episodes": c.info.get("episodes"),
        "grown_from": grown or None,
    }


def _grown_sentence(cells: list[CellData]) -> str | None:
    """The cells continued from a checkpoint after their budget grew, or None."""
    grown = [c for c in cells if _grown(c)]
    if not grown:
        return None
    shown = []
    for c in grown:
        now = _budget({"steps": c.info["steps"], "episodes": c.info.get("episodes")})
        shown.append(f"{c.info['id']} ({' -> '.join(_budget_text(b) for b in [*_grown(c), now])})")
    one = len(grown) == 1
    return (
        f"{'One cell was' if one else f'{len(grown)} cells were'} continued from a checkpoint after "
        f"{'its' if one else 'their'} budget grew: {', '.join(shown)}. "
        f"{'Its' if one else 'Their'} schedules (learning rates, exploration, intrinsic coef) were "
        f"re-planned over the new total from where {'it' if one else 'each'} stood, so "
        f"{'its results are' if one else 'their results are'} not what a fresh run at that budget gives."
    )


def _scores_json(scores: dict[str, dict[str, PerSeed]]) -> dict[str, Any]:
    return {
        env: {v: {str(s): x for s, x in sorted(d.items())} for v, d in by.items() if d}
        for env, by in scores.items()
    }


def _statistics_note() -> str:
    n = stats.MIN_SEEDS_FOR_INTERVAL
    return (
        "How to read the statistics. A cell's score is its final evaluation's mean return; statistics "
        "are over seeds. The IQM (interquartile mean) drops the lowest and highest quarter of the seeds, "
        f"so it differs from the mean only from {stats.IQM_MIN_SEEDS} seeds (with fewer it is the mean). "
        "Mean, IQM and probability of improvement come with rliable's 95% stratified bootstrap "
        f"intervals; every interval needs at least {n} seeds and shows n/a below that (one or two runs "
        "give no 95% interval). An IM effect is paired by seed: the mean over the seeds both variants "
        "have of (score with IM - score of the same algorithm, params and seed without), with a 95% "
        f"percentile bootstrap interval of that mean ({stats.BOOTSTRAP_REPS} resamples, fixed seed); "
        "the on- vs off-policy interaction is, per seed, the effect on the on-policy learner minus the "
        "effect on the off-policy one, bootstrapped the same way. A sentence says one variant beats "
        "another, or that IM helps or hurts, only when the paired interval excludes zero, and says the "
        "data cannot tell otherwise. Values within a relative 1e-9 of each other are ties."
    )


def _read_spec(folder: Path) -> dict[str, Any]:
    import yaml

    path = folder / "study.yaml"
    return dict(yaml.safe_load(path.read_text()) or {}) if path.is_file() else {}


def _protocol(spec: dict[str, Any]) -> str:
    ev = spec.get("eval") or {}
    kind = "greedy" if ev.get("deterministic", True) else "sampled"
    return f"{ev.get('episodes', '?')} episodes of {kind} actions at the end of training, every cell alike"


def _reward_process(rep: Report, dest: Path, data: StudyData, colours: dict[str, str], axis: Axis) -> None:
    rep.h(2, "1. Reward process")
    rep.p(
        "What the learner was paid per training episode: the extrinsic return (the game's score), the "
        "intrinsic reward as paid (intrinsic_paid: the method's reward times its coef, divided by its "
        "normaliser's scale where it normalises; off-policy, as a batch sampled while the steps were "
        "collected would pay them) and the intrinsic share of all the reward paid, intrinsic / "
        "(|extrinsic| + |intrinsic|) per episode, with the extrinsic reward as paid (extrinsic_paid: "
        "sign-clipped on Atari, before any env reward normalisation). 0 is no intrinsic reward, 1 "
        "nothing but. The table holds the last bin of each curve (the end of training), mean and "
        "spread over seeds."
    )
    rows: list[list[Any]] = []
    for k, env in enumerate(data.envs):
        groups = data.cells[env]
        if not groups:
            continue
        extrinsic: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        paid: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        share: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        returns, shares, unpaid = [], [], []
        for variant, group in groups.items():
            top, maps = axis.top(group), [axis.map(c) for c in group]
            episodes = [c.episodes for c in group]
            extrinsic[variant] = figures.binned(episodes, "return", top, maps)
            last = figures.last_value(extrinsic[variant][1])
            if last is not None:
                returns.append(f"{variant} {last:.2f}")
            logged = [bool(c.episodes) and "intrinsic_paid" in c.episodes[0] for c in group]
            raw = any(c.episodes and "intrinsic_return" in c.episodes[0] for c in group)
            if data.variants[variant].im != "none" and raw and not any(logged):
                unpaid.append(variant)
            row: list[Any] = [env, variant, len(group), Num(last), None, None, None, None]
            if any(logged):
                runs = [c for c, ok in zip(group, logged, strict=True) if ok]
                rmaps = [m for m, ok in zip(maps, logged, strict=True) if ok]
                paid[variant] = figures.binned([c.episodes for c in runs], "intrinsic_paid", top, rmaps)
                xs, vals = [], []
                for c, m in zip(runs, rmaps, strict=True):
                    ext = "extrinsic_paid" if "extrinsic_paid" in c.episodes[0] else "return"
                    xs.append(m(figures.column(c.episodes, "global_step")))
                    vals.append(
                        stats.intrinsic_share(
                            figures.column(c.episodes, ext), figures.column(c.episodes, "intrinsic_paid")
                        )
                    )
                share[variant] = figures.bin_values(xs, vals, top)
                end_paid = figures.last_value(paid[variant][1])
                end_share = figures.last_bin(share[variant][1])
                row[4] = Num(end_paid, 3)
                if end_share is not None:
                    mean, low, high, n = end_share
                    row[5:8] = [Num(mean, 3), Num(low, 3), Num(high, 3)]
                    spread = f"seeds {100 * low:.1f}% to {100 * high:.1f}%" if n > 1 else "1 seed"
                    shares.append(f"{variant} {100 * mean:.1f}% ({spread})")
            rows.append(row)
        fig = figures.draw_reward_process(env, extrinsic, paid or None, share or None, colours, axis.label)
        path = figures.save(fig, dest / f"reward_signal_{k}.png")
        rep.img(
            path,
            f"{env}: per training episode, extrinsic return"
            + (", intrinsic reward paid and its share of the reward paid" if paid else "")
            + f", against {axis.label}; mean over seeds, band min to max",
        )
        if returns:
            rep.p(
                f"On {env}, the mean training return in the last bin with episodes: "
                + "; ".join(returns)
                + "."
            )
        if shares:
            rep.p(
                f"On {env}, the intrinsic share of the reward paid at the end of training (last bin, mean "
                "over seeds): " + "; ".join(shares) + "."
            )
        if unpaid:
            rep.p(
                f"On {env}, {names(unpaid)} logged no intrinsic_paid (runs from before it was logged): "
                "only their raw, unweighted intrinsic return is known, so they have no paid curve or share."
            )
    rep.table(
        "reward_process",
        [
            "env",
            "algo-IM",
            "seeds",
            "extrinsic return (end)",
            "intrinsic paid (end)",
            "intrinsic share (end)",
            "share min",
            "share max",
        ],
        rows,
    )


def _performance(
    rep: Report, dest: Path, data: StudyData, spec: dict[str, Any], colours: dict[str, str], axis: Axis
) -> dict[str, dict[str, PerSeed]]:
    """The performance section; returns the normalised final scores (env -> variant -> seed)."""
    rep.h(2, "2. Performance")
    rep.p("Final evaluation return per seed (the mean over the protocol's episodes), summarised over seeds.")
    iqms: dict[tuple[str, str], Estimate] = {}
    means: dict[tuple[str, str], Estimate] = {}
    rows: list[list[Any]] = []
    for env in data.envs:
        for variant, scores in data.final[env].items():
            mat = np.array([[v] for _, v in sorted(scores.items())])
            iqm, mean = stats.interval(mat, "iqm"), stats.interval(mat, "mean")
            iqms[(env, variant)], means[(env, variant)] = iqm, mean
            rows.append([env, variant, len(scores), Num(mean.value), CI(mean), Num(iqm.value), CI(iqm)])
    rep.table("performance", ["env", "algo-IM", "seeds", "mean", "mean 95% CI", "IQM", "IQM 95% CI"], rows)
    for env in data.envs:
        sentence = _ranking_sentence(env, data, {v: e for (e_, v), e in iqms.items() if e_ == env})
        if sentence:
            rep.p(sentence)
    _learning_curves(rep, dest, data, spec, colours, axis)
    _improvement(rep, dest, data, colours)
    normalised = _across_envs(rep, dest, data, spec, colours)
    refs = spec.get("references") or []
    if refs:
        rep.h(3, "Published reference scores")
        rep.table(
            "references",
            ["env", "algo", "score", "frames", "source", "this study (best mean)"],
            [
                [
                    r["env"],
                    r.get("algo") or "-",
                    Num(float(r["score"]), 1),
                    f"{int(r['frames']):,d}",
                    r["source"],
                    Num(_best_mean(means, r["env"], r.get("algo"))),
                ]
                for r in refs
            ],
        )
        rep.p(
            "Reference scores come from their sources' own budgets (frames as they count them), "
            "drawn beside this study's curves and labelled by budget; this study's budgets are in the cost table."
        )
    return normalised


RANGE_KINDS = {
    "human": "human normalised (Atari-57 random and human scores)",
    "solved": "min-max to random and solved (built-in convention)",
    "study": "min-max to random and solved (the study file's scores)",
}


def _across_envs(
    rep: Report, dest: Path, data: StudyData, spec: dict[str, Any], colours: dict[str, str]
) -> dict[str, dict[str, PerSeed]]:
    """rliable's aggregate view over the envs with a normalised score: IQM, mean, median and optimality
    gap over (runs x envs) per variant, and the performance profile. Returns the normalised scores."""
    stated = spec.get("scores") or {}
    ranges = {env: stats.score_range(env, stated) for env in data.envs}
    normalised: dict[str, dict[str, PerSeed]] = {}
    for env, r in ranges.items():
        if r is not None and any(data.final[env].values()):
            normalised[env] = {
                v: {s: r.normalise(x) for s, x in per.items()} for v, per in data.final[env].items() if per
            }
    rep.h(3, "Across envs: normalised scores")
    rows = [
        [env, Num(r.random, 1), Num(r.top, 1), RANGE_KINDS[r.kind]]
        for env, r in ranges.items()
        if r is not None
    ]
    if rows:
        rep.table("score_ranges", ["env", "random (0)", "top (1)", "normalisation"], rows)
    missing = [env for env, r in ranges.items() if r is None]
    if missing:
        rep.p(
            f"{names(missing)} {'has' if len(missing) == 1 else 'have'} no random and solved scores "
            "(write them under `scores:` in the study file), so no normalised score."
        )
    if len(normalised) < 2:
        rep.p(
            "Aggregates across envs need at least 2 envs with normalised scores; this study has "
            f"{len(normalised)}, so its envs are compared one by one above."
        )
        return normalised
    envs = list(normalised)
    agg_rows: list[list[Any]] = []
    profiles: dict[str, np.ndarray] = {}
    iqms: list[tuple[str, float]] = []
    partial = []
    for name in data.variants:
        if not all(name in normalised[env] for env in envs):
            if any(name in normalised[env] for env in envs):
                partial.append(name)
            continue
        seeds = sorted(set.intersection(*(set(normalised[env][name]) for env in envs)))
        if not seeds:
            partial.append(name)
            continue
        mat = np.array([[normalised[env][name][s] for env in envs] for s in seeds])  # (runs, envs)
        profiles[name] = mat
        agg = stats.aggregates(mat)
        if agg["iqm"].value is not None:
            iqms.append((name, agg["iqm"].value))
        row: list[Any] = [name, len(envs), len(seeds)]
        for key in stats.AGGREGATES:
            row += [Num(agg[key].value, 3), CI(agg[key], 3)]
        agg_rows.append(row)
    headers = ["algo-IM", "envs", "seeds"]
    for key in ("IQM", "mean", "median", "optimality gap"):
        headers += [key, f"{key} 95% CI"]
    rep.table("across_envs", headers, agg_rows)
    rep.p(
        f"Over {names(envs)}: each variant's normalised final scores as a (seeds x envs) matrix, for the "
        "seeds every env has. IQM: the mean of the middle half of all its scores; mean: of the per-env "
        "means; median: of the per-env means; optimality gap: the mean shortfall below 1 (lower is "
        "better). Intervals: rliable's 95% stratified bootstrap (seeds resampled within each env), "
        f"from {stats.MIN_SEEDS_FOR_INTERVAL} seeds. A difference between two variants is judged by the "
        "probability of improvement and the seed-paired effects of section 4, not by these intervals."
    )
    if len(iqms) > 1:
        groups = stats.rank(iqms)
        top, low = groups[0], groups[-1]
        if len(groups) == 1:
            rep.p(
                f"Across these envs, {names([v for v, _ in top])} tie with a normalised IQM of {top[0][1]:.3f}."
            )
        else:
            rep.p(
                f"Across these envs, the highest normalised IQM is {names([v for v, _ in top])}'s "
                f"({top[0][1]:.3f}) and the lowest {names([v for v, _ in low])}'s ({low[0][1]:.3f})"
                + (" (tied)" if len(top) > 1 or len(low) > 1 else "")
                + "; 1 is the human (Atari) or solved score, 0 random play."
            )
    if partial:
        rep.p(
            f"{names(partial)}: not on every one of these envs (or no seed common to them), so no aggregate."
        )
    if profiles:
        flat = np.concatenate([m.ravel() for m in profiles.values()])
        taus = np.linspace(min(0.0, float(flat.min())), max(1.0, float(flat.max())), 101)
        curves = {name: stats.performance_profile(mat, taus) for name, mat in profiles.items()}
        fig = figures.draw_performance_profile(taus, curves, colours, "normalised final score (tau)")
        path = figures.save(fig, dest / "performance_profile.png")
        banded = any(c[1] is not None for c in curves.values())
        rep.img(
            path,
            f"Performance profile over {len(envs)} envs: the share of a variant's runs (seeds x envs) whose "
            "normalised final score exceeds tau"
            + ("; bands: 95% stratified bootstrap" if banded else "")
            + f" (no band under {stats.MIN_SEEDS_FOR_INTERVAL} seeds)",
        )
    return normalised


def _ranking_sentence(env: str, data: StudyData, iqm: dict[str, Estimate]) -> str | None:
    """Which variant has the highest IQM on ``env`` (ties said as ties), and whether the seed-paired
    difference from the runner-up settles that it is better."""
    valued = [(v, e.value) for v, e in iqm.items() if e.value is not None]
    if len(valued) < 2:
        return None
    groups = stats.rank(valued)
    top = groups[0]
    if len(top) == len(valued):
        every = "tie" if len(top) == 2 else "all tie"
        return f"On {env}, {names([v for v, _ in top])} {every} with an IQM of {top[0][1]:.2f}."
    if len(top) > 1:
        return (
            f"On {env}, {names([v for v, _ in top])} tie for the highest IQM ({top[0][1]:.2f}), ahead of "
            f"{names([v for v, _ in groups[1]])} ({groups[1][0][1]:.2f})."
        )
    a, b = top[0][0], groups[1][0][0]
    runners = names([v for v, _ in groups[1]])
    tie_note = " (tied)" if len(groups[1]) > 1 else ""
    head = (
        f"On {env}, {a} has the highest IQM ({_value_ci(iqm[a])}), ahead of "
        f"{runners}{tie_note} ({_value_ci(iqm[b])})"
    )
    e = stats.paired_effect(data.final[env][a], data.final[env][b])
    if e.value is None:
        return head + f"; {a} and {b} share no seed, so the data cannot tell which is better."
    diff = f"; {a}'s final return minus {b}'s, paired by seed, is {_with_ci(e)}"
    side = e.side()
    if side == 1:
        return head + diff + f": the interval excludes zero, {a} is better."
    if side == -1:
        return (
            head + diff + ": below zero, so IQM and mean disagree and the data cannot tell which is better."
        )
    return head + diff + ": " + cannot_tell(e, "which is better") + "."


def _best_mean(means: dict[tuple[str, str], Estimate], env: str, algo: str | None) -> float | None:
    vals = [
        e.value
        for (en, v), e in means.items()
        if en == env and e.value is not None and (algo is None or v.startswith(f"{algo}-"))
    ]
    return max(vals) if vals else None


def _learning_curves(
    rep: Report, dest: Path, data: StudyData, spec: dict[str, Any], colours: dict[str, str], axis: Axis
) -> None:
    refs = spec.get("references") or []
    for k, env in enumerate(data.envs):
        curves: dict[str, figures.Curve] = {}
        for variant, group in data.cells[env].items():
            steps = [{int(r["global_step"]) for r in c.evals} for c in group]
            common = sorted(set.intersection(*steps)) if steps and all(steps) else []
            if not common:
                continue
            by_step = [{int(r["global_step"]): float(r["mean_return"]) for r in c.evals} for c in group]
            mat = np.array([[d[s] for s in common] for d in by_step])  # (seeds, points)
            point, low, high = stats.curve(mat, CURVE_REPS)
            at = np.mean([axis.map(c)(np.array(common, dtype=float)) for c in group], axis=0)
            curves[variant] = figures.Curve([float(x) for x in at], point, low, high)
        if not curves:
            continue
        marks = [
            figures.Reference(
                f"{r.get('algo') or ''} {str(r['source']).split(',')[0]} ({int(r['frames']):,d} frames)".strip(),
                float(r["score"]),
            )
            for r in refs
            if r["env"] == env
        ]
        xlabel = axis.label + (" (mean over seeds at each evaluation)" if axis.kind == "episodes" else "")
        fig, _ = figures.draw_learning_curves(env, curves, marks, colours, xlabel)
        path = figures.save(fig, dest / f"learning_curves_{k}.png")
        banded = [v for v, c in curves.items() if c.low is not None]
        rep.img(
            path,
            f"{env}: learning curves from the periodic evaluations against {axis.label} (IQM over seeds"
            + ("; bands: 95% CI" if banded else "")
            + f"; no band under {stats.MIN_SEEDS_FOR_INTERVAL} seeds); published references dashed, or "
            "as arrows at the edge when outside the study's range",
        )


def _improvement(rep: Report, dest: Path, data: StudyData, colours: dict[str, str]) -> None:
    """P(IM > none) per IM variant over the envs as tasks (seeds present in both, every env): a table,
    sentences and rliable's figure."""
    rows: list[list[Any]] = []
    sentences: list[str] = []
    drawn: dict[tuple[str, str], tuple[float, float | None, float | None]] = {}
    for name, v in data.variants.items():
        if v.im == "none":
            continue
        xs, ys = [], []
        for env in data.envs:
            twin = data.twin_of(env, name) if name in data.cells[env] else None
            if twin is None:
                continue
            x, y = data.final[env][name], data.final[env][twin]
            seeds = sorted(set(x) & set(y))
            xs.append([x[s] for s in seeds])
            ys.append([y[s] for s in seeds])
        n = min((len(x) for x in xs), default=0)
        if n == 0:
            continue
        p = stats.improvement(np.array([c[:n] for c in xs]).T, np.array([c[:n] for c in ys]).T)
        assert p.value is not None
        label = v.im + v.params
        rows.append([v.algo, label, len(xs), n, Num(p.value, 3), CI(p, 3)])
        drawn[(name, v.twin)] = (p.value, p.low, p.high)
        head = f"For {v.algo}, P({label} > none) = {p.value:.3f}"
        side = p.side(0.5)
        if side is None:
            sentences.append(
                head + f" over {len(xs)} env(s); " + cannot_tell(p, f"whether {label} helps or hurts") + "."
            )
        elif side == 0:
            sentences.append(
                head
                + f" (95% CI {ci_text(p, 3)}) over {len(xs)} env(s): "
                + cannot_tell(p, f"whether {label} helps or hurts", "0.5")
                + "."
            )
        else:
            sentences.append(
                head + f" (95% CI {ci_text(p, 3)}) over {len(xs)} env(s): the interval lies "
                f"{'above' if side == 1 else 'below'} 0.5."
            )
    rep.h(3, "Probability of improvement over no intrinsic motivation")
    if rows:
        rep.table("improvement", ["algo", "IM", "envs", "seeds", "P(IM > none)", "95% CI"], rows)
        rep.p(
            "P(X > Y) is the share of (X seed, Y seed) pairs, over all pairs, in which X scores higher (ties "
            "count one half), averaged over envs: 0.5 means neither tends to score higher."
        )
        for s in sentences:
            rep.p(s)
        fig = figures.draw_improvement(drawn, colours)
        path = figures.save(fig, dest / "improvement.png")
        banded = any(lo is not None for _, lo, _ in drawn.values())
        rep.img(
            path,
            "Probability of improvement of each IM variant over its no-IM twin, over the envs that have "
            "both: point estimate as a tick"
            + (", 95% stratified bootstrap interval as a bar" if banded else "")
            + f" (no interval under {stats.MIN_SEEDS_FOR_INTERVAL} seeds); 0.5 dashed",
        )
    else:
        rep.p(
            "The study has no intrinsic method beside none (or no finished pair), so there is nothing to compare."
        )


def _js_scores(data: StudyData) -> dict[str, dict[str, PerSeed]]:
    """Per env, IM variant and seed: the JS divergence of its actions from the same seed's no-IM twin."""
    out: dict[str, dict[str, PerSeed]] = {}
    for env in data.envs:
        out[env] = {}
        for name, per in data.shares[env].items():
            twin = data.twin_of(env, name)
            if twin is None or twin not in data.shares[env]:
                continue
            other = data.shares[env][twin]
            out[env][name] = {
                s: stats.js_divergence(per[s], other[s])
                for s in sorted(set(per) & set(other))
                if len(per[s]) == len(other[s])
            }
    return out


def _action_labels(group: list[CellData], n: int) -> list[str]:
    """Action names from the cells' final evaluations (their indices where none fits)."""
    for c in group:
        labels = (c.final or {}).get("action_names")
        if labels and len(labels) == n:
            return [str(x) for x in labels]
    return [str(i) for i in range(n)]


def _training_shares(c: CellData, xmap: figures.XMap, top: float) -> tuple[np.ndarray, np.ndarray] | None:
    """(bin centres, bins x actions): the share of each action among the training actions that fell
    in each bin of the x-axis (actions.csv's counts summed within the bin; nan where there are none)."""
    rows = c.actions
    if not rows:
        return None
    keys = sorted((k for k in rows[0] if k.startswith("action_")), key=lambda k: int(k.split("_")[1]))
    if not keys:
        return None
    counts = np.array([[float(r[k] or 0) for k in keys] for r in rows])
    centres, idx = figures.bin_index(xmap(figures.column(rows, "global_step")), top)
    out = np.full((figures.CURVE_BINS, len(keys)), np.nan)
    for b in range(figures.CURVE_BINS):
        total = counts[idx == b].sum(axis=0)
        if total.sum() > 0:
            out[b] = total / total.sum()
    return centres, out


def _spread(values: list[np.ndarray]) -> dict[str, Any]:
    """Mean, min and max over seeds (the first axis) of equal-shaped arrays, nan-aware."""
    mat = np.array(values, dtype=float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return {
            "mean": np.nanmean(mat, axis=0).tolist(),
            "min": np.nanmin(mat, axis=0).tolist(),
            "max": np.nanmax(mat, axis=0).tolist(),
        }


def _actions_over_training(
    rep: Report, dest: Path, k: int, env: str, data: StudyData, axis: Axis
) -> dict[str, Any]:
    """The figure of action shares over training for one env; returns its numbers per variant."""
    groups = data.cells[env]
    curves: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    labels: dict[str, list[str]] = {}
    out: dict[str, Any] = {}
    for variant, group in groups.items():
        top = axis.top(group)
        per = [(c, _training_shares(c, axis.map(c), top)) for c in group]
        found = [(c, r) for c, r in per if r is not None]
        widths = {r[1].shape[1] for _, r in found}
        if not found or len(widths) != 1:
            continue
        x = found[0][1][0]
        mat = np.stack([r[1] for _, r in found])  # (seeds, bins, actions)
        curves[variant] = (x, mat)
        labels[variant] = _action_labels(group, mat.shape[2])
        out[variant] = {
            "labels": labels[variant],
            "x": x.tolist(),
            "seeds": [c.seed for c, _ in found],
            **_spread(list(mat)),
        }
    if curves:
        fig = figures.draw_action_curves(env, curves, labels, axis.label)
        path = figures.save(fig, dest / f"action_curves_{k}.png")
        rep.img(
            path,
            f"{env}: share of each action among the training actions (actions.csv) against {axis.label}, "
            "one panel per variant; mean over seeds, band min to max",
        )
    return out


def _actions_by_algorithm(rep: Report, dest: Path, k: int, env: str, data: StudyData) -> dict[str, Any]:
    """The figure in the style of the thesis's 5.1-5.3 for one env: a panel per algorithm, a bar per
    IM method for each action's share in the final evaluations, the seeds' spread as error bars.
    Returns the numbers per variant."""
    shares = data.shares[env]
    if not shares:
        return {}
    sizes = [len(next(iter(per.values()))) for per in shares.values()]
    width = max(set(sizes), key=sizes.count)  # the env's action count (a variant with another is left out)
    panels: dict[str, dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
    out: dict[str, Any] = {}
    ims: list[str] = []
    labels: list[str] = []
    for variant, per in shares.items():
        values = [per[s] for s in sorted(per)]
        if len(values[0]) != width:
            continue
        v = data.variants[variant]
        im = v.im + v.params
        mat = np.array(values)
        panels.setdefault(v.algo, {})[im] = (mat.mean(axis=0), mat.min(axis=0), mat.max(axis=0))
        ims.append(im)
        labels = labels or _action_labels(data.cells[env][variant], width)
        out[variant] = {
            "algo": v.algo,
            "im": im,
            "labels": _action_labels(data.cells[env][variant], width),
            "per_seed": {str(s): per[s].tolist() for s in sorted(per)},
            "mean": mat.mean(axis=0).tolist(),
            "min": mat.min(axis=0).tolist(),
            "max": mat.max(axis=0).tolist(),
        }
    fig = figures.draw_action_bars(env, panels, labels, figures.variant_colours(ims))
    path = figures.save(fig, dest / f"actions_by_algo_{k}.png")
    rep.img(
        path,
        f"{env}: share of each action in the final evaluations, one panel per algorithm and a bar per IM "
        "method (mean over seeds; error bars from the lowest to the highest seed)",
    )
    return out


def _behaviour(
    rep: Report,
    dest: Path,
    data: StudyData,
    js_all: dict[str, dict[str, PerSeed]],
    colours: dict[str, str],
    axis: Axis,
) -> dict[str, Any]:
    """The behaviour section; returns the action shares behind its figures (``training`` and
    ``final``: env -> variant -> numbers)."""
    rep.h(2, "3. Behaviour")
    rows: list[list[Any]] = []
    sentences: list[str] = []
    actions: dict[str, Any] = {"training": {}, "final": {}}
    for k, env in enumerate(data.envs):
        groups = data.cells[env]
        actions["training"][env] = _actions_over_training(rep, dest, k, env, data, axis)
        bars = {}
        for variant, per in data.shares[env].items():
            values = np.mean(list(per.values()), axis=0)
            bars[variant] = (values, _action_labels(groups[variant], len(values)))
        if bars:
            fig = figures.draw_actions(env, bars, colours)
            path = figures.save(fig, dest / f"actions_{k}.png")
            rep.img(path, f"{env}: share of each action by name in the final evaluations")
        actions["final"][env] = _actions_by_algorithm(rep, dest, k, env, data)
        entropies: list[tuple[str, float]] = []
        for variant, group in groups.items():
            finals = [c.final for c in group if c.final]
            ent = list(data.entropy[env][variant].values())
            if ent:
                entropies.append((variant, float(np.mean(ent))))
            v = data.variants[variant]
            floor_of = v.twin if v.im != "none" else variant
            floor = stats.noise_floor(data.shares[env].get(floor_of, {})) if floor_of in groups else None
            js = js_all[env].get(variant)
            est = stats.seed_mean(js) if js else None
            distinct = [f["distinct_states"] for f in finals if f.get("distinct_states") is not None]
            rooms = [len(f["rooms_visited"]) for f in finals if f.get("rooms_visited") is not None]
            rows.append(
                [
                    env,
                    variant,
                    Num(float(np.mean(ent)) if ent else None, 3),
                    Num(est.value if est else None, 4),
                    CI(est, 4) if est else None,
                    Num(floor, 4),
                    Num(float(np.mean(distinct)) if distinct else None, 1),
                    Num(float(np.mean(rooms)) if rooms else None, 1),
                ]
            )
            if est is not None and est.value is not None:
                sentences.append(_js_sentence(env, variant, v.twin, est, floor))
        sentence = _entropy_sentence(env, entropies)
        if sentence:
            sentences.append(sentence)
    rep.table(
        "behaviour",
        [
            "env",
            "algo-IM",
            "action entropy (nats)",
            "JS divergence from no-IM twin",
            "JS 95% CI",
            "JS noise floor",
            "distinct states",
            "rooms visited",
        ],
        rows,
    )
    rep.p(
        "Entropy, distinct states and rooms are means over seeds of the final evaluations. The divergence "
        "pairs each seed with the same seed of the algorithm without intrinsic motivation (mean over the "
        "seeds both have, percentile bootstrap interval over seeds); the noise floor is the mean divergence "
        "between different seeds of that no-IM variant, what chance alone gives (on a no-IM row, between "
        "its own seeds)."
    )
    for s in sentences:
        rep.p(s)
    return actions


def _js_sentence(env: str, variant: str, twin: str, est: Estimate, floor: float | None) -> str:
    assert est.value is not None
    head = (
        f"On {env}, {variant}'s actions diverge from {twin}'s by {_with_ci(est, 4, sign=False, unit='nats')}"
    )
    if floor is None:
        return head + f"; {twin} has one seed, so there is no noise floor to compare with."
    head += f", against a noise floor of {floor:.4f} between seeds of {twin}"
    side = est.side(floor)
    if side == 1:
        return head + ": the interval lies above the floor, more than chance gives."
    if side == -1:
        return (
            head
            + f": the interval lies below the floor, closer to {twin} than its own seeds are to each other."
        )
    return head + ": " + cannot_tell(est, "it from chance", "the floor") + "."


def _entropy_sentence(env: str, entropies: list[tuple[str, float]]) -> str | None:
    if len(entropies) < 2:
        return None
    groups = stats.rank(entropies)
    if len(groups) == 1:
        every = names([v for v, _ in groups[0]])
        return f"On {env}, {every} spread their actions equally (entropy {groups[0][0][1]:.3f} nats)."
    hi, lo = groups[0], groups[-1]
    most = names([v for v, _ in hi]) + (
        " tie for spreading their actions most" if len(hi) > 1 else " spreads its actions most"
    )
    least = names([v for v, _ in lo]) + (" tie for least" if len(lo) > 1 else " least")
    return f"On {env}, {most} (entropy {hi[0][1]:.3f} nats) and {least} ({lo[0][1]:.3f})."


def _on_off_policy(rep: Report, data: StudyData, found: list[Effect], inter: list[Interaction]) -> None:
    rep.h(2, "4. On- vs off-policy")
    if not found:
        rep.p(
            "The study has no intrinsic method beside none, so there is no IM effect to compare between learners."
        )
        return
    with_params = any(e.variant.params for e in found)
    rows: list[list[Any]] = []
    sentences: list[str] = []
    for eff in found:
        env, v, twin = eff.env, eff.variant, eff.twin
        ent = stats.paired_effect(data.entropy[env][v.name], data.entropy[env][twin])
        row: list[Any] = [env, v.im, v.algo] + ([v.params.lstrip("-") or "-"] if with_params else [])
        row += [
            v.kind or "-",
            Num(eff.estimate.value),
            CI(eff.estimate),
            Num(ent.value, 3),
            CI(ent, 3) if ent.value is not None else None,
            eff.estimate.n,
        ]
        rows.append(row)
        group, other = data.cells[env][v.name], data.cells[env][twin]
        same = [
            c.final.get("returns") == t.final.get("returns")
            and c.final.get("action_counts") == t.final.get("action_counts")
            for c in group
            for t in other
            if c.seed == t.seed and c.final and t.final
        ]
        if same and all(same):
            sentences.append(
                f"On {env}, every {v.name} cell's final evaluation equals its {twin} twin's episode for "
                f"episode: here {v.im} made no measurable difference to {v.algo}."
            )
        sentences.append(_effect_sentence(eff))
    headers = ["env", "IM", "algo"] + (["params"] if with_params else [])
    headers += [
        "kind",
        "change in final return",
        "return 95% CI",
        "change in action entropy",
        "entropy 95% CI",
        "seeds",
    ]
    rep.table("on_off_policy", headers, rows)
    rep.p(
        "Each change is paired by seed: per seed, the score with the intrinsic method minus the score of "
        "the same algorithm, params and seed without it; the table shows the mean over the seeds both have "
        "(the seeds column) and its percentile bootstrap interval."
    )
    for s in sentences:
        rep.p(s)
    rep.h(3, "Interaction: does IM change on- and off-policy learners differently?")
    if not inter:
        rep.p(
            "No intrinsic method was run with both an on-policy and an off-policy learner (each with its "
            "no-IM twin), so there is no interaction to estimate."
        )
        return
    irows: list[list[Any]] = []
    for i in inter:
        label = i.env if i.env != "all" else f"all ({'normalised' if i.normalised else 'raw'})"
        irow: list[Any] = [label, i.on.im] + ([i.on.params.lstrip("-") or "-"] if with_params else [])
        irow += [i.on.algo, i.off.algo, i.estimate.n, Num(i.estimate.value), CI(i.estimate)]
        irows.append(irow)
    iheaders = ["env", "IM"] + (["params"] if with_params else [])
    iheaders += ["on-policy", "off-policy", "seeds", "interaction", "interaction 95% CI"]
    rep.table("interaction", iheaders, irows)
    rep.p(
        "The interaction is, per seed, (on-policy learner with IM - without) - (off-policy learner with IM - "
        "without), for the seeds all four cells have; the mean over seeds with its percentile bootstrap "
        "interval. On the all rows each seed's interaction is first averaged over the envs that have it "
        "(seeds that every env has), then bootstrapped over seeds; where every one of those envs has a "
        "score range (Across envs, section 2), each env's interaction is first divided by its range "
        "(top - random), so the all row is in normalised score and envs of different scales weigh alike "
        "(the row says normalised), else it averages raw returns (the row says raw)."
    )
    for i in inter:
        rep.p(_interaction_sentence(i))
    on_algos = sorted({i.on.algo for i in inter})
    off_algos = sorted({i.off.algo for i in inter})
    if len(on_algos) == 1 and len(off_algos) == 1:
        rep.p(
            f"With one algorithm of each kind ({on_algos[0]} on-policy, {off_algos[0]} off-policy), "
            f'"on- vs off-policy" is confounded with the algorithm: the interaction compares {on_algos[0]} '
            f"with {off_algos[0]} (their networks, hyperparameters and update rules as much as how they use "
            "data), and separating the kinds needs several learners of each."
        )
    elif len(on_algos) == 1 or len(off_algos) == 1:
        kind, algo = ("on-policy", on_algos[0]) if len(on_algos) == 1 else ("off-policy", off_algos[0])
        rep.p(
            f'With one {kind} algorithm ({algo}), "{kind}" in these rows means {algo}: that side of the '
            "comparison is confounded with the algorithm (its network, hyperparameters and update rule)."
        )


def _effect_sentence(eff: Effect) -> str:
    e, v = eff.estimate, eff.variant
    label = v.im + (f" ({v.params.lstrip('-')})" if v.params else "")
    left = (
        f" (seed(s) {', '.join(str(s) for s in eff.unpaired)} left out: one side lacks them)"
        if eff.unpaired
        else ""
    )
    if e.value is None:
        return f"On {eff.env}, {v.name} and {eff.twin} share no seed{left}, so there is no paired effect."
    head = f"On {eff.env}, {label} changes {v.algo}'s final return by {_with_ci(e)}{left}"
    side = e.side()
    if side == 1:
        return head + f": the interval excludes zero, {v.im} helps {v.algo} here."
    if side == -1:
        return head + f": the interval excludes zero, {v.im} hurts {v.algo} here."
    return head + ": " + cannot_tell(e, f"whether {v.im} helps or hurts {v.algo}") + "."


def _interaction_sentence(i: Interaction) -> str:
    e = i.estimate
    kind = "normalised scores" if i.normalised else "raw returns"
    where = f"Over all envs (per seed the mean over envs, in {kind})" if i.env == "all" else f"On {i.env}"
    if e.value is None:
        return f"{where}, {i.on.name}, {i.off.name} and their twins share no seed: no interaction."
    head = f"{where}, {i.on.im}'s effect on {i.on.algo} minus its effect on {i.off.algo} is {_with_ci(e)}"
    side = e.side()
    if side == 1:
        return (
            head + f": the interval excludes zero, {i.on.im} does more good (or less harm) to {i.on.algo} "
            f"(on-policy) than to {i.off.algo} (off-policy)."
        )
    if side == -1:
        return (
            head + f": the interval excludes zero, {i.on.im} does more good (or less harm) to {i.off.algo} "
            f"(off-policy) than to {i.on.algo} (on-policy)."
        )
    return head + ": " + cannot_tell(e, "whether the two learners respond differently") + "."


def _losses(rep: Report, dest: Path, data: StudyData, colours: dict[str, str], axis: Axis) -> None:
    skip = {"global_step", "update", "wall_time_s", "sps"}
    first = True
    for k, env in enumerate(data.envs):
        groups = data.cells[env]
        terms = sorted(
            {t for g in groups.values() for c in g if c.updates for t in c.updates[0] if t not in skip}
        )
        if not terms:
            continue
        if first:
            rep.h(2, "Loss curves")
            first = False
        series: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
        for term in terms:
            for variant, group in groups.items():
                if group[0].updates and term in group[0].updates[0]:
                    series.setdefault(term, {})[variant] = figures.binned(
                        [c.updates for c in group], term, axis.top(group), [axis.map(c) for c in group]
                    )
        fig = figures.draw_losses(env, terms, series, colours, axis.label)
        path = figures.save(fig, dest / f"losses_{k}.png", dpi=80)
        rep.img(
            path,
            f"{env}: named loss terms per update against {axis.label}, one colour per variant in every panel",
        )


def _cost(rep: Report, cells: list[CellData]) -> None:
    rep.h(2, "Cost")
    rows: list[list[Any]] = []
    walls = []
    for c in cells:
        wall = c.status.get("wall_s")
        steps = c.status.get("steps")
        sps = steps / wall if wall and steps else None
        if wall:
            walls.append(float(wall))
        rows.append(
            [
                c.info["id"],
                c.status.get("state", "pending"),
                steps,
                Num(wall, 1),
                Num(sps, 0),
                c.status.get("attempt"),
                _grown(c)[0]["steps"] if _grown(c) else None,
            ]
        )
    rep.table(
        "cost",
        ["cell", "state", "steps", "wall time (s)", "steps per second", "attempts", "first budget"],
        rows,
    )
    if walls:
        rep.p(f"The cells ran {sum(walls):.1f} s in all (wall time of their processes, over every attempt).")
    if any(c.status.get("grown_from") for c in cells):
        rep.p(
            "First budget: the steps a cell that was continued after its budget grew was first planned for."
        )


def _failed(rep: Report, cells: list[CellData]) -> None:
    failed = [c for c in cells if c.status.get("state") == "failed"]
    rep.h(2, "Failed cells")
    if not failed:
        rep.p("No cell failed.")
        return
    rep.table(
        "failed",
        ["cell", "attempts", "error"],
        [[c.info["id"], c.status.get("attempt"), c.status.get("error") or "-"] for c in failed],
    )
