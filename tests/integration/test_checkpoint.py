"""Training ends with a checkpoint that loading restores exactly; loading never runs code."""

from __future__ import annotations

import pickle
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

import rlstudy
from rlstudy.errors import RLStudyError
from rlstudy.io.checkpoint import find_checkpoint, load_checkpoint


def flat_tensors(state: object, prefix: str = "") -> dict[str, torch.Tensor]:
    out: dict[str, torch.Tensor] = {}
    if isinstance(state, torch.Tensor):
        out[prefix] = state
    elif isinstance(state, dict):
        for k, v in state.items():
            out.update(flat_tensors(v, f"{prefix}.{k}"))
    elif isinstance(state, list | tuple):
        for i, v in enumerate(state):
            out.update(flat_tensors(v, f"{prefix}.{i}"))
    return out


@pytest.mark.parametrize("algo", ["ppo", "dqn"])
def test_load_restores_every_tensor_and_counter(tmp_path: Path, algo: str, quiet_overrides) -> None:
    agent = rlstudy.create(
        algo,
        "CartPole-v1",
        run_dir=tmp_path / "run",
        quiet=True,
        overrides=[*quiet_overrides, "algo.learning_starts=200"] if algo == "dqn" else quiet_overrides,
    )
    agent.train(1200)
    before = agent.state_dict()
    obs = np.random.default_rng(0).normal(size=(16, 4)).astype(np.float32)
    acts = agent.predict(obs)
    agent.close()

    again = rlstudy.load(tmp_path / "run")
    after = again.state_dict()
    a, b = flat_tensors(before["algo"]), flat_tensors(after["algo"])
    assert a.keys() == b.keys() and len(a) > 4
    for k in a:
        assert torch.equal(a[k], b[k]), k
    assert before["counters"] == after["counters"]
    assert after["counters"]["global_step"] >= 1200
    np.testing.assert_array_equal(again.predict(obs), acts)
    assert again.predict(obs[0]).shape == ()
    again.close()


def test_incomplete_newer_checkpoint_is_skipped(tmp_path: Path, quiet_overrides) -> None:
    agent = rlstudy.create(
        "ppo", "CartPole-v1", run_dir=tmp_path / "run", quiet=True, overrides=quiet_overrides
    )
    agent.train(300)
    agent.close()
    ck = tmp_path / "run" / "checkpoints"
    half = ck / "step_999999"
    half.mkdir()
    (half / "state.pt").write_bytes(b"\x00garbage")  # no meta.json: a save that died midway
    (ck / "latest").write_text("step_999999")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        assert find_checkpoint(tmp_path / "run").name == "final"
    assert any("incomplete" in str(x.message) for x in w)


class Boom:
    def __reduce__(self):
        return (Path("/tmp/rlstudy-pwned").write_text, ("owned",))


def test_pickle_payload_is_refused(tmp_path: Path, quiet_overrides) -> None:
    agent = rlstudy.create(
        "ppo", "CartPole-v1", run_dir=tmp_path / "run", quiet=True, overrides=quiet_overrides
    )
    agent.train(300)
    agent.close()
    final = tmp_path / "run" / "checkpoints" / "final"
    marker = Path("/tmp/rlstudy-pwned")
    marker.unlink(missing_ok=True)
    with (final / "state.pt").open("wb") as f:
        pickle.dump({"algo": Boom()}, f)
    with pytest.raises(RLStudyError, match="cannot be loaded safely"):
        load_checkpoint(final)
    assert not marker.exists()


def test_checkpoint_of_another_run_or_format_is_refused(tmp_path: Path, quiet_overrides) -> None:
    import json

    agent = rlstudy.create(
        "ppo", "CartPole-v1", run_dir=tmp_path / "run", quiet=True, overrides=quiet_overrides
    )
    agent.train(300)
    agent.close()
    meta_path = tmp_path / "run" / "checkpoints" / "final" / "meta.json"
    meta = json.loads(meta_path.read_text())
    meta_path.write_text(json.dumps({**meta, "algo": "dqn"}))
    with pytest.raises(RLStudyError, match="is for dqn on CartPole-v1, but the run is ppo on CartPole-v1"):
        rlstudy.load(tmp_path / "run" / "checkpoints" / "final")
    meta_path.write_text(json.dumps({**meta, "format_version": 99}))
    with pytest.raises(RLStudyError, match="format version 99"):
        load_checkpoint(tmp_path / "run" / "checkpoints" / "final")
