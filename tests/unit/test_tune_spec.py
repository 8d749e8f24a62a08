"""Tune files are read as strictly as study files: every space key resolved against the config
schema on every env, every bad range refused in one line naming the key, the keys the file decides
itself refused in ``set`` and ``space`` with the field to use, and a trial's runs built as a study's
cells (the study file's models and checks, not copies of them)."""

from __future__ import annotations

from typing import Any

import pytest

from rlstudy.runconfig.load import build_config, parse_override
from rlstudy.study import stats
from rlstudy.tuning.search import aggregate, run_score, search_plan
from rlstudy.tuning.spec import TRIAL_PINS, TUNE_OWNED, load_tune, parse_param
from spec_files import changed, refused_one_line

BASE: dict[str, Any] = {
    "name": "t",
    "algo": "ppo",
    "env": "CartPole-v1",
    "budget": {"steps": 1024},
    "eval": {"every": 256, "episodes": 2},
    "seeds": 2,
    "space": {"algo.lr": {"log_uniform": [1e-5, 1e-2]}, "algo.n_steps": {"choice": [16, 32]}},
}


def tune(**changes: Any) -> dict[str, Any]:
    """BASE with keys replaced (``a__b`` for nested ones)."""
    return changed(BASE, **changes)


def refused(data: dict[str, Any], *words: str, check: bool = True) -> str:
    return refused_one_line(lambda: load_tune(data, check=check), *words)


@pytest.mark.parametrize(
    "entry, words",
    [
        ({"log_uniform": [0, 1e-2]}, ["space.algo.lr: log_uniform needs 0 < low", "[0, 0.01]"]),
        ({"uniform": [0.99, 0.9]}, ["space.algo.lr: uniform needs low < high"]),
        ({"uniform": [1e-3]}, ["space.algo.lr: uniform takes [low, high]"]),
        ({"uniform": ["a", 1]}, ["takes numbers [low, high]", "'a'"]),
        ({"uniform": [0, float("inf")]}, ["finite numbers"]),
        ({"int": [1.5, 4]}, ["space.algo.lr: int takes whole numbers"]),
        ({"log_int": [0, 4]}, ["log_int needs 1 <= low"]),
        ({"loguniform": [1e-5, 1e-2]}, ["unknown distribution 'loguniform'", "did you mean 'log_uniform'"]),
        ({"choice": [3e-4]}, ["choice takes a list of two or more values", "put it in set"]),
        ({"choice": [1e-3, 1e-3]}, ["choice lists 0.001 twice"]),
        ({"uniform": [0, 1], "int": [1, 2]}, ["write one of {uniform: [low, high]}"]),
        (3e-4, ["space.algo.lr: write one of"]),
    ],
)
def test_bad_ranges_are_refused_in_one_line(entry: Any, words: list[str]) -> None:
    refused(tune(space={"algo.lr": entry}), *words, check=False)


def test_yaml_exponents_read_as_numbers() -> None:
    """PyYAML reads ``1e-5`` (no dot) as a string; a range takes it as the number."""
    p = parse_param("algo.lr", {"log_uniform": ["1e-5", "1e-2"]})
    assert (p.low, p.high, p.log) == (1e-5, 1e-2, True)


def test_every_space_key_is_resolved_against_the_schema() -> None:
    refused(
        tune(space={"algo.lrr": {"uniform": [0.1, 0.2]}}),
        "space.algo.lrr",
        "unknown config key algo.lrr",
        "'lr'",
    )
    refused(tune(space={"algo.gamma": {"uniform": [0.9, 1.5]}}), "space.algo.gamma: at 1.5 on CartPole-v1")
    # an integer key drawn from a float range: refused at an inner value that is not whole
    refused(
        tune(space={"algo.n_steps": {"uniform": [16, 64]}}), "space.algo.n_steps", "write {int: [low, high]}"
    )
    refused(tune(space={"algo.net.hidden": {"choice": [[8], "wide"]}}), "space.algo.net.hidden: at wide")


@pytest.mark.parametrize("key", sorted(TUNE_OWNED))
def test_keys_the_tune_file_decides_are_refused_in_set_and_space(key: str) -> None:
    refused(tune(set=[f"{key}=1"]), f"set: {key} is ", check=False)
    refused(tune(space={key: {"choice": [1, 2]}}), f"space: {key} is ", check=False)


def test_the_fields_named_for_owned_keys() -> None:
    refused(tune(space={"train.seed": {"int": [0, 9]}}), "space: train.seed is the tune's `seeds` field")
    refused(tune(set=["train.total_steps=5"]), "set: train.total_steps is the tune's `budget.steps` field")
    refused(tune(set=["env.id=Acrobot-v1"]), "`env` field", "write `env: Acrobot-v1`")


