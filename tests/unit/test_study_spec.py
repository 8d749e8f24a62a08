"""Study files refuse what the study would otherwise drop or contradict without a word: config keys
the study decides itself (in ``set`` or as a ``params`` axis) and names that match nothing
(``budget.env`` keys, ``exclude`` rules, references). Each refusal is one ConfigError line naming the
study field (or the nearest valid name) to use instead."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from rlstudy.runconfig.load import build_config, parse_override
from rlstudy.study import stats
from rlstudy.study.spec import STUDY_OWNED, load_study, pinned_overrides
from spec_files import changed, refused_one_line

ROOT = Path(__file__).resolve().parents[2]

BASE: dict[str, Any] = {
    "name": "t",
    "grid": {"algo": ["dqn"], "env": ["CartPole-v1"], "seeds": 2},
    "budget": {"steps": 1000},
}


def study(**changes: Any) -> dict[str, Any]:
    """BASE with dotted keys replaced (``grid.params={...}``)."""
    return changed(BASE, **changes)


def refused(data: dict[str, Any], *words: str, check: bool = False) -> str:
    return refused_one_line(lambda: load_study(data, check=check), *words)


def test_params_axis_on_intrinsic_name_is_refused() -> None:
    # before: cells named dqn-none that ran RND (the later intrinsic.name=none won the other way round)
    refused(
        study(grid__params={"intrinsic.name": ["rnd", "curiosity"]}),
        "grid.params: intrinsic.name",
        "`grid.intrinsic`",
        "grid: {intrinsic: [rnd, curiosity]}",
    )


@pytest.mark.parametrize(
    "item, words",
    [
        ("train.device=cuda", ["set: train.device", "`device`", "`device: cuda`"]),
        ("intrinsic.name=rnd", ["set: intrinsic.name", "`grid.intrinsic`"]),
        ("train.eval_every=7", ["set: train.eval_every", "`eval.every`", "eval: {every: 7}"]),
        (
            "train.total_episodes=5",
            ["set: train.total_episodes", "`budget.episodes`", "budget: {episodes: 5}"],
        ),
        ("train={seed: 3}", ["set: train.seed", "`grid.seeds`"]),  # a section written as a mapping
    ],
)
def test_set_naming_a_study_field_is_refused(item: str, words: list[str]) -> None:
    refused(study(set=[item]), *words)


def test_params_seed_axis_is_refused() -> None:
    # before: cells named s0 and s1 that trained seeds 1 and 2, twice each
    refused(study(grid__params={"train.seed": [1, 2]}), "grid.params: train.seed", "grid: {seeds: [1, 2]}")


def test_params_total_steps_axis_is_refused() -> None:
    # before: checkpoints and evaluation planned for budget.steps, training for the axis's total
    refused(study(grid__params={"train.total_steps": [500]}), "train.total_steps", "budget: {steps: 500}")


def test_every_key_the_study_writes_is_owned() -> None:
    """Each key of pinned_overrides, the cell's own axes and the runner's thread count is refused."""
    spec = load_study(study(), check=False).spec
    pinned = {".".join(_leaf(parse_override(o))) for o in pinned_overrides(spec, 1000, 1.0)}
    written = pinned | {"intrinsic.name", "train.device", "algo.name", "env.id", "train.seed"}
    written |= {"train.total_steps", "train.total_episodes", "train.torch_threads"}
    assert written <= set(STUDY_OWNED)
    for key in STUDY_OWNED:
        refused(study(set=[f"{key}=1"]), f"set: {key} is ")
        refused(study(grid__params={key: [1]}), f"grid.params: {key} is ")


def _leaf(tree: dict[str, Any]) -> list[str]:
    ((key, value),) = tree.items()
    return [key, *(_leaf(value) if isinstance(value, dict) else [])]


def test_budget_env_typo_is_refused_with_the_nearest_env() -> None:
    refused(
        study(budget__env={"CartPol-v1": 500}),
        "budget.env: 'CartPol-v1' is not in grid.env",
        "did you mean 'CartPole-v1'?",
    )


def test_exclude_rule_matching_no_cell_is_refused_and_named() -> None:
    refused(
        study(exclude=[{"algo": "dqn", "env": "CartPole-v0"}]),
        "exclude rule {algo: dqn, env: CartPole-v0} matches no cell",
        "did you mean 'CartPole-v1'?",
    )
    refused(study(exclude=[{"seed": 5}]), "exclude rule {seed: 5}", "grid.seeds: 0, 1")
    refused(study(exclude=[{"seed": "1"}]), "the grid holds 1: write it without quotes")


def test_reference_env_outside_the_grid_is_refused() -> None:
    ref = {"env": "CartPole-v0", "score": 500.0, "frames": 10_000, "source": "a paper"}
    refused(study(references=[ref]), "references[0].env: 'CartPole-v0'", "did you mean 'CartPole-v1'?")


def test_valid_overrides_and_rules_still_load_and_resolve() -> None:
    """Through check=True on CartPole: keys the study does not own pass, rules that match drop cells,
    and the cells' configs hold what the study says."""
    data = study(
        set=["log.tensorboard=false", "algo.net.hidden=[8]"],
        grid__params={"algo.gamma": [0.9, 0.99]},
        budget__env={"CartPole-v1": 800},
        exclude=[{"seed": 1, "algo.gamma": 0.9}],
        eval={"every": 400, "episodes": 2, "deterministic": False, "envs": 2, "epsilon": 0.1},
        references=[{"env": "CartPole-v1", "score": 500.0, "frames": 10_000, "source": "a paper"}],
    )
    s = load_study(data, check=True)
    assert s.ids() == [
        "CartPole-v1/dqn-none-gamma=0.9/s0",
        *(f"CartPole-v1/dqn-none-gamma=0.99/s{i}" for i in (0, 1)),
    ]
    cell = s.find("CartPole-v1/dqn-none-gamma=0.99/s1")
    assert "algo.gamma=0.99" in cell.overrides  # one line of YAML, no document end marker
    cfg = build_config(
        cell.algo, cell.env, s.base, list(cell.overrides), total_steps=cell.steps, seed=cell.seed
    )
    assert (cfg.train.seed, cfg.train.total_steps, cfg.algo.gamma) == (1, 800, 0.99)
    assert (cfg.train.eval_every, cfg.train.eval_deterministic, cfg.train.eval_epsilon) == (400, False, 0.1)


def test_unknown_config_keys_in_set_and_params_are_refused_by_the_check() -> None:
    refused(study(grid__params={"algo.lrr": [1e-3]}), "algo.lrr", "did you mean 'lr'?", check=True)
    refused(study(set=["train.evl_every=5"]), "train.evl_every", "'eval_every'", check=True)


def test_shipped_studies_still_load() -> None:
    files = sorted((ROOT / "studies").glob("*.yaml"))
    assert files
    for f in files:
        assert load_study(f, check=False).cells, f


# --- the fields that shape only the report: scores and report.x_axis ---------------------------
REPORT_BASE: dict[str, Any] = {
    "name": "t",
    "grid": {"algo": ["dqn"], "env": ["CartPole-v1", "Acrobot-v1"], "seeds": 1},
    "budget": {"steps": 1000},
}


def with_fields(**fields: Any) -> dict[str, Any]:
    return {**REPORT_BASE, **fields}


def test_defaults_draw_against_steps_with_no_stated_scores() -> None:
    spec = load_study(REPORT_BASE, check=False).spec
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
