"""PNG plots read from run directories; several runs are overlaid, one colour each.

- ``learning_curve.png``: training episode returns against environment steps (raw points and their
  trailing moving average) and the periodic evaluations' mean return (evals.csv).
- ``<term>.png``: one per term in updates.csv (loss_*, approx_kl, ...), against environment steps.
- ``rewards.png``: extrinsic return per training episode (episodes.csv ``return``) and, in a second
  panel, the intrinsic one where episodes.csv has an ``intrinsic_return`` column.
- ``episode_length.png``: training episode lengths.
- ``rooms.png``: Montezuma's Revenge only, distinct rooms visited per training episode (the
  ``rooms`` column the trainer logs for it).
- ``action_distribution.png``: the share of each action (ALE names for Atari) in each run's newest
  evaluation (``RUN_DIR/eval/eval_step<N>.json``, written by ``rlstudy evaluate``).
- ``training_actions.png``: each action's share of the training steps over time (``actions.csv``).

Every function returns a ``Plot``: the PNG's path and the series drawn, read back from the matplotlib
artists (lines, scatter points, bar heights) keyed ``"<run label>/<series>"``.
"""

from __future__ import annotations

import warnings
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rlstudy.analysis.evaluate import read_evals
from rlstudy.errors import RLStudyError
from rlstudy.io.logging import read_csv

Series = tuple[np.ndarray, np.ndarray]
UPDATE_SKIP = {"global_step", "update", "wall_time_s", "sps"}


