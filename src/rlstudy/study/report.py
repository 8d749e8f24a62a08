"""A study's report: report.md with PNGs beside it, a self-contained report.html (figures embedded
as base64) and report.json (every number of every table), read only from the study folder.

Statistics go through rliable (Agarwal et al. 2021, "Deep RL at the edge of the statistical
precipice", https://arxiv.org/abs/2108.13264): interquartile mean (IQM) and mean of the final
evaluation over seeds with 95% stratified bootstrap intervals, and the probability of improvement of
each intrinsic method over ``none``. Sections follow the questions a study asks:

1. reward signal: extrinsic (and intrinsic) return per training episode, mean over seeds with a
   min-max band;
2. performance: final evaluation per (algorithm, IM) per env, learning curves (IQM of the periodic
   evaluations with 95% bands), probability of improvement, published reference scores;
3. behaviour: the final evaluations' action distributions, action entropy, the Jensen-Shannon
   divergence of each IM cell's actions from its no-IM twin (same env, algorithm and seed), rooms
   visited (Montezuma's Revenge) and distinct states (small envs);
4. on- vs off-policy: the change each IM method makes to each algorithm, side by side;
then loss curves, cost (wall time, steps per second) and failed cells. The sentences are written from
the numbers (which is higher, whether intervals overlap); none is fixed in advance.
"""

from __future__ import annotations

import base64
import html
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rlstudy.errors import RLStudyError
from rlstudy.io.logging import read_csv
from rlstudy.study.runner import read_cells, read_status

BOOTSTRAP_REPS = 2000
CURVE_REPS = 500
CURVE_BINS = 40


@dataclass
class CellData:
    info: dict[str, Any]
    status: dict[str, Any]
    final: dict[str, Any] | None
    episodes: list[dict[str, str]]
    evals: list[dict[str, str]]
    updates: list[dict[str, str]]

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
            )
        )
    return meta, cells


# --- statistics (rliable) ----------------------------------------------------------------------
def _rng() -> np.random.RandomState:
    return np.random.RandomState(0)


def _quiet(fn: Any) -> Any:
    """arch (behind rliable) warns that RandomState seeding is deprecated; rliable passes one."""
    import functools
    import warnings

    @functools.wraps(fn)
    def wrapped(*args: Any, **kwargs: Any) -> Any:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            return fn(*args, **kwargs)

    return wrapped


@_quiet
def interval(scores: np.ndarray, stat: str) -> tuple[float, float, float]:
    """(point, low, high): ``stat`` (mean or iqm) of a (runs, tasks) score matrix, 95% stratified
    bootstrap interval over runs."""
    from rliable import library as rly
    from rliable import metrics

    agg = metrics.aggregate_iqm if stat == "iqm" else metrics.aggregate_mean
    point, ci = rly.get_interval_estimates(
        {"x": scores}, lambda s: np.array([agg(s)]), reps=BOOTSTRAP_REPS, random_state=_rng()
    )
    return float(point["x"][0]), float(ci["x"][0, 0]), float(ci["x"][1, 0])


