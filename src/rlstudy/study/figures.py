"""The study report's figures (matplotlib, Agg backend). Each ``draw_*`` function takes numbers already
read from the runs and returns the Figure (so tests can inspect what was drawn); ``save`` writes and
closes it (layouts are constrained, so they are laid out only when saved). A variant keeps one colour
in every figure of a report (``variant_colours``)."""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

CURVE_BINS = 40
REFERENCE_COLOUR = "#555555"


def pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def variant_colours(variants: Iterable[str]) -> dict[str, str]:
    """One colour per variant, in the given order: tab10, then tab20, then evenly spaced hues."""
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    names = list(dict.fromkeys(variants))
    n = len(names)
    if n <= 10:
        cmap, values = colormaps["tab10"], [i / 10 + 0.05 for i in range(n)]
    elif n <= 20:
        cmap, values = colormaps["tab20"], [i / 20 + 0.025 for i in range(n)]
    else:
        cmap, values = colormaps["hsv"], [i / n for i in range(n)]
    return {name: to_hex(cmap(v)) for name, v in zip(names, values, strict=True)}


def binned(runs: list[list[dict[str, str]]], column: str, budget: int) -> tuple[np.ndarray, np.ndarray]:
    """(bin centres, matrix runs x bins): ``column`` of each run's CSV rows averaged within each of
    ``CURVE_BINS`` equal step bins over ``budget`` (nan where a run has no row in a bin)."""
    edges = np.linspace(0, budget, CURVE_BINS + 1)
    mat = np.full((len(runs), CURVE_BINS), np.nan)
    for i, rows in enumerate(runs):
        if not rows or column not in rows[0]:
            continue
        steps = np.array([float(r["global_step"]) for r in rows])
        vals = np.array([float(r[column]) if r[column] not in ("", None) else np.nan for r in rows])
        idx = np.clip(np.digitize(steps, edges) - 1, 0, CURVE_BINS - 1)
        for b in range(CURVE_BINS):
            sel = vals[idx == b]
            if sel.size and not np.all(np.isnan(sel)):
                mat[i, b] = np.nanmean(sel)
    return 0.5 * (edges[1:] + edges[:-1]), mat


def last_value(mat: np.ndarray) -> float | None:
    """The mean over runs in the last bin any run has a value in."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(mat, axis=0)
    ok = np.flatnonzero(~np.isnan(mean))
    return float(mean[ok[-1]]) if ok.size else None


def band(ax: Any, x: np.ndarray, mat: np.ndarray, label: str, colour: str) -> None:
    """Mean over runs as a line, min to max over runs as a band (with more than one run)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(mat, axis=0)
        lo, hi = np.nanmin(mat, axis=0), np.nanmax(mat, axis=0)
    ok = ~np.isnan(mean)
    if not ok.any():
        return
    ax.plot(x[ok], mean[ok], label=label, color=colour)
    if mat.shape[0] > 1:
        ax.fill_between(x[ok], lo[ok], hi[ok], alpha=0.2, color=colour, linewidth=0)


def save(fig: Any, path: Path, dpi: int = 90) -> Path:
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path


Series = Mapping[str, tuple[np.ndarray, np.ndarray]]
"""variant -> (x, runs x points matrix)"""


def draw_reward_signal(
    env: str, extrinsic: Series, intrinsic: Series | None, colours: Mapping[str, str]
) -> Any:
    plt = pyplot()
    two = bool(intrinsic)
    fig, axes = plt.subplots(
        1, 2 if two else 1, figsize=(11 if two else 7, 3.6), squeeze=False, layout="constrained"
    )
    for variant, (x, mat) in extrinsic.items():
        band(axes[0, 0], x, mat, variant, colours[variant])
    axes[0, 0].set(title=f"{env}: extrinsic return per training episode", xlabel="env steps")
    axes[0, 0].legend(fontsize=7)
    if intrinsic:
        for variant, (x, mat) in intrinsic.items():
            band(axes[0, 1], x, mat, variant, colours[variant])
        axes[0, 1].set(title="intrinsic return per training episode", xlabel="env steps")
        axes[0, 1].legend(fontsize=7)
    return fig


def draw_actions(
    env: str, shares: Mapping[str, tuple[np.ndarray, list[str]]], colours: Mapping[str, str]
) -> Any:
    """One bar chart per variant: the share of each action (mean over seeds), by name."""
    plt = pyplot()
    n = len(shares)
    fig, axes = plt.subplots(
        1, n, figsize=(max(4.0, 2.6 * n), 3.2), squeeze=False, sharey=True, layout="constrained"
    )
    for j, (variant, (values, labels)) in enumerate(shares.items()):
        ax = axes[0, j]
        ax.bar(range(len(values)), values, color=colours[variant])
        ax.set_xticks(range(len(values)), labels, rotation=60, fontsize=6)
        ax.set_title(variant, fontsize=8)
    axes[0, 0].set_ylabel("share of actions")
    fig.suptitle(f"{env}: final-evaluation action distributions (mean over seeds)", fontsize=9)
    return fig


