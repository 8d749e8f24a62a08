"""The statistics behind a study's report: pure functions over per-seed scores, no files, no figures.

Scores come as ``{seed: value}`` mappings (one run per seed) or, for the rliable wrappers, as a
(runs, tasks) matrix. The rules every number of the report follows:

- an effect compares two variants seed by seed: the per-seed differences over the seeds both sides
  have, their mean, and a percentile bootstrap interval of that mean (``BOOTSTRAP_REPS`` resamples
  from a generator seeded with ``BOOTSTRAP_SEED``, so a report is the same every time it is written);
- an interval needs ``MIN_SEEDS_FOR_INTERVAL`` seeds; below that ``low``/``high`` are ``None`` (with 1
  or 2 runs a bootstrap interval is a single point or the [min, max] of the runs, not a 95% interval);
- the interquartile mean drops ``floor(n / 4)`` runs from each end, so it differs from the mean only
  from ``IQM_MIN_SEEDS`` runs;
- two numbers equal to within ``TIE_REL_TOL`` (relative; ``TIE_ABS_TOL`` absolute near zero) tie;
- a difference is called positive or negative only when its interval excludes zero (``Estimate.side``).
"""

from __future__ import annotations

import functools
import itertools
import math
import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

BOOTSTRAP_REPS = 2000
BOOTSTRAP_SEED = 0
CONFIDENCE = 0.95
MIN_SEEDS_FOR_INTERVAL = 3
IQM_MIN_SEEDS = 4
TIE_REL_TOL = 1e-9
TIE_ABS_TOL = 1e-12

F = TypeVar("F", bound=Callable[..., Any])


@dataclass(frozen=True)
class Estimate:
    """A point estimate over ``n`` seeds and its interval (``None`` where the seeds are too few)."""

    value: float | None
    low: float | None = None
    high: float | None = None
    n: int = 0
    seeds: tuple[int, ...] = ()
    """The seeds behind it, where known (paired estimates)."""

    @property
    def has_interval(self) -> bool:
        return self.low is not None and self.high is not None

    def side(self, ref: float = 0.0) -> int | None:
        """+1 if the interval lies above ``ref``, -1 below, 0 if it contains ``ref``; None without one."""
        if self.low is None or self.high is None:
            return None
        if self.low > ref:
            return 1
        if self.high < ref:
            return -1
        return 0


def interval_allowed(n: int) -> bool:
    return n >= MIN_SEEDS_FOR_INTERVAL


def no_interval_reason(n: int) -> str:
    """Why an estimate over ``n`` seeds has no interval, e.g. ``1 seed``."""
    return f"{n} seed" if n == 1 else f"{n} seeds"


def tied(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=TIE_REL_TOL, abs_tol=TIE_ABS_TOL)


def rank(items: Iterable[tuple[str, float]]) -> list[list[tuple[str, float]]]:
    """``(name, value)`` pairs from highest to lowest, grouped so that each group's values tie with its
    first (highest) value; names keep their given order within a group."""
    given = list(items)
    ordered = sorted(range(len(given)), key=lambda i: -given[i][1])
    groups: list[list[int]] = []
    for i in ordered:
        if groups and tied(given[groups[-1][0]][1], given[i][1]):
            groups[-1].append(i)
        else:
            groups.append([i])
    return [[given[i] for i in sorted(g)] for g in groups]