@_quiet
def improvement(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """P(X > Y) averaged over tasks (columns), with its 95% stratified bootstrap interval."""
    from rliable import library as rly
    from rliable import metrics

    point, ci = rly.get_interval_estimates(
        {"x,y": (x, y)},
        lambda a, b: np.array([metrics.probability_of_improvement(a, b)]),
        reps=BOOTSTRAP_REPS,
        random_state=_rng(),
    )
    return float(point["x,y"][0]), float(ci["x,y"][0, 0]), float(ci["x,y"][1, 0])


@_quiet
def difference(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """mean(X) - mean(Y) over runs, with a 95% bootstrap interval (runs of X and Y resampled apart)."""
    from rliable import library as rly

    point, ci = rly.get_interval_estimates(
        {"d": (x, y)},
        lambda a, b: np.array([a.mean() - b.mean()]),
        reps=BOOTSTRAP_REPS,
        random_state=_rng(),
    )
    return float(point["d"][0]), float(ci["d"][0, 0]), float(ci["d"][1, 0])


def action_shares(final: dict[str, Any]) -> np.ndarray | None:
    counts = final.get("action_counts") or {}
    if not counts:
        return None
    v = np.array([float(counts[k]) for k in sorted(counts, key=int)])
    return v / max(v.sum(), 1.0)


def js_divergence(p: np.ndarray, q: np.ndarray) -> float:
    """Jensen-Shannon divergence in nats (0 for equal distributions, at most log 2)."""
    m = 0.5 * (p + q)

    def kl(a: np.ndarray) -> float:
        mask = a > 0
        return float(np.sum(a[mask] * np.log(a[mask] / m[mask])))

    return 0.5 * kl(p) + 0.5 * kl(q)


def overlap(a: tuple[float, float, float], b: tuple[float, float, float]) -> bool:
    return a[1] <= b[2] and b[1] <= a[2]


# --- the report as blocks, rendered to Markdown and HTML -----------------------------------------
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
        self.tables[key] = {"headers": headers, "rows": rows}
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


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.2f}"
    if isinstance(v, tuple):  # (value, digits)
        return "-" if v[0] is None else f"{v[0]:.{v[1]}f}"
    return str(v)


def _ci(t: tuple[float, float, float], digits: int = 2) -> str:
    return f"[{t[1]:.{digits}f}, {t[2]:.{digits}f}]"


# --- figures -----------------------------------------------------------------------------------
def _binned(cells: list[CellData], column: str, rows_of: str, budget: int) -> tuple[np.ndarray, np.ndarray]:
    """(bin centres, matrix seeds x bins) of ``column`` averaged within each step bin (nan if empty)."""
    edges = np.linspace(0, budget, CURVE_BINS + 1)
    mat = np.full((len(cells), CURVE_BINS), np.nan)
    for i, c in enumerate(cells):
        rows = getattr(c, rows_of)
        if not rows or column not in rows[0]:
            continue
        steps = np.array([float(r["global_step"]) for r in rows])
        vals = np.array([float(r[column]) if r[column] not in ("", None) else np.nan for r in rows])
        idx = np.clip(np.digitize(steps, edges) - 1, 0, CURVE_BINS - 1)
        for b in range(CURVE_BINS):
            sel = vals[idx == b]
            if sel.size:
                mat[i, b] = np.nanmean(sel)
    return 0.5 * (edges[1:] + edges[:-1]), mat


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _band(ax: Any, x: np.ndarray, mat: np.ndarray, label: str, color: str | None = None) -> None:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(mat, axis=0)
        lo, hi = np.nanmin(mat, axis=0), np.nanmax(mat, axis=0)
    ok = ~np.isnan(mean)
    if not ok.any():
        return
    (line,) = ax.plot(x[ok], mean[ok], label=label, color=color)
    if mat.shape[0] > 1:
        ax.fill_between(x[ok], lo[ok], hi[ok], alpha=0.2, color=line.get_color())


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
    rep.p(
        f"{len(cells)} cells ({', '.join(f'{v} {k}' for k, v in sorted(states.items()))}); scale "
        f"{spec.get('scale', 1)}; evaluation: {_protocol(spec)}. Statistics over seeds: IQM and mean "
        "with 95% stratified bootstrap intervals (rliable)."
    )
    envs = list(dict.fromkeys(c.env for c in cells))
    done = [c for c in cells if c.done]
    _reward_signal(rep, dest, envs, done)
    perf = _performance(rep, dest, envs, done, spec)
    _behaviour(rep, dest, envs, done)
    _on_off_policy(rep, envs, done, perf)
    _losses(rep, dest, envs, done)
    _cost(rep, cells)
    _failed(rep, cells)
    md = dest / "report.md"
    md.write_text(rep.markdown())
    page = dest / "report.html"
    page.write_text(rep.html(f"Study {name}"))
    data = dest / "report.json"
    data.write_text(json.dumps(rep.tables, indent=1, default=_json_default))
    return [md, page, data, *rep.figures]


def _json_default(v: Any) -> Any:
    if isinstance(v, tuple):
        return v[0]
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(type(v))


def _read_spec(folder: Path) -> dict[str, Any]:
    import yaml

    path = folder / "study.yaml"
    return dict(yaml.safe_load(path.read_text()) or {}) if path.is_file() else {}


def _protocol(spec: dict[str, Any]) -> str:
    ev = spec.get("eval") or {}
    kind = "greedy" if ev.get("deterministic", True) else "sampled"
    return f"{ev.get('episodes', '?')} episodes of {kind} actions at the end of training, every cell alike"


def _groups(cells: list[CellData], env: str) -> dict[str, list[CellData]]:
    out: dict[str, list[CellData]] = {}
    for c in sorted((c for c in cells if c.env == env), key=lambda c: c.seed):
        out.setdefault(c.variant, []).append(c)
    return out


def _final_scores(group: list[CellData]) -> np.ndarray:
    return np.array([[float(c.final["mean_return"])] for c in group if c.final is not None])


def _reward_signal(rep: Report, dest: Path, envs: list[str], done: list[CellData]) -> None:
    rep.h(2, "1. Reward signal")
    plt = _plt()
    for k, env in enumerate(envs):
        groups = _groups(done, env)
        if not groups:
            continue
        intrinsic = any(g[0].episodes and "intrinsic_return" in g[0].episodes[0] for g in groups.values())
        fig, axes = plt.subplots(
            1, 2 if intrinsic else 1, figsize=(11 if intrinsic else 7, 3.6), squeeze=False
        )
        sentences = []
        for i, (variant, group) in enumerate(groups.items()):
            budget = int(group[0].info["steps"])
            x, mat = _binned(group, "return", "episodes", budget)
            _band(axes[0, 0], x, mat, variant, f"C{i % 10}")
            last = _last_value(mat)
            if last is not None:
                sentences.append(f"{variant} {last:.2f}")
            if intrinsic:
                xi, mi = _binned(group, "intrinsic_return", "episodes", budget)
                _band(axes[0, 1], xi, mi, variant, f"C{i % 10}")
        axes[0, 0].set(title=f"{env}: extrinsic return per training episode", xlabel="env steps")
        axes[0, 0].legend(fontsize=7)
        if intrinsic:
            axes[0, 1].set(title="intrinsic return per training episode", xlabel="env steps")
            axes[0, 1].legend(fontsize=7)
        fig.tight_layout()
        path = dest / f"reward_signal_{k}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        rep.img(path, f"{env}: training episode returns, mean over seeds, band min to max")
        if sentences:
            rep.p(
                f"On {env}, the mean training return in the last step bin with episodes: "
                + "; ".join(sentences)
                + "."
            )


def _last_value(mat: np.ndarray) -> float | None:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(mat, axis=0)
    ok = np.flatnonzero(~np.isnan(mean))
    return float(mean[ok[-1]]) if ok.size else None


def _performance(
    rep: Report, dest: Path, envs: list[str], done: list[CellData], spec: dict[str, Any]
) -> dict[tuple[str, str], dict[str, Any]]:
    rep.h(2, "2. Performance")
    rep.p("Final evaluation return per seed (the mean over the protocol's episodes), summarised over seeds.")
    perf: dict[tuple[str, str], dict[str, Any]] = {}
    rows: list[list[Any]] = []
    for env in envs:
        for variant, group in _groups(done, env).items():
            scores = _final_scores(group)
            iqm, mean = interval(scores, "iqm"), interval(scores, "mean")
            perf[(env, variant)] = {"scores": scores, "iqm": iqm, "mean": mean, "group": group}
            rows.append([env, variant, len(scores), (mean[0], 2), _ci(mean), (iqm[0], 2), _ci(iqm)])
    rep.table("performance", ["env", "algo-IM", "seeds", "mean", "mean 95% CI", "IQM", "IQM 95% CI"], rows)
    for env in envs:
        ranked = sorted(((v, d) for (e, v), d in perf.items() if e == env), key=lambda t: -t[1]["iqm"][0])
        if len(ranked) >= 2:
            (a, da), (b, db) = ranked[0], ranked[1]
            rep.p(
                f"On {env}, {a} has the highest IQM ({da['iqm'][0]:.2f}, 95% CI {_ci(da['iqm'])}), "
                f"ahead of {b} ({db['iqm'][0]:.2f}, {_ci(db['iqm'])}); "
                + (
                    "with one seed there is no interval to compare."
                    if min(len(da["scores"]), len(db["scores"])) < 2
                    else "their intervals "
                    + ("overlap." if overlap(da["iqm"], db["iqm"]) else "do not overlap.")
                )
            )
    _learning_curves(rep, dest, envs, done, spec)
    _improvement(rep, envs, done)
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
                    (float(r["score"]), 1),
                    f"{int(r['frames']):,d}",
                    r["source"],
                    _best_mean(perf, r["env"], r.get("algo")),
                ]
                for r in refs
            ],
        )
        rep.p(
            "Reference scores come from their sources' own budgets (frames as they count them), "
            "drawn beside this study's curves and labelled by budget; this study's budgets are in the cost table."
        )
    return perf


