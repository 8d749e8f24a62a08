"""Same seed, same machine: identical first 1,000 actions and identical losses."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

import rlstudy
from rlstudy.io.logging import read_csv
from rlstudy.train.collect import Step
from rlstudy.train.loop import Callback, Trainer


class RecordActions(Callback):
    """The actions of every training step, in order (warm-up and FIRE presses included)."""

    def __init__(self) -> None:
        self.actions: list[torch.Tensor] = []

    def on_step(self, trainer: Trainer, step: Step) -> None:
        self.actions.append(step.actions.clone())


def record_run(algo: str, run_dir: Path, steps: int, overrides: list[str]) -> tuple[list, list, dict]:
    agent = rlstudy.create(algo, "CartPole-v1", run_dir=run_dir, quiet=True, seed=3, overrides=overrides)
    recorder = RecordActions()
    agent.train(steps, callbacks=[recorder])
    actions = recorder.actions
    updates = [
        {k: v for k, v in r.items() if k not in ("wall_time_s", "sps")}
        for r in read_csv(run_dir / "updates.csv")
    ]
    params = {
        k: v.clone() for k, v in agent.algo.modules()[next(iter(agent.algo.modules()))].state_dict().items()
    }
    agent.close()
    return actions, updates, params


@pytest.mark.parametrize(
    ("algo", "steps", "extra"),
    [
        ("ppo", 2048, []),
        # learning from step 100, training every 16 steps: the first 1,000 actions include greedy ones
        ("dqn", 1500, ["algo.learning_starts=100", "algo.train_freq=16", "algo.gradient_steps=4"]),
    ],
)
def test_same_seed_same_actions_and_losses(
    tmp_path: Path, algo: str, steps: int, extra: list[str], quiet_overrides
) -> None:
    a1, u1, p1 = record_run(algo, tmp_path / "a", steps, quiet_overrides + extra)
    a2, u2, p2 = record_run(algo, tmp_path / "b", steps, quiet_overrides + extra)
    flat1 = torch.cat([a.reshape(-1) for a in a1])
    flat2 = torch.cat([a.reshape(-1) for a in a2])
    assert flat1.numel() >= 1000  # DQN's first 100 steps are random warm-up: recorded, and seeded too
    assert torch.equal(flat1[:1000], flat2[:1000])
    assert len(u1) > 5 and u1 == u2
    for k in p1:
        assert torch.equal(p1[k], p2[k]), k
    # and a different seed does differ
    other = rlstudy.create(
        algo, "CartPole-v1", run_dir=tmp_path / "c", quiet=True, seed=4, overrides=quiet_overrides + extra
    )
    other.train(steps)
    u3 = [
        {k: v for k, v in r.items() if k not in ("wall_time_s", "sps")}
        for r in read_csv(tmp_path / "c" / "updates.csv")
    ]
    other.close()
    assert u3 != u1
