"""Plots drawn from hand-written run directories: each PNG is written, and what is drawn equals the
CSV (or evaluation JSON) it was read from."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

import rlstudy
from rlstudy.analysis import plots
from rlstudy.errors import RLStudyError

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def write_csv(path: Path, rows: list[dict[str, object]]) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def make_run(
    root: Path,
    name: str,
    returns: list[float],
    intrinsic: list[float] | None = None,
    evaluation: dict[str, object] | None = None,
) -> Path:
    run = root / name
    run.mkdir(parents=True)
    episodes = []
    for i, r in enumerate(returns):
        row: dict[str, object] = {
            "global_step": 10 * (i + 1),
            "episode": i,
            "env": 0,
            "wall_time_s": 0.1 * i,
            "return": r,
            "length": int(abs(r)) + 1,
        }
        if intrinsic is not None:
            row["intrinsic_return"] = intrinsic[i]
        episodes.append(row)
    write_csv(run / "episodes.csv", episodes)
    updates = [
        {
            "global_step": 32 * (u + 1),
            "update": u + 1,
            "wall_time_s": 0.01 * u,
            "sps": 1000.0,
            "loss_policy": -0.1 * u,
            "loss_value": 1.0 / (u + 1),
        }
        for u in range(6)
    ]
    write_csv(run / "updates.csv", updates)
    write_csv(
        run / "evals.csv",
        [
            {
                "global_step": s,
                "wall_time_s": 0,
                "mean_return": m,
                "std_return": 0,
                "min_return": m,
                "max_return": m,
                "episodes": 2,
            }
            for s, m in ((50, 3.0), (100, 7.5))
        ],
    )
    if evaluation is not None:
        (run / "eval").mkdir()
        (run / "eval" / f"eval_step{evaluation['global_step']}.json").write_text(json.dumps(evaluation))
    return run


def assert_png(path: Path) -> None:
    assert path.is_file() and path.stat().st_size > 1000
    assert path.read_bytes()[:8] == PNG_MAGIC


def test_smooth_is_a_trailing_mean() -> None:
    np.testing.assert_allclose(plots.smooth(np.array([1.0, 2.0, 3.0, 4.0]), 2), [1.0, 1.5, 2.5, 3.5])
    np.testing.assert_allclose(plots.smooth(np.array([3.0, 0.0, 6.0]), 5), [3.0, 1.5, 3.0])


def test_learning_curve_draws_the_csv(tmp_path: Path) -> None:
    rets = [1.0, 5.0, 2.0, 8.0, 4.0]
    a = make_run(tmp_path, "a", rets)
    b = make_run(tmp_path, "b", [10.0, 20.0])
    p = plots.learning_curve([a, b], tmp_path / "out", window=2)
    assert_png(p.path)
    x, y = p.series["a/return"]
    np.testing.assert_array_equal(x, [10, 20, 30, 40, 50])
    np.testing.assert_array_equal(y, rets)
    np.testing.assert_allclose(p.series["a/return_smoothed"][1], [1.0, 3.0, 3.5, 5.0, 6.0])
    np.testing.assert_array_equal(p.series["b/return"][1], [10.0, 20.0])  # several runs overlaid
    ex, ey = p.series["a/eval_mean_return"]
    np.testing.assert_array_equal(ex, [50, 100])
    np.testing.assert_array_equal(ey, [3.0, 7.5])


def test_one_plot_per_loss_term_equal_to_updates_csv(tmp_path: Path) -> None:
    a = make_run(tmp_path, "a", [1.0, 2.0])
    made = plots.loss_curves([a], tmp_path / "out")
    assert [p.path.name for p in made] == ["loss_policy.png", "loss_value.png"]
    for p in made:
        assert_png(p.path)
    x, y = made[1].series["a/loss_value"]
    np.testing.assert_array_equal(x, [32 * (u + 1) for u in range(6)])
    np.testing.assert_allclose(y, [1.0 / (u + 1) for u in range(6)])


def test_rewards_plot_extrinsic_and_intrinsic_only_when_logged(tmp_path: Path) -> None:
    plain = make_run(tmp_path, "plain", [1.0, 2.0, 3.0])
    only_ext = plots.reward_curves([plain], tmp_path / "o1")
    assert_png(only_ext.path)
    assert set(only_ext.series) == {"plain/extrinsic", "plain/extrinsic_smoothed"}
    np.testing.assert_array_equal(only_ext.series["plain/extrinsic"][1], [1.0, 2.0, 3.0])

    im = make_run(tmp_path, "im", [0.0, 1.0, 0.0], intrinsic=[0.5, 0.25, 0.125])
    both = plots.reward_curves([plain, im], tmp_path / "o2")
    np.testing.assert_array_equal(both.series["im/intrinsic"][0], [10, 20, 30])
    np.testing.assert_array_equal(both.series["im/intrinsic"][1], [0.5, 0.25, 0.125])
    np.testing.assert_array_equal(both.series["im/extrinsic"][1], [0.0, 1.0, 0.0])
    assert "plain/intrinsic" not in both.series


def test_action_distribution_uses_action_names_and_eval_counts(tmp_path: Path) -> None:
    evaluation = {
        "global_step": 100,
        "action_counts": {"0": 6, "1": 0, "2": 2},
        "action_names": ["NOOP", "FIRE", "RIGHT"],
        "action_entropy": 0.5623,
    }
    a = make_run(tmp_path, "a", [1.0], evaluation=evaluation)
    other = {"global_step": 7, "action_counts": {"0": 1, "1": 1}, "action_names": ["NOOP", "LEFT"]}
    b = make_run(tmp_path, "b", [1.0], evaluation=other)
    p = plots.action_distribution([a, b], tmp_path / "out")
    assert p is not None
    assert_png(p.path)
    np.testing.assert_allclose(p.series["a/actions"][1], [0.75, 0.0, 0.25, 0.0])  # NOOP FIRE RIGHT LEFT
    np.testing.assert_allclose(p.series["b/actions"][1], [0.5, 0.0, 0.0, 0.5])  # matched by name


def test_action_distribution_warns_without_an_evaluation(tmp_path: Path) -> None:
    a = make_run(tmp_path, "a", [1.0])
    with pytest.warns(UserWarning, match="rlstudy evaluate"):
        assert plots.action_distribution([a], tmp_path / "out") is None


def test_plot_writes_every_png(tmp_path: Path) -> None:
    ev = {"global_step": 100, "action_counts": {"0": 3, "1": 1}, "action_names": ["push left", "push right"]}
    a = make_run(tmp_path / "x", "run", [1.0, 2.0, 3.0], evaluation=ev)
    b = make_run(tmp_path / "y", "run", [3.0, 2.0, 1.0])  # same folder name: labels must differ
    assert plots.run_labels([a, b]) == ["x/run", "y/run"]
    with pytest.warns(UserWarning):
        paths = rlstudy.plot([a, b], tmp_path / "plots")
    names = sorted(p.name for p in paths)
    assert names == sorted(
        [
            "learning_curve.png",
            "loss_policy.png",
            "loss_value.png",
            "rewards.png",
            "episode_length.png",
            "action_distribution.png",
        ]
    )
    for p in paths:
        assert_png(p)
    assert rlstudy.plot(a)[0] == a / "plots" / "learning_curve.png"  # one run, default folder


def test_plot_refuses_a_folder_without_logs(tmp_path: Path) -> None:
    with pytest.raises(RLStudyError, match="no episodes.csv"):
        rlstudy.plot([tmp_path])


def test_nan_losses_are_plotted_as_gaps(tmp_path: Path) -> None:
    a = make_run(tmp_path, "a", [1.0])
    write_csv(
        a / "updates.csv",
        [
            {"global_step": 1, "update": 1, "wall_time_s": 0, "sps": 1, "loss_q": v}
            for v in (1.0, math.nan, 2.0)
        ],
    )
    (p,) = plots.loss_curves([a], tmp_path / "out")
    y = p.series["a/loss_q"][1]
    assert y[0] == 1.0 and math.isnan(y[1]) and y[2] == 2.0


def test_rooms_plot_only_for_runs_that_log_rooms(tmp_path: Path) -> None:
    a = make_run(tmp_path, "a", [0.0, 100.0, 0.0])
    assert plots.rooms_per_episode([a], tmp_path / "out") is None
    with (a / "episodes.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    for r, rooms in zip(rows, (1, 3, 2), strict=True):
        r["rooms"] = str(rooms)
    write_csv(a / "episodes.csv", rows)  # type: ignore[arg-type]
    p = plots.rooms_per_episode([a], tmp_path / "out")
    assert p is not None
    assert_png(p.path)
    np.testing.assert_array_equal(p.series["a/rooms"][0], [10, 20, 30])
    np.testing.assert_array_equal(p.series["a/rooms"][1], [1, 3, 2])


def test_training_action_distribution_equals_actions_csv(tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "actions.csv").write_text("global_step,action_0,action_1,action_2\n10,5,5,0\n20,1,2,7\n")
    p = plots.training_actions([run], tmp_path / "out")
    assert p is not None
    assert_png(p.path)
    steps, share0 = p.series["run/train/0"]
    np.testing.assert_allclose(steps, [10, 20])
    np.testing.assert_allclose(share0, [0.5, 0.1])
    np.testing.assert_allclose(p.series["run/train/2"][1], [0.0, 0.7])
    assert plots.training_actions([tmp_path / "out"], tmp_path / "o2") is None  # no actions.csv: no plot