def _best_mean(perf: dict[tuple[str, str], dict[str, Any]], env: str, algo: str | None) -> Any:
    vals = [
        d["mean"][0] for (e, v), d in perf.items() if e == env and (algo is None or v.startswith(f"{algo}-"))
    ]
    return (max(vals), 2) if vals else None


@_quiet
def _learning_curves(
    rep: Report, dest: Path, envs: list[str], done: list[CellData], spec: dict[str, Any]
) -> None:
    from rliable import library as rly
    from rliable import metrics

    plt = _plt()
    refs = spec.get("references") or []
    for k, env in enumerate(envs):
        groups = _groups(done, env)
        if not groups:
            continue
        fig, ax = plt.subplots(figsize=(7, 3.8))
        drawn = False
        for variant, group in groups.items():
            steps = [{int(r["global_step"]) for r in c.evals} for c in group]
            common = sorted(set.intersection(*steps)) if steps and all(steps) else []
            if not common:
                continue
            by_step = [{int(r["global_step"]): float(r["mean_return"]) for r in c.evals} for c in group]
            mat = np.array([[[d[s] for s in common]] for d in by_step])  # (seeds, 1 task, points)
            point, ci = rly.get_interval_estimates(
                {"v": mat},
                lambda m: np.array([metrics.aggregate_iqm(m[..., j]) for j in range(m.shape[-1])]),
                reps=CURVE_REPS,
                random_state=_rng(),
            )
            (line,) = ax.plot(common, point["v"], marker="o", ms=3, label=variant)
            ax.fill_between(common, ci["v"][0], ci["v"][1], alpha=0.2, color=line.get_color())
            drawn = True
        for r in refs:
            if r["env"] == env:
                label = f"{r.get('algo') or ''} {r['source'].split(',')[0]} ({int(r['frames']):,d} frames)"
                ax.axhline(float(r["score"]), ls="--", lw=1, color="grey")
                ax.annotate(label, (0, float(r["score"])), fontsize=6, color="grey", va="bottom")
        if not drawn:
            plt.close(fig)
            continue
        ax.set(
            title=f"{env}: periodic evaluation (IQM over seeds, 95% CI)", xlabel="env steps", ylabel="return"
        )
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = dest / f"learning_curves_{k}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        rep.img(path, f"{env}: learning curves from the periodic evaluations; dashed: published references")