# --- seed-paired effects -----------------------------------------------------------------------
def bootstrap_mean(values: np.ndarray, reps: int | None = None) -> tuple[float, float]:
    """Percentile bootstrap interval (``CONFIDENCE``) of the mean of ``values``: ``reps`` resamples
    (default ``BOOTSTRAP_REPS``) from a generator seeded with ``BOOTSTRAP_SEED``."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        raise ValueError("no values to bootstrap")
    if np.all(v == v[0]):  # every resample has the same mean: the interval is that point, exactly
        return float(v[0]), float(v[0])
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    means = v[rng.integers(0, v.size, size=(reps or BOOTSTRAP_REPS, v.size))].mean(axis=1)
    tail = 100.0 * (1.0 - CONFIDENCE) / 2.0
    low, high = np.percentile(means, [tail, 100.0 - tail])
    return float(low), float(high)


def seed_mean(per_seed: Mapping[int, float]) -> Estimate:
    """The mean over seeds of one number per seed (a paired difference), with its bootstrap interval."""
    seeds = tuple(sorted(per_seed))
    if not seeds:
        return Estimate(None, n=0)
    v = np.array([float(per_seed[s]) for s in seeds])
    point = float(v.mean())
    if not interval_allowed(len(seeds)):
        return Estimate(point, n=len(seeds), seeds=seeds)
    low, high = bootstrap_mean(v)
    return Estimate(point, low, high, len(seeds), seeds)


def paired_differences(x: Mapping[int, float], y: Mapping[int, float]) -> dict[int, float]:
    """``x[seed] - y[seed]`` for every seed both have."""
    return {s: float(x[s]) - float(y[s]) for s in sorted(set(x) & set(y))}


def paired_effect(x: Mapping[int, float], y: Mapping[int, float]) -> Estimate:
    """Effect of X over Y: the mean of the per-seed differences over the seeds both have."""
    return seed_mean(paired_differences(x, y))


def interaction_differences(
    on_x: Mapping[int, float],
    on_y: Mapping[int, float],
    off_x: Mapping[int, float],
    off_y: Mapping[int, float],
) -> dict[int, float]:
    """Per seed ``(on_x - on_y) - (off_x - off_y)``: how much more the treatment (x against its
    baseline y) changes the first learner than the second, for seeds all four have."""
    on, off = paired_differences(on_x, on_y), paired_differences(off_x, off_y)
    return {s: on[s] - off[s] for s in sorted(set(on) & set(off))}


def interaction(
    on_x: Mapping[int, float],
    on_y: Mapping[int, float],
    off_x: Mapping[int, float],
    off_y: Mapping[int, float],
) -> Estimate:
    return seed_mean(interaction_differences(on_x, on_y, off_x, off_y))


def across_tasks(per_task: Mapping[str, Mapping[int, float]]) -> Estimate:
    """Per seed, the mean over tasks (envs) of each task's per-seed number, for the seeds every task
    has; then the mean over seeds with its bootstrap interval over seeds."""
    if not per_task:
        return Estimate(None, n=0)
    common = set.intersection(*(set(d) for d in per_task.values()))
    return seed_mean({s: float(np.mean([d[s] for d in per_task.values()])) for s in sorted(common)})


# --- action distributions ----------------------------------------------------------------------
def action_shares(counts: Mapping[str, float], keys: Iterable[str] | None = None) -> np.ndarray | None:
    """Counts of each action as shares summing to 1, in the order of ``keys`` (default: the counts'
    keys as integers); missing keys count 0. None for no counts."""
    if not counts:
        return None
    order = list(keys) if keys is not None else sorted(counts, key=int)
    v = np.array([float(counts.get(k, 0.0)) for k in order])
    return v / max(v.sum(), 1.0)


def js_divergence(p: np.ndarray, q: np.ndarray) -> float:
    """Jensen-Shannon divergence in nats (0 for equal distributions, at most log 2)."""
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    m = 0.5 * (p + q)

    def kl(a: np.ndarray) -> float:
        mask = a > 0
        return float(np.sum(a[mask] * np.log(a[mask] / m[mask])))

    return 0.5 * kl(p) + 0.5 * kl(q)


def paired_divergence(x: Mapping[int, np.ndarray], y: Mapping[int, np.ndarray]) -> Estimate:
    """JS divergence of each seed's distribution under X from the same seed's under Y, as a mean over
    the seeds both have with its bootstrap interval."""
    return seed_mean({s: js_divergence(x[s], y[s]) for s in sorted(set(x) & set(y))})


def noise_floor(shares: Mapping[int, np.ndarray]) -> float | None:
    """The mean JS divergence between the distributions of different seeds of one variant: what
    chance alone gives (None under 2 seeds)."""
    seeds = sorted(shares)
    pairs = [js_divergence(shares[a], shares[b]) for a, b in itertools.combinations(seeds, 2)]
    return float(np.mean(pairs)) if pairs else None


# --- rliable -----------------------------------------------------------------------------------
def _quiet(fn: F) -> F:
    """arch (behind rliable) warns that RandomState seeding is deprecated; rliable passes one."""

    @functools.wraps(fn)
    def wrapped(*args: Any, **kwargs: Any) -> Any:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            return fn(*args, **kwargs)

    return wrapped  # type: ignore[return-value]


def _rng() -> np.random.RandomState:
    return np.random.RandomState(BOOTSTRAP_SEED)


@_quiet
def interval(scores: np.ndarray, stat: str, reps: int | None = None) -> Estimate:
    """``stat`` (``mean`` or ``iqm``) of a (runs, tasks) score matrix, with rliable's 95% stratified
    bootstrap interval over runs (``reps`` resamples, default ``BOOTSTRAP_REPS``) from
    ``MIN_SEEDS_FOR_INTERVAL`` runs."""
    from rliable import library as rly
    from rliable import metrics

    scores = np.asarray(scores, dtype=float)
    n = int(scores.shape[0])
    if n == 0:
        return Estimate(None, n=0)
    agg = metrics.aggregate_iqm if stat == "iqm" else metrics.aggregate_mean
    if not interval_allowed(n):
        return Estimate(float(agg(scores)), n=n)
    point, ci = rly.get_interval_estimates(
        {"x": scores}, lambda s: np.array([agg(s)]), reps=reps or BOOTSTRAP_REPS, random_state=_rng()
    )
    return Estimate(float(point["x"][0]), float(ci["x"][0, 0]), float(ci["x"][1, 0]), n)


@_quiet
def improvement(x: np.ndarray, y: np.ndarray, reps: int | None = None) -> Estimate:
    """P(X > Y) averaged over tasks (columns) of two (runs, tasks) matrices, with rliable's 95%
    stratified bootstrap interval from ``MIN_SEEDS_FOR_INTERVAL`` runs."""
    from rliable import library as rly
    from rliable import metrics

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    n = int(min(x.shape[0], y.shape[0]))
    if n == 0:
        return Estimate(None, n=0)
    if not interval_allowed(n):
        return Estimate(float(metrics.probability_of_improvement(x, y)), n=n)
    point, ci = rly.get_interval_estimates(
        {"x,y": (x, y)},
        lambda a, b: np.array([metrics.probability_of_improvement(a, b)]),
        reps=reps or BOOTSTRAP_REPS,
        random_state=_rng(),
    )
    return Estimate(float(point["x,y"][0]), float(ci["x,y"][0, 0]), float(ci["x,y"][1, 0]), n)


@_quiet
def curve(mat: np.ndarray, reps: int) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """IQM per point of a (runs, points) matrix, with rliable's 95% bands from
    ``MIN_SEEDS_FOR_INTERVAL`` runs (None below)."""
    from rliable import library as rly
    from rliable import metrics

    mat = np.asarray(mat, dtype=float)
    if not interval_allowed(mat.shape[0]):
        return np.array([metrics.aggregate_iqm(mat[:, j]) for j in range(mat.shape[1])]), None, None
    point, ci = rly.get_interval_estimates(
        {"v": mat[:, None, :]},
        lambda m: np.array([metrics.aggregate_iqm(m[..., j]) for j in range(m.shape[-1])]),
        reps=reps,
        random_state=_rng(),
    )
    return np.asarray(point["v"]), np.asarray(ci["v"][0]), np.asarray(ci["v"][1])