def test_every_key_a_trial_writes_is_owned() -> None:
    t = load_tune(tune(), check=False)
    (cell,) = [c for c in t.trial_study("x", None).cells if c.seed == 0]
    written = {_dotted(o) for o in [*cell.overrides, *TRIAL_PINS] if o not in t.spec.set}
    written |= {"algo.name", "env.id", "train.seed", "train.total_steps", "train.torch_threads"}
    assert written <= set(TUNE_OWNED), written - set(TUNE_OWNED)


def _dotted(override: str) -> str:
    tree, parts = parse_override(override), []
    while isinstance(tree, dict):
        ((key, tree),) = tree.items()
        parts.append(key)
    return ".".join(parts)


@pytest.mark.parametrize(
    "change, words",
    [
        ({"spcae": {}}, ["unknown tune key spcae", "did you mean 'space'"]),
        ({"objective": {"score": "area"}}, ["invalid tune value objective.score"]),
        ({"holdout": {"seeds": [1, 5]}}, ["holdout.seeds: [1] are seeds the search trains"]),
        (
            {"eval": {"every": None}, "objective": {"score": "auc"}},
            ["auc is the mean of the periodic", "eval.every"],
        ),
        ({"eval": {"every": None}}, ["pruner median reads the periodic evaluations", "{name: none}"]),
        ({"env": ["CartPole-v1", "Acrobot-v1"]}, ["scores: Acrobot-v1 has no built-in", "random: R"]),
        ({"budget": {"env": {"Acrobot-v1": 5}}}, ["budget.env: 'Acrobot-v1' is not in env"]),
        ({"algo": "ppp"}, ["unknown algorithm 'ppp'", "'ppo'"]),
        ({"config": "thesiss"}, ["config 'thesiss' is neither a file nor a preset", "'thesis'"]),
        ({"seeds": 0}, ["invalid tune value seeds"]),
        ({"trials": 0}, ["invalid tune value trials"]),
    ],
)
def test_bad_fields_are_refused_in_one_line(change: dict[str, Any], words: list[str]) -> None:
    refused(tune(**change), *words)


def test_an_algorithm_that_cannot_act_in_the_env_is_refused() -> None:
    refused(
        tune(algo="dqn", env="Pendulum-v1", space={"algo.lr": {"uniform": [1e-4, 1e-3]}}),
        "dqn takes Discrete actions, Pendulum-v1 has Box",
    )


def test_a_trial_is_a_study_of_its_runs_with_its_values_last() -> None:
    t = load_tune(
        tune(
            env=["CartPole-v1", "Acrobot-v1"],
            scores={"Acrobot-v1": {"random": -500, "solved": -100}},
            set=["log.tensorboard=false"],
            space={"algo.lr": {"log_uniform": [1e-5, 1e-2]}, "algo.net.hidden": {"choice": [[8], [16, 16]]}},
        )
    )
    assert t.seeds == [0, 1] and t.holdout_seeds == [2, 3, 4, 5, 6]
    enc = t.param("algo.net.hidden").encoded()
    assert enc == ["[8]", "[16, 16]"]  # Optuna's categorical choices are scalars
    params = {"algo.lr": 3e-4, "algo.net.hidden": "[16, 16]"}
    study = t.trial_study("x", params)
    assert [c.id for c in study.cells] == [
        "CartPole-v1/ppo-none/s0",
        "CartPole-v1/ppo-none/s1",
        "Acrobot-v1/ppo-none/s0",
        "Acrobot-v1/ppo-none/s1",
    ]
    c = study.cells[0]
    cfg = build_config(c.algo, c.env, t.base, [*c.overrides, *TRIAL_PINS], total_steps=c.steps, seed=c.seed)
    assert (cfg.algo.lr, cfg.algo.net.hidden, cfg.train.eval_every, cfg.train.total_steps) == (
        3e-4,
        [16, 16],
        256,
        1024,
    )
    assert cfg.checkpoint.every_steps is None and cfg.checkpoint.save_replay is False
    assert t.values(params) == {"algo.lr": 3e-4, "algo.net.hidden": [16, 16]}
    # several envs: each run's score normalised to its env's range, then aggregated
    assert run_score(t, "Acrobot-v1", [-300.0], None) == pytest.approx(0.5)
    assert run_score(t, "CartPole-v1", [], 500.0) == pytest.approx(1.0)
    assert aggregate(t, [0.0, 1.0, 2.0, 10.0]) == stats.iqm([0.0, 1.0, 2.0, 10.0]) == 1.5
    plan = search_plan(t)
    assert plan["space.algo.lr"] == "log_uniform [1e-05, 0.01]"
    assert plan["Acrobot-v1: train.total_steps"] == 1024


def test_auc_scores_the_mean_of_the_periodic_evaluations() -> None:
    t = load_tune(tune(objective={"score": "auc", "aggregate": "mean"}), check=False)
    assert run_score(t, "CartPole-v1", [10.0, 20.0, 60.0], 500.0) == 30.0
    assert aggregate(t, [1.0, 2.0, 6.0]) == 3.0