def _split(variant: str) -> tuple[str, str]:
    algo, _, im = variant.partition("-")
    return algo, im


def _improvement(rep: Report, envs: list[str], done: list[CellData]) -> None:
    """P(IM > none) per algorithm over the envs as tasks (seeds present in both, every env)."""
    rows: list[list[Any]] = []
    sentences: list[str] = []
    variants = sorted({c.variant for c in done})
    for variant in variants:
        algo, im = _split(variant)
        if im.split("-")[0] == "none":
            continue
        twin = "none" + im[len(im.split("-")[0]) :]
        base = f"{algo}-{twin}"
        xs, ys = [], []
        for env in envs:
            g = _groups(done, env)
            if variant in g and base in g:
                seeds = sorted({c.seed for c in g[variant]} & {c.seed for c in g[base]})
                xs.append([_score(g[variant], s) for s in seeds])
                ys.append([_score(g[base], s) for s in seeds])
        n = min((len(x) for x in xs), default=0)
        if not xs or n == 0:
            continue
        x = np.array([col[:n] for col in xs]).T
        y = np.array([col[:n] for col in ys]).T
        p = improvement(x, y)
        rows.append([algo, im, len(xs), n, (p[0], 3), _ci(p, 3)])
        side = "above" if p[1] > 0.5 else "below" if p[2] < 0.5 else "around"
        head = f"For {algo}, P({im} > none) = {p[0]:.3f} (95% CI {_ci(p, 3)}) over {len(xs)} env(s)"
        if n < 2:
            sentences.append(head + "; with one seed there is no interval to compare.")
            continue
        sentences.append(
            head
            + ": the interval "
            + (
                "lies above 0.5."
                if side == "above"
                else "lies below 0.5."
                if side == "below"
                else "includes 0.5."
            )
        )
    rep.h(3, "Probability of improvement over no intrinsic motivation")
    if rows:
        rep.table("improvement", ["algo", "IM", "envs", "seeds", "P(IM > none)", "95% CI"], rows)
        for s in sentences:
            rep.p(s)
    else:
        rep.p(
            "The study has no intrinsic method beside none (or no finished pair), so there is nothing to compare."
        )


