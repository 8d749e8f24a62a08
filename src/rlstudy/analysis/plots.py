"""PNG plots read from run directories: learning curves and loss terms."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rlstudy.io.logging import read_csv


def _plt():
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


def _label(run_dir: Path) -> str:
    return run_dir.name


def learning_curve(run_dirs: list[Path], out: Path, window: int = 20) -> Path:
    """Episode return against environment steps: raw points, their moving average, and evaluations."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 5))
    for i, rd in enumerate(run_dirs):
        rows = read_csv(rd / "episodes.csv")
        color = f"C{i}"
        if rows:
            steps = np.array([float(r["global_step"]) for r in rows])
            rets = np.array([float(r["return"]) for r in rows])
            ax.scatter(steps, rets, s=4, alpha=0.2, color=color)
            ax.plot(steps, smooth(rets, window), color=color, label=f"{_label(rd)} (train, mean of {window})")
        evals = read_csv(rd / "evals.csv")
        if evals:
            ax.plot(
                [float(r["global_step"]) for r in evals],
                [float(r["mean_return"]) for r in evals],
                "o--",
                color=color,
                label=f"{_label(rd)} (evaluation)",
            )
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode return")
    ax.set_title("Learning curve")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "learning_curve.png"
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def loss_curves(run_dirs: list[Path], out: Path) -> list[Path]:
    """One PNG per logged update term (loss_*, approx_kl, ...), runs overlaid."""
    plt = _plt()
    tables = {rd: read_csv(rd / "updates.csv") for rd in run_dirs}
    skip = {"global_step", "update", "wall_time_s", "sps"}
    terms: list[str] = []
    for rows in tables.values():
        for k in rows[0].keys() if rows else []:
            if k not in skip and k not in terms:
                terms.append(k)
    paths = []
    out.mkdir(parents=True, exist_ok=True)
    for term in terms:
        fig, ax = plt.subplots(figsize=(7, 4))
        for i, (rd, rows) in enumerate(tables.items()):
            pts = [(float(r["global_step"]), float(r[term])) for r in rows if r.get(term) not in (None, "")]
            if pts:
                xs, ys = zip(*pts, strict=True)
                ax.plot(xs, ys, color=f"C{i}", label=_label(rd))
        ax.set_xlabel("environment steps")
        ax.set_ylabel(term)
        ax.set_title(term)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = out / f"{term}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


def plot(run_dirs: list[str | Path], out: str | Path | None = None) -> list[Path]:
    """Write the learning curve and loss plots; ``out`` defaults to the first run's plots/ folder."""
    dirs = [Path(d) for d in run_dirs]
    folder = Path(out) if out is not None else dirs[0] / "plots"
    return [learning_curve(dirs, folder), *loss_curves(dirs, folder)]
