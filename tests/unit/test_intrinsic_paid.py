"""episodes.csv's ``intrinsic_paid`` (the intrinsic reward as the learner is paid it: coef x r_int /
scale, summed over the episode) and ``extrinsic_paid`` (the training reward, sign-clipped on Atari):
by hand on the intrinsic stage and the collector, on a tiny run, and across a resume."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch

import rlstudy
from rlstudy.data.rollout import Rollout
from rlstudy.intrinsic import IntrinsicReturnNormalizer, parse_intrinsic
from rlstudy.intrinsic.base import NoIntrinsicConfig
from rlstudy.io.logging import read_csv
from rlstudy.train.collect import Collector, Step
from rlstudy.train.intrinsic import IntrinsicStage
from stand_ins import ObsReward

SMALL = [
    "log.tensorboard=false",
    "train.eval_every=null",
    "algo.net.hidden=[8]",
    "intrinsic.hidden=[8]",
    "intrinsic.feature_dim=4",
    "algo.n_steps=16",
    "env.num_envs=2",
]


def one_update_std(values: list[float]) -> float:
    """sqrt(var + 1e-8) of RunningMeanStd (mean 0, var 1, count 1e-4) after one update with ``values``."""
    b = len(values)
    mean = sum(values) / b
    var = sum((v - mean) ** 2 for v in values) / b
    count = 1e-4
    total = count + b
    m2 = 1.0 * count + var * b + mean**2 * count * b / total
    return math.sqrt(m2 / total + 1e-8)


def stage(coef: float | str, num_envs: int = 1) -> IntrinsicStage:
    space = gym.spaces.Box(-10.0, 10.0, (1,))
    module = ObsReward(NoIntrinsicConfig(), space, gym.spaces.Discrete(2))
    cfg = parse_intrinsic({"name": "curiosity", "coef": coef, "gamma": 0.5})
    return IntrinsicStage(module, cfg, IntrinsicReturnNormalizer(num_envs, 0.5, True), num_envs)


def test_paid_sums_on_policy_by_hand() -> None:
    """A 3-step rollout, r_int = 0.5, 1.0, 2.0, its episode ending after step 1: the episode is paid
    coef * (0.5 + 1.0) / scale, the scale of the normaliser advanced over the rollout; step 2's
    payment carries over to the next episode, and across a checkpoint of the stage."""
    st = stage(0.5)
    r = Rollout.allocate(3, 1, (1,), torch.float32, (), torch.long, torch.device("cpu"))
    r.obs[:, 0, 0] = torch.tensor([9.0, 0.5, 1.0])
    r.next_obs[-1, 0, 0] = 2.0
    r.truncated[1, 0] = True
    r.valid[:] = True
    st.rollout(r, progress_remaining=1.0)
    scale = one_update_std([0.5, 1.25, 2.0])  # R restarts after the episode's end
    assert st.last_paid is not None
    torch.testing.assert_close(st.last_paid[:, 0], r.rewards[:, 0] - r.extrinsic[:, 0])
    ((raw, paid),) = st.episode_sums(r.intrinsic, st.last_paid, [(1, 0)])
    assert raw == 1.5 and paid == pytest.approx(0.5 * 1.5 / scale, rel=1e-6)
    assert st.episode_paid.tolist() == pytest.approx([0.5 * 2.0 / scale], rel=1e-6)
    again = stage(0.5)
    again.load_state_dict(st.state_dict())
    assert again.episode_paid.tolist() == st.episode_paid.tolist()
    assert again.episode_sum.tolist() == [2.0]
    # a checkpoint written before intrinsic_paid existed: the episodes in flight start from 0
    old = {k: v for k, v in st.state_dict().items() if k != "episode_paid"}
    again.load_state_dict(old)
    assert again.episode_paid.tolist() == [0.0]


def test_paid_off_policy_uses_the_scale_the_steps_were_collected_under() -> None:
    """Off-policy: a flushed block is paid coef(at the flush) x r_int / the scale before the flush
    advances the normaliser; an early read (``paid`` on ``peek``) gives the same."""
    st = stage("lin_2.0", num_envs=2)
    assert st.norm is not None
    st.norm.update(torch.tensor([[3.0, 1.0]]))  # some history: scale != 1
    before = float(st.scale())
    flags = torch.zeros(2, dtype=torch.bool)
    for value in (1.0, 4.0):
        st.defer(
            Step(
                obs=torch.zeros(2, 1),
                actions=torch.zeros(2, dtype=torch.long),
                extras={},
                rewards=torch.zeros(2),
                terminated=flags,
                truncated=flags,
                next_obs=torch.tensor([[value], [0.0]]),
                valid=torch.ones(2, dtype=torch.bool),
                all_valid=True,
            )
        )
    peeked = st.peek()
    assert peeked is not None
    early = st.paid(peeked, progress_remaining=0.25)
    r_int = st.flush(progress_remaining=0.25)
    assert r_int is not None and r_int[:, 0].tolist() == [1.0, 4.0]
    want = torch.tensor([[1.0, 0.0], [4.0, 0.0]]) * (2.0 * 0.25) / before
    torch.testing.assert_close(st.last_paid, want)
    torch.testing.assert_close(early, want)
    assert float(st.scale()) != before  # the flush did advance it, after paying


def test_extrinsic_paid_is_the_clipped_training_reward() -> None:
    """Each episode's paid_ret is the sum of sign(reward) over its valid steps with clip_reward, the
    raw sum without; the episode's ``ret`` stays the game's score."""

    def make(clip: bool) -> Collector:
        envs = gym.vector.SyncVectorEnv(
            [lambda: gym.wrappers.TransformReward(gym.make("rlstudy/Counter-v0"), lambda r: 3.0 * float(r))]
            * 2,
            autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP,
        )
        return Collector(envs, torch.device("cpu"), seed=0, env_actions=lambda a: a.numpy(), clip_reward=clip)

    def act(obs: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        return torch.zeros(obs.shape[0], dtype=torch.long), {}

    for clip in (True, False):
        c = make(clip)
        episodes = [ep for _ in range(60) for ep in c.step(act).episodes]
        assert len(episodes) > 10
        for ep in episodes:
            assert ep.ret == 3.0 * ep.length
            assert ep.paid_ret == (ep.length if clip else 3.0 * ep.length)
        state = c.state_dict()
        assert np.array_equal(state["ep_paid"], c.ep_paid)


def test_a_tiny_run_logs_what_it_paid(tmp_path: Path) -> None:
    """Unnormalised with a constant coef, each episode is paid coef x its raw intrinsic sum, and on
    CartPole (no clipping) its extrinsic_paid is its return."""
    agent = rlstudy.create(
        "ppo",
        "CartPole-v1",
        run_dir=tmp_path / "run",
        quiet=True,
        total_steps=96,
        seed=1,
        intrinsic="curiosity",
        overrides=[*SMALL, "intrinsic.normalize=false", "intrinsic.coef=0.25"],
    )
    agent.train()
    agent.close()
    rows = read_csv(tmp_path / "run" / "episodes.csv")
    assert rows and list(rows[0])[-3:] == ["intrinsic_return", "intrinsic_paid", "extrinsic_paid"]
    for r in rows:
        assert float(r["intrinsic_paid"]) == pytest.approx(0.25 * float(r["intrinsic_return"]), rel=1e-6)
        assert float(r["extrinsic_paid"]) == float(r["return"])


def test_resume_keeps_the_paid_sums_of_the_episodes_in_flight(tmp_path: Path) -> None:
    """Stopped at a rollout boundary with episodes in flight and resumed, a normalised PPO run writes
    the same episode rows, bit for bit, as one never stopped (the per-env paid sums are in the
    checkpoint: without them the first episode of each env after the cut would lose its head)."""
    kw: dict[str, Any] = {
        "quiet": True,
        "total_steps": 256,
        "seed": 2,
        "intrinsic": "curiosity",
        "overrides": [*SMALL, "intrinsic.coef=lin_1.0"],
    }
    whole = rlstudy.create("ppo", "CartPole-v1", run_dir=tmp_path / "whole", **kw)
    whole.train()
    whole.close()
    cut = rlstudy.create("ppo", "CartPole-v1", run_dir=tmp_path / "cut", **kw)
    cut.train(128)
    cut.close()
    resumed = rlstudy.load(tmp_path / "cut", quiet=True)
    assert resumed.trainer.im is not None and resumed.trainer.im.episode_paid.any()  # in flight
    resumed.train(until=256)
    resumed.close()
    a, b = read_csv(tmp_path / "whole" / "episodes.csv"), read_csv(tmp_path / "cut" / "episodes.csv")
    keys = ("global_step", "episode", "return", "intrinsic_return", "intrinsic_paid", "extrinsic_paid")
    assert len(a) > 4 and [[r[k] for k in keys] for r in a] == [[r[k] for k in keys] for r in b]


def test_off_policy_rows_written_early_are_paid_as_the_flush_pays_them(tmp_path: Path) -> None:
    """A DQN run stopped between two train_freq boundaries writes the episodes that ended since the
    last flush early, from the queue: paid with the scale and the (scheduled) coef of the flush to
    come, so they equal a run never stopped (to the last bits of a smaller block's forward pass)."""
    over = [
        *SMALL[:5],
        "intrinsic.coef=lin_1.0",  # a coef that moves with every step
        "algo.learning_starts=100",
        "algo.train_freq=64",
        "algo.gradient_steps=1",
        "algo.batch_size=16",
        "env.num_envs=2",
    ]
    kw: dict[str, Any] = {"seed": 1, "quiet": True, "total_steps": 400, "overrides": over}
    whole = rlstudy.create("dqn", "CartPole-v1", run_dir=tmp_path / "whole", intrinsic="curiosity", **kw)
    whole.train()
    whole.close()
    cut = rlstudy.create("dqn", "CartPole-v1", run_dir=tmp_path / "cut", intrinsic="curiosity", **kw)
    cut.train(360)  # 5 * 64 + 40: the steps after 320 wait in the queue
    cut.close()
    early = [r for r in read_csv(tmp_path / "cut" / "episodes.csv") if int(r["global_step"]) > 320]
    assert early  # an episode ended in the queued steps
    resumed = rlstudy.load(tmp_path / "cut", quiet=True)
    resumed.train(until=400)
    resumed.close()
    a, b = read_csv(tmp_path / "whole" / "episodes.csv"), read_csv(tmp_path / "cut" / "episodes.csv")
    assert [r["episode"] for r in a] == [r["episode"] for r in b]
    for ra, rb in zip(a, b, strict=True):
        assert float(ra["intrinsic_paid"]) == pytest.approx(float(rb["intrinsic_paid"]), rel=1e-6)
        assert ra["extrinsic_paid"] == rb["extrinsic_paid"]