def _score(group: list[CellData], seed: int) -> float:
    c = next(c for c in group if c.seed == seed)
    assert c.final is not None
    return float(c.final["mean_return"])


def _behaviour(rep: Report, dest: Path, envs: list[str], done: list[CellData]) -> None:
    rep.h(2, "3. Behaviour")
    plt = _plt()
    rows: list[list[Any]] = []
    for k, env in enumerate(envs):
        groups = _groups(done, env)
        discrete = {v: g for v, g in groups.items() if g[0].final and g[0].final.get("action_counts")}
        if discrete:
            n = len(discrete)
            fig, axes = plt.subplots(1, n, figsize=(max(4.0, 2.6 * n), 3.2), squeeze=False, sharey=True)
            for j, (variant, group) in enumerate(discrete.items()):
                per_seed = [action_shares(c.final) for c in group if c.final]
                shares = np.mean([a for a in per_seed if a is not None], axis=0)
                names = group[0].final.get("action_names") if group[0].final else None
                labels = (
                    names if names and len(names) == len(shares) else [str(i) for i in range(len(shares))]
                )
                axes[0, j].bar(range(len(shares)), shares)
                axes[0, j].set_xticks(range(len(shares)), labels, rotation=60, fontsize=6)
                axes[0, j].set_title(variant, fontsize=8)
            axes[0, 0].set_ylabel("share of actions")
            fig.suptitle(f"{env}: final-evaluation action distributions (mean over seeds)", fontsize=9)
            fig.tight_layout()
            path = dest / f"actions_{k}.png"
            fig.savefig(path, dpi=90)
            plt.close(fig)
            rep.img(path, f"{env}: share of each action by name in the final evaluations")
        for variant, group in groups.items():
            finals = [c.final for c in group if c.final]
            ent = [f["action_entropy"] for f in finals if f.get("action_entropy") is not None]
            algo, im = _split(variant)
            js = None
            twin = f"{algo}-none" + im[len(im.split("-")[0]) :]
            if im.split("-")[0] != "none" and twin in groups:
                pairs = []
                for c in group:
                    t = next((t for t in groups[twin] if t.seed == c.seed), None)
                    if t is not None and c.final and t.final:
                        p, q = action_shares(c.final), action_shares(t.final)
                        if p is not None and q is not None:
                            pairs.append(js_divergence(p, q))
                js = float(np.mean(pairs)) if pairs else None
            distinct = [f["distinct_states"] for f in finals if f.get("distinct_states") is not None]
            rooms = [len(f["rooms_visited"]) for f in finals if f.get("rooms_visited") is not None]
            rows.append(
                [
                    env,
                    variant,
                    (float(np.mean(ent)) if ent else None, 3),
                    (js, 4),
                    (float(np.mean(distinct)) if distinct else None, 1),
                    (float(np.mean(rooms)) if rooms else None, 1),
                ]
            )
    rep.table(
        "behaviour",
        [
            "env",
            "algo-IM",
            "action entropy (nats)",
            "JS divergence from no-IM twin",
            "distinct states",
            "rooms visited",
        ],
        rows,
    )
    rep.p(
        "Entropy, distinct states and rooms are means over seeds of the final evaluations; the divergence "
        "pairs each seed with the same seed of the algorithm without intrinsic motivation."
    )
    for env in envs:
        env_rows = [r for r in rows if r[0] == env and r[2][0] is not None]
        if len(env_rows) >= 2:
            hi = max(env_rows, key=lambda r: r[2][0])
            lo = min(env_rows, key=lambda r: r[2][0])
            rep.p(
                f"On {env}, {hi[1]} spreads its actions most (entropy {hi[2][0]:.3f} nats) and {lo[1]} least "
                f"({lo[2][0]:.3f})."
            )