@dataclass(frozen=True)
class Curve:
    steps: list[int]
    point: np.ndarray
    low: np.ndarray | None = None
    high: np.ndarray | None = None


@dataclass(frozen=True)
class Reference:
    label: str
    score: float


def _limits(curves: Mapping[str, Curve]) -> tuple[float, float]:
    values = [np.asarray(c.point, float) for c in curves.values()]
    values += [np.asarray(b, float) for c in curves.values() for b in (c.low, c.high) if b is not None]
    flat = np.concatenate([v.ravel() for v in values]) if values else np.zeros(1)
    flat = flat[np.isfinite(flat)]
    lo, hi = (float(flat.min()), float(flat.max())) if flat.size else (0.0, 1.0)
    pad = 0.06 * (hi - lo) if hi > lo else max(1.0, 0.1 * abs(hi))
    return lo - pad, hi + pad


def draw_learning_curves(
    env: str, curves: Mapping[str, Curve], refs: list[Reference], colours: Mapping[str, str]
) -> tuple[Any, list[dict[str, Any]]]:
    """IQM curves (with bands where given). The y-limits come from the curves alone: a reference
    inside them is a labelled dashed line, one outside is a labelled arrow at the top or bottom edge.
    Returns the figure and where each reference went (``line``, ``above`` or ``below``)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.8), layout="constrained")
    for variant, c in curves.items():
        ax.plot(c.steps, c.point, marker="o", ms=3, label=variant, color=colours[variant])
        if c.low is not None and c.high is not None:
            ax.fill_between(c.steps, c.low, c.high, alpha=0.2, color=colours[variant], linewidth=0)
    lo, hi = _limits(curves)
    ax.set_ylim(lo, hi)
    placed: list[dict[str, Any]] = []
    edge = {"above": 0, "below": 0}
    box = {"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8}
    for r in refs:
        text = f"{r.label}: {r.score:g}"
        if lo <= r.score <= hi:
            ax.axhline(r.score, ls="--", lw=1, color=REFERENCE_COLOUR)
            ax.annotate(
                text,
                (0.01, r.score),
                xycoords=("axes fraction", "data"),
                fontsize=7,
                color=REFERENCE_COLOUR,
                va="bottom",
                bbox=box,
            )
            placed.append({"label": r.label, "score": r.score, "where": "line"})
            continue
        where = "above" if r.score > hi else "below"
        k = edge[where]
        edge[where] += 1
        x = 0.985 - 0.025 * k
        y_edge, y_text = (1.0, 0.93 - 0.08 * k) if where == "above" else (0.0, 0.07 + 0.08 * k)
        ax.annotate(
            f"{text} ({'above' if where == 'above' else 'below'} this range)",
            xy=(x, y_edge),
            xycoords="axes fraction",
            xytext=(0.97 - 0.025 * k, y_text),
            textcoords="axes fraction",
            ha="right",
            va="top" if where == "above" else "bottom",
            fontsize=7,
            color=REFERENCE_COLOUR,
            bbox=box,
            arrowprops={"arrowstyle": "-|>", "color": REFERENCE_COLOUR, "lw": 1},
        )
        placed.append({"label": r.label, "score": r.score, "where": where})
    ax.set(title=f"{env}: periodic evaluation (IQM over seeds)", xlabel="env steps", ylabel="return")
    fig.legend(*ax.get_legend_handles_labels(), loc="outside right upper", fontsize=7)
    return fig, placed


def draw_losses(env: str, terms: list[str], series: Mapping[str, Series], colours: Mapping[str, str]) -> Any:
    """One subplot per loss term; each variant has its colour in every subplot and one legend entry
    for the figure (a variant appears in the subplots of the terms it logs)."""
    plt = pyplot()
    from matplotlib.lines import Line2D

    cols = min(4, len(terms))
    nrows = math.ceil(len(terms) / cols)
    fig, axes = plt.subplots(
        nrows, cols, figsize=(3.2 * cols, 2.5 * nrows + 0.6), squeeze=False, layout="constrained"
    )
    shown: list[str] = []
    for i, term in enumerate(terms):
        ax = axes[i // cols, i % cols]
        for variant, (x, mat) in series.get(term, {}).items():
            band(ax, x, mat, variant, colours[variant])
            if variant not in shown:
                shown.append(variant)
        ax.set_title(term, fontsize=8)
        ax.tick_params(labelsize=6)
    for j in range(len(terms), nrows * cols):
        axes[j // cols, j % cols].axis("off")
    order = [v for v in colours if v in shown]
    handles = [Line2D([], [], color=colours[v], label=v) for v in order]
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 6) or 1, fontsize=7)
    fig.suptitle(f"{env}: loss terms (updates.csv), mean over seeds, band min to max", fontsize=9)
    return fig