@dataclass
class Plot:
    path: Path
    series: dict[str, Series] = field(default_factory=dict)
    """What was drawn: (x, y) per artist, keyed '<run label>/<name>'."""


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def smooth(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average (shorter windows at the start)."""
    if len(values) == 0:
        return values
    c = np.cumsum(np.insert(values.astype(float), 0, 0.0))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(idx - window, 0)
    return (c[idx] - c[lo]) / (idx - lo)


def run_labels(run_dirs: list[Path]) -> list[str]:
    """Each run's folder name; parents are added where two runs share a name."""
    labels = [d.name for d in run_dirs]
    depth = 1
    while len(set(labels)) < len(labels) and depth < 4:
        depth += 1
        counts = Counter(labels)
        labels = [
            "/".join(d.resolve().parts[-depth:]) if counts[lab] > 1 else lab
            for d, lab in zip(run_dirs, labels, strict=True)
        ]
    return labels


def _column(rows: list[dict[str, str]], name: str) -> tuple[np.ndarray, np.ndarray]:
    """(global_step, value) for the rows where ``name`` has a value."""
    pts = [(float(r["global_step"]), float(r[name])) for r in rows if r.get(name) not in (None, "")]
    if not pts:
        return np.zeros(0), np.zeros(0)
    xs, ys = zip(*pts, strict=True)
    return np.array(xs), np.array(ys)


def _series(fig: Any) -> dict[str, Series]:
    """Read the drawn data back from every artist that carries a gid."""
    out: dict[str, Series] = {}
    for ax in fig.axes:
        for line in ax.lines:
            if line.get_gid():
                out[line.get_gid()] = (
                    np.asarray(line.get_xdata(), dtype=float),
                    np.asarray(line.get_ydata(), dtype=float),
                )
        for coll in ax.collections:
            if coll.get_gid():
                pts = np.asarray(coll.get_offsets(), dtype=float).reshape(-1, 2)
                out[coll.get_gid()] = (pts[:, 0], pts[:, 1])
        bars: dict[str, list[tuple[float, float]]] = {}
        for patch in ax.patches:
            if patch.get_gid():
                bars.setdefault(patch.get_gid(), []).append(
                    (patch.get_x() + patch.get_width() / 2, patch.get_height())
                )
        for gid, centres_heights in bars.items():
            out[gid] = (np.array([p[0] for p in centres_heights]), np.array([p[1] for p in centres_heights]))
    return out


def _finish(fig: Any, ax_list: list[Any], path: Path) -> Plot:
    plt = _plt()
    for ax in ax_list:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.tight_layout()
    series = _series(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Plot(path, series)


def _raw_and_smoothed(
    ax: Any, x: np.ndarray, y: np.ndarray, color: str, label: str, key: str, window: int
) -> None:
    ax.scatter(x, y, s=4, alpha=0.25, color=color, gid=key)
    ax.plot(x, smooth(y, window), color=color, label=f"{label} (mean of {window})", gid=f"{key}_smoothed")


def learning_curve(run_dirs: list[Path], out: Path, window: int = 20) -> Plot:
    """Episode return against environment steps: raw points, their moving average, and evaluations."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 5))
    for i, (rd, label) in enumerate(zip(run_dirs, run_labels(run_dirs), strict=True)):
        x, y = _column(read_csv(rd / "episodes.csv"), "return")
        if len(x):
            _raw_and_smoothed(ax, x, y, f"C{i}", f"{label} train", f"{label}/return", window)
        ex, ey = _column(read_csv(rd / "evals.csv"), "mean_return")
        if len(ex):
            ax.plot(
                ex, ey, "o--", color=f"C{i}", label=f"{label} evaluation", gid=f"{label}/eval_mean_return"
            )
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode return (raw)")
    ax.set_title("Learning curve")
    return _finish(fig, [ax], out / "learning_curve.png")


def loss_curves(run_dirs: list[Path], out: Path) -> list[Plot]:
    """One PNG per logged update term (loss_*, approx_kl, ...), runs overlaid; runs with many updates
    also get a moving average (window: a 50th of their updates)."""
    plt = _plt()
    labels = run_labels(run_dirs)
    tables = [read_csv(rd / "updates.csv") for rd in run_dirs]
    terms: list[str] = []
    for rows in tables:
        for k in rows[0].keys() if rows else []:
            if k not in UPDATE_SKIP and k not in terms:
                terms.append(k)
    plots = []
    for term in terms:
        fig, ax = plt.subplots(figsize=(7, 4))
        for i, (label, rows) in enumerate(zip(labels, tables, strict=True)):
            x, y = _column(rows, term)
            if not len(x):
                continue
            many = len(x) >= 100
            ax.plot(x, y, color=f"C{i}", alpha=0.35 if many else 1.0, label=label, gid=f"{label}/{term}")
            if many:
                w = len(x) // 50
                ax.plot(
                    x,
                    smooth(y, w),
                    color=f"C{i}",
                    label=f"{label} (mean of {w})",
                    gid=f"{label}/{term}_smoothed",
                )
        ax.set_xlabel("environment steps")
        ax.set_ylabel(term)
        ax.set_title(f"Update term: {term}")
        plots.append(_finish(fig, [ax], out / f"{term}.png"))
    return plots


def reward_curves(run_dirs: list[Path], out: Path, window: int = 20) -> Plot:
    """Extrinsic (raw game) return per training episode and, when logged as ``intrinsic_return``,
    the intrinsic return, each against environment steps."""
    plt = _plt()
    labels = run_labels(run_dirs)
    tables = [read_csv(rd / "episodes.csv") for rd in run_dirs]
    intrinsic = any(rows and "intrinsic_return" in rows[0] for rows in tables)
    fig, axes = plt.subplots(
        2 if intrinsic else 1, 1, figsize=(8, 7 if intrinsic else 4.5), sharex=True, squeeze=False
    )
    ax_ext = axes[0][0]
    for i, (label, rows) in enumerate(zip(labels, tables, strict=True)):
        x, y = _column(rows, "return")
        if len(x):
            _raw_and_smoothed(ax_ext, x, y, f"C{i}", label, f"{label}/extrinsic", window)
        if intrinsic:
            x, y = _column(rows, "intrinsic_return")
            if len(x):
                _raw_and_smoothed(axes[1][0], x, y, f"C{i}", label, f"{label}/intrinsic", window)
    ax_ext.set_ylabel("extrinsic return")
    ax_ext.set_title(
        "Reward per training episode" + (": extrinsic and intrinsic" if intrinsic else " (extrinsic)")
    )
    if intrinsic:
        axes[1][0].set_ylabel("intrinsic return")
    axes[-1][0].set_xlabel("environment steps")
    return _finish(fig, [a[0] for a in axes], out / "rewards.png")


def episode_lengths(run_dirs: list[Path], out: Path, window: int = 20) -> Plot:
    """Training episode lengths (agent steps) against environment steps."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i, (rd, label) in enumerate(zip(run_dirs, run_labels(run_dirs), strict=True)):
        x, y = _column(read_csv(rd / "episodes.csv"), "length")
        if len(x):
            _raw_and_smoothed(ax, x, y, f"C{i}", label, f"{label}/length", window)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode length (steps)")
    ax.set_title("Episode length")
    return _finish(fig, [ax], out / "episode_length.png")


def rooms_per_episode(run_dirs: list[Path], out: Path, window: int = 20) -> Plot | None:
    """Montezuma's Revenge: distinct rooms visited per training episode (episodes.csv ``rooms``);
    None when no run logs rooms."""
    tables = [read_csv(rd / "episodes.csv") for rd in run_dirs]
    if not any(rows and "rooms" in rows[0] for rows in tables):
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i, (label, rows) in enumerate(zip(run_labels(run_dirs), tables, strict=True)):
        x, y = _column(rows, "rooms")
        if len(x):
            _raw_and_smoothed(ax, x, y, f"C{i}", label, f"{label}/rooms", window)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("distinct rooms visited")
    ax.set_title("Rooms visited per training episode")
    return _finish(fig, [ax], out / "rooms.png")


def _action_shares(result: dict[str, Any]) -> dict[str, float]:
    counts = {str(k): int(v) for k, v in result.get("action_counts", {}).items()}
    total = sum(counts.values())
    if total == 0:
        return {}
    names = result.get("action_names")
    keys = list(counts)
    if not names or len(names) != len(keys):
        names = keys
    return {name: counts[k] / total for name, k in zip(names, keys, strict=True)}


def action_distribution(run_dirs: list[Path], out: Path) -> Plot | None:
    """Share of each action in each run's newest evaluation, grouped bars, one colour per run.
    Actions are matched by name across runs. None when no run has a discrete-action evaluation."""
    found: list[tuple[str, dict[str, Any], dict[str, float]]] = []
    for rd, label in zip(run_dirs, run_labels(run_dirs), strict=True):
        evals = read_evals(rd)
        if not evals:
            warnings.warn(
                f"no evaluation in {rd / 'eval'}, so no action distribution for it "
                f"(run `rlstudy evaluate {rd}` first)",
                stacklevel=2,
            )
            continue
        shares = _action_shares(evals[-1])
        if shares:
            found.append((label, evals[-1], shares))
    if not found:
        return None
    names: list[str] = []
    for _, _, shares in found:
        names += [n for n in shares if n not in names]
    plt = _plt()
    fig, ax = plt.subplots(figsize=(min(14.0, max(6.0, 0.45 * len(names) * len(found) ** 0.5 + 2)), 4.5))
    width = 0.8 / len(found)
    pos = np.arange(len(names))
    for i, (label, result, shares) in enumerate(found):
        heights = [shares.get(n, 0.0) for n in names]
        steps = sum(int(v) for v in result["action_counts"].values())
        entropy = result.get("action_entropy")
        extra = f", entropy {entropy:.2f} nats" if entropy is not None else ""
        bars = ax.bar(
            pos + (i - (len(found) - 1) / 2) * width,
            heights,
            width,
            color=f"C{i}",
            label=f"{label} (step {result.get('global_step')}, {steps} actions{extra})",
        )
        for rect in bars:
            rect.set_gid(f"{label}/actions")
    top = max(max(shares.values()) for _, _, shares in found)
    ax.set_ylim(0, top * (1.15 + 0.08 * len(found)))  # room for the legend above the bars
    slanted = len(names) > 4
    ax.set_xticks(
        pos,
        names,
        rotation=40 if slanted else 0,
        ha="right" if slanted else "center",
        rotation_mode="anchor" if slanted else "default",
    )
    ax.set_xlabel("action")
    ax.set_ylabel("share of evaluation steps")
    ax.set_title("Action distribution (evaluation)")
    return _finish(fig, [ax], out / "action_distribution.png")


def training_actions(run_dirs: list[Path], out: Path) -> Plot | None:
    """The training action distribution over time (actions.csv): per run, each action's share of the
    steps between two updates, against environment steps; action names from the run's newest
    evaluation when it has them. None when no run logged discrete actions."""
    found = []
    for rd, label in zip(run_dirs, run_labels(run_dirs), strict=True):
        rows = read_csv(rd / "actions.csv")
        if rows:
            found.append((rd, label, rows))
    if not found:
        return None
    plt = _plt()
    fig, axes = plt.subplots(len(found), 1, figsize=(8, 3.2 * len(found)), squeeze=False)
    for ax, (rd, label, rows) in zip(axes[:, 0], found, strict=True):
        cols = [k for k in rows[0] if k.startswith("action_")]
        steps = np.array([float(r["global_step"]) for r in rows])
        counts = np.array([[float(r[c]) for c in cols] for r in rows])
        shares = counts / np.maximum(counts.sum(1, keepdims=True), 1.0)
        evals = read_evals(rd)
        names = evals[-1].get("action_names") if evals else None
        if not names or len(names) != len(cols):
            names = [c.removeprefix("action_") for c in cols]
        for j, name in enumerate(names):
            ax.plot(steps, shares[:, j], color=f"C{j % 10}", label=str(name), gid=f"{label}/train/{name}")
        ax.set_xlabel("environment steps")
        ax.set_ylabel("share of training steps")
        ax.set_title(f"Training action distribution: {label}")
    return _finish(fig, list(axes[:, 0]), out / "training_actions.png")


def plot_all(run_dirs: list[Path], out: Path, window: int = 20) -> list[Plot]:
    plots = [
        learning_curve(run_dirs, out, window),
        *loss_curves(run_dirs, out),
        reward_curves(run_dirs, out, window),
        episode_lengths(run_dirs, out, window),
    ]
    extras = (
        rooms_per_episode(run_dirs, out, window),
        action_distribution(run_dirs, out),
        training_actions(run_dirs, out),
    )
    for extra in extras:
        if extra is not None:
            plots.append(extra)
    return plots


def plot(
    run_dirs: str | Path | list[str | Path], out: str | Path | None = None, window: int = 20
) -> list[Path]:
    """Write every plot for one run or several overlaid; ``out`` defaults to the first run's plots/
    folder. ``window`` is the moving-average length in episodes. Returns the PNG paths."""
    dirs = [Path(run_dirs)] if isinstance(run_dirs, str | Path) else [Path(d) for d in run_dirs]
    if not dirs:
        raise RLStudyError("no run directory given to plot")
    for d in dirs:
        if not (d / "episodes.csv").exists():
            raise RLStudyError(f"{d} is not a run directory with logs (no episodes.csv)")
    folder = Path(out) if out is not None else dirs[0] / "plots"
    return [p.path for p in plot_all(dirs, folder, window)]