def _on_off_policy(
    rep: Report, envs: list[str], done: list[CellData], perf: dict[tuple[str, str], dict[str, Any]]
) -> None:
    from rlstudy.algos import ALGORITHMS

    rep.h(2, "4. On- vs off-policy")
    rows: list[list[Any]] = []
    sentences: list[str] = []
    for env in envs:
        groups = _groups(done, env)
        for variant, group in groups.items():
            algo, im = _split(variant)
            head = im.split("-")[0]
            twin = f"{algo}-none" + im[len(head) :]
            if head == "none" or twin not in groups:
                continue
            kind = "on-policy" if algo in ALGORITHMS and ALGORITHMS[algo].on_policy else "off-policy"
            x, y = perf[(env, variant)]["scores"], perf[(env, twin)]["scores"]
            d = difference(x, y)
            ex = np.array(
                [
                    [c.final["action_entropy"]]
                    for c in group
                    if c.final and c.final.get("action_entropy") is not None
                ]
            )
            ey = np.array(
                [
                    [c.final["action_entropy"]]
                    for c in groups[twin]
                    if c.final and c.final.get("action_entropy") is not None
                ]
            )
            de = difference(ex, ey) if len(ex) and len(ey) else None
            same = [
                c.final["returns"] == t.final["returns"]
                and c.final["action_counts"] == t.final["action_counts"]
                for c in group
                for t in groups[twin]
                if c.seed == t.seed and c.final and t.final
            ]
            if same and all(same):
                sentences.append(
                    f"On {env}, every {variant} cell's final evaluation equals its {twin} twin's episode for "
                    f"episode: here {head} made no measurable difference to {algo}."
                )
            rows.append(
                [
                    env,
                    im,
                    algo,
                    kind,
                    (d[0], 2),
                    _ci(d),
                    (de[0] if de else None, 3),
                    _ci(de, 3) if de else "-",
                    min(len(x), len(y)),
                ]
            )
    if not rows:
        rep.p(
            "The study has no intrinsic method beside none, so there is no IM effect to compare between learners."
        )
        return
    rep.table(
        "on_off_policy",
        [
            "env",
            "IM",
            "algo",
            "kind",
            "change in final return",
            "95% CI",
            "change in action entropy",
            "95% CI ",
            "seeds",
        ],
        rows,
    )
    for env in envs:
        for im in sorted({r[1] for r in rows if r[0] == env}):
            sel = [r for r in rows if r[0] == env and r[1] == im]
            on = [r for r in sel if r[3] == "on-policy"]
            off = [r for r in sel if r[3] == "off-policy"]
            for a in on:
                for b in off:
                    sizes = (abs(round(a[4][0], 2)), abs(round(b[4][0], 2)))
                    larger = (
                        "the two changes are equal in size"
                        if sizes[0] == sizes[1]
                        else f"the larger change is {(a if sizes[0] > sizes[1] else b)[2]}'s"
                    )
                    sentences.append(
                        f"On {env}, {im} changes {a[2]}'s final return by {a[4][0]:+.2f} {a[5]} and "
                        f"{b[2]}'s by {b[4][0]:+.2f} {b[5]}; {larger}"
                        + (
                            " (one seed: no interval to compare)."
                            if min(a[-1], b[-1]) < 2
                            else ", and the intervals "
                            + ("overlap." if _ci_overlap(a[5], b[5]) else "do not overlap.")
                        )
                    )
    for s in sentences:
        rep.p(s)


