"""DDPG, TD3 and SAC through the public API: smoke runs on Pendulum and MuJoCo, and exact resume."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import torch

import rlstudy
from rlstudy.io.logging import read_csv

QUICK = ["log.tensorboard=false", "train.eval_every=null", "algo.learning_starts=200", "algo.batch_size=64"]


@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac"])
def test_smoke_pendulum_600_steps(algo: str, tmp_path: Path) -> None:
    """Smoke test: the built-in Pendulum defaults run end to end (only warm-up shortened)."""
    agent = rlstudy.create(algo, "Pendulum-v1", seed=0, run_dir=tmp_path / "run", quiet=True, overrides=QUICK)
    agent.train(600)
    agent.close()
    rows = read_csv(tmp_path / "run" / "updates.csv")
    assert agent.config.algo.train_freq == 4  # type: ignore[union-attr]
    assert len(rows) == 100  # one update per 4 env steps after the 200 warm-up steps
    assert all(math.isfinite(float(r["loss_critic"])) and math.isfinite(float(r["loss_actor"])) for r in rows)
    assert (tmp_path / "run" / "checkpoints" / "final").exists()
    result = rlstudy.evaluate(tmp_path / "run", episodes=2)
    assert -2000.0 < result["mean_return"] <= 0.0


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["Ant-v5", "Humanoid-v5"])
@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac"])
def test_smoke_mujoco_2000_steps(algo: str, env_id: str, tmp_path: Path) -> None:
    """Smoke test: the MuJoCo family defaults run 2,000 steps (warm-up and buffer shortened)."""
    overrides = [*QUICK[:2], "algo.learning_starts=1000", "algo.batch_size=64", "algo.buffer_size=5000"]
    agent = rlstudy.create(algo, env_id, seed=0, run_dir=tmp_path / "run", quiet=True, overrides=overrides)
    agent.train(2_000)
    agent.close()
    rows = read_csv(tmp_path / "run" / "updates.csv")
    assert len(rows) == 1000
    assert all(math.isfinite(float(r["loss_critic"])) for r in rows)


def final_state(run_dir: Path) -> list[tuple[str, torch.Tensor]]:
    state = torch.load(run_dir / "checkpoints" / "final" / "state.pt", weights_only=True)
    out = [(f"{n}.{k}", v) for n, sd in state["algo"]["nets"].items() for k, v in sd.items()]
    for o, sd in state["algo"]["optim"].items():
        out += [(f"{o}.{i}.{k}", torch.as_tensor(v)) for i, st in sd["state"].items() for k, v in st.items()]
    extra = state["algo"]["extra"]
    out += [(f"extra.{k}", v) for k, v in extra.items() if isinstance(v, torch.Tensor)]
    return out


def update_rows(run_dir: Path) -> list[tuple[str, ...]]:
    rows = read_csv(run_dir / "updates.csv")
    return [tuple(v for k, v in r.items() if k not in ("wall_time_s", "sps")) for r in rows]


@pytest.mark.parametrize(
    ("algo", "extra"),
    [("ddpg", ["algo.noise=ou"]), ("td3", ["algo.policy_delay=3"]), ("sac", [])],
)
def test_resumed_run_equals_uninterrupted(algo: str, extra: list[str], tmp_path: Path) -> None:
    overrides = [
        *QUICK[:2],
        "algo.learning_starts=100",
        "algo.batch_size=32",
        "algo.net.hidden=[32, 32]",
        "train.eval_every=250",
        "train.eval_episodes=2",
        *extra,
    ]
    kw = dict(seed=3, quiet=True, total_steps=500, overrides=overrides)
    whole = rlstudy.create(algo, "Pendulum-v1", run_dir=tmp_path / "whole", **kw)  # type: ignore[arg-type]
    whole.train()
    whole.close()
    cut = rlstudy.create(algo, "Pendulum-v1", run_dir=tmp_path / "cut", **kw)  # type: ignore[arg-type]
    cut.train(301)  # odd: mid-episode, TD3 mid-delay
    cut.close()
    resumed = rlstudy.load(tmp_path / "cut", quiet=True)
    resumed.train(until=500)
    resumed.close()
    a, b = final_state(tmp_path / "whole"), final_state(tmp_path / "cut")
    assert [k for k, _ in a] == [k for k, _ in b]
    for (k, x), (_, y) in zip(a, b, strict=True):
        assert torch.equal(x, y), k
    assert update_rows(tmp_path / "whole") == update_rows(tmp_path / "cut")
