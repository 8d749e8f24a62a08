"""The study fields that shape only the report: ``scores`` (the random and solved scores of an env's
normalised score) and ``report.x_axis``. Both are optional, strict, and name what they refuse."""

from __future__ import annotations

from typing import Any

import pytest

from rlstudy.errors import ConfigError
from rlstudy.study import stats
from rlstudy.study.spec import load_study

BASE: dict[str, Any] = {
    "name": "t",
    "grid": {"algo": ["dqn"], "env": ["CartPole-v1", "Acrobot-v1"], "seeds": 1},
    "budget": {"steps": 1000},
}


def with_fields(**fields: Any) -> dict[str, Any]:
    return {**BASE, **fields}


def refused(data: dict[str, Any], *words: str) -> str:
    with pytest.raises(ConfigError) as info:
        load_study(data, check=False)
    text = str(info.value)
    assert len(text.splitlines()) == 1, text
    for w in words:
        assert w in text, text
    return text


def test_defaults_draw_against_steps_with_no_stated_scores() -> None:
    spec = load_study(BASE, check=False).spec
    assert spec.scores == {} and spec.report.x_axis == "steps"


def test_scores_and_x_axis_are_read() -> None:
    spec = load_study(
        with_fields(scores={"Acrobot-v1": {"random": -500, "solved": -100}}, report={"x_axis": "episodes"}),
        check=False,
    ).spec
    assert (spec.scores["Acrobot-v1"].random, spec.scores["Acrobot-v1"].solved) == (-500.0, -100.0)
    assert spec.report.x_axis == "episodes"
    stated = {k: v.model_dump() for k, v in spec.scores.items()}
    r = stats.score_range("Acrobot-v1", stated)
    assert r is not None and r.kind == "study" and r.normalise(-300.0) == 0.5


def test_a_scores_env_outside_the_grid_is_refused_with_the_nearest_env() -> None:
    refused(
        with_fields(scores={"Acrobat-v1": {"random": -500, "solved": -100}}),
        "scores: 'Acrobat-v1' is not in grid.env",
        "did you mean 'Acrobot-v1'?",
        "grid.env: CartPole-v1, Acrobot-v1",
    )


def test_score_entries_are_strict() -> None:
    refused(
        with_fields(scores={"Acrobot-v1": {"random": -500, "solve": -100}}),
        "unknown study key scores.Acrobot-v1.solve",
        "did you mean 'solved'?",
    )
    refused(with_fields(scores={"Acrobot-v1": {"random": -500}}), "scores.Acrobot-v1.solved", "required")
    refused(with_fields(scores={"Acrobot-v1": {"random": 3, "solved": 3}}), "random and solved must differ")


def test_x_axis_takes_steps_frames_or_episodes() -> None:
    refused(with_fields(report={"x_axis": "time"}), "report.x_axis", "'steps', 'frames' or 'episodes'")
    refused(
        with_fields(report={"xaxis": "steps"}), "unknown study key report.xaxis", "did you mean 'x_axis'?"
    )
    for kind in ("steps", "frames", "episodes"):
        assert load_study(with_fields(report={"x_axis": kind}), check=False).spec.report.x_axis == kind