def _ci_overlap(a: str, b: str) -> bool:
    la, ha = (float(v) for v in a.strip("[]").split(","))
    lb, hb = (float(v) for v in b.strip("[]").split(","))
    return la <= hb and lb <= ha


def _losses(rep: Report, dest: Path, envs: list[str], done: list[CellData]) -> None:
    plt = _plt()
    skip = {"global_step", "update", "wall_time_s", "sps"}
    first = True
    for k, env in enumerate(envs):
        groups = _groups(done, env)
        terms = sorted(
            {t for g in groups.values() for c in g if c.updates for t in c.updates[0] if t not in skip}
        )
        if not terms:
            continue
        if first:
            rep.h(2, "Loss curves")
            first = False
        cols = min(4, len(terms))
        nrows = math.ceil(len(terms) / cols)
        fig, axes = plt.subplots(nrows, cols, figsize=(3.2 * cols, 2.5 * nrows), squeeze=False)
        for i, term in enumerate(terms):
            ax = axes[i // cols, i % cols]
            for variant, group in groups.items():
                if group[0].updates and term in group[0].updates[0]:
                    x, mat = _binned(group, term, "updates", int(group[0].info["steps"]))
                    _band(ax, x, mat, variant)
            ax.set_title(term, fontsize=8)
            ax.tick_params(labelsize=6)
        for j in range(len(terms), nrows * cols):
            axes[j // cols, j % cols].axis("off")
        axes[0, 0].legend(fontsize=6)
        fig.suptitle(f"{env}: loss terms (updates.csv), mean over seeds, band min to max", fontsize=9)
        fig.tight_layout()
        path = dest / f"losses_{k}.png"
        fig.savefig(path, dpi=80)
        plt.close(fig)
        rep.img(path, f"{env}: named loss terms per update")


def _cost(rep: Report, cells: list[CellData]) -> None:
    rep.h(2, "Cost")
    rows: list[list[Any]] = []
    for c in cells:
        wall = c.status.get("wall_s")
        steps = c.status.get("steps")
        sps = steps / wall if wall and steps else None
        rows.append(
            [
                c.info["id"],
                c.status.get("state", "pending"),
                steps,
                (wall, 1),
                (sps, 0),
                c.status.get("attempt"),
            ]
        )
    rep.table("cost", ["cell", "state", "steps", "wall time (s)", "steps per second", "attempts"], rows)
    walls = [r[3][0] for r in rows if r[3][0]]
    if walls:
        rep.p(f"The cells ran {sum(walls):.1f} s in all (wall time of their processes, over every attempt).")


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
