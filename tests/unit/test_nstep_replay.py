"""n-step targets built when a batch is sampled, against values worked out by hand: the plain, the
prioritised and the frame replay store 1-step transitions; a window follows its env, stops at the
first terminated (bootstrap cut) or truncated (bootstrap kept) step, never crosses an episode end or
the newest stored step, and runs across the ring's wrap. With intrinsic motivation each step's
reward is combined before the discounted sum."""

from __future__ import annotations

from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch

from rlstudy.data.frames import FrameReplay, PrioritizedFrameReplay
from rlstudy.data.replay import PrioritizedReplayBuffer, ReplayBuffer, Transitions
from rlstudy.intrinsic import IntrinsicReturnNormalizer, parse_intrinsic
from rlstudy.intrinsic.base import NoIntrinsicConfig
from rlstudy.train.collect import Step
from rlstudy.train.intrinsic import IntrinsicStage
from stand_ins import ObsReward

GAMMA, N = 0.5, 3
CPU = torch.device("cpu")
# Two envs, ten vector steps: (reward, end) per env; "reset" is the autoreset step after an episode's
# end (not a transition). The observation acted on at step t is 1000 * env + t; an episode's final
# observation is 1000 * env + t + 0.5.
SCRIPT: list[tuple[tuple[float, str | None], ...]] = [
    ((1, None), (100, None)),
    ((2, None), (200, "trunc")),
    ((4, "term"), (0, "reset")),
    ((0, "reset"), (300, None)),
    ((8, None), (400, None)),
    ((16, None), (500, None)),
    ((32, "trunc"), (600, None)),
    ((0, "reset"), (700, "term")),
    ((64, None), (0, "reset")),
    ((128, None), (800, None)),
]
# 16 transitions go into a ring of 10 slots: the 10 newest stay (vector steps 4 to 9), slots 6..9 then
# 0..5, so windows run across the wrap. (env, t) -> (n-step reward sum, steps m, t of the window's
# last step, terminated, truncated), gamma 0.5, n 3:
EXPECT = {
    (0, 4): (8 + 0.5 * 16 + 0.25 * 32, 3, 6, False, True),  # ends truncated: bootstrap kept
    (1, 4): (400 + 0.5 * 500 + 0.25 * 600, 3, 6, False, False),  # a full window across the wrap
    (0, 5): (16 + 0.5 * 32, 2, 6, False, True),
    (1, 5): (500 + 0.5 * 600 + 0.25 * 700, 3, 7, True, False),  # ends terminated: bootstrap cut
    (0, 6): (32, 1, 6, False, True),
    (1, 6): (600 + 0.5 * 700, 2, 7, True, False),  # never into env 1's next episode (800)
    (1, 7): (700, 1, 7, True, False),
    (0, 8): (64 + 0.5 * 128, 2, 9, False, False),  # stops at the newest stored step, bootstraps
    (0, 9): (128, 1, 9, False, False),
    (1, 9): (800, 1, 9, False, False),
}


def obs_value(e: int, t: int, final: bool = False) -> float:
    return 1000.0 * e + t + (0.5 if final else 0.0)


def frame_of(v: float) -> np.ndarray:
    return np.full((2, 2), int(2 * v) % 256, dtype=np.uint8)


def stream(frames: bool) -> tuple[list[tuple[torch.Tensor, ...]], dict[tuple[int, int], Any]]:
    """SCRIPT as vector steps (obs, actions, rewards, next_obs, terminated, truncated, valid, env_done),
    observations (2, 1) values or (2, 4, 2, 2) frame stacks; and the next observation of each
    transition (env, t), to check the window's last one against."""
    steps, nexts = [], {}
    cur = [obs_value(0, 0), obs_value(1, 0)]
    stacks = [deque([frame_of(v)] * 4, maxlen=4) for v in cur]
    for t, row in enumerate(SCRIPT):
        obs, nxt, rew, term, trunc, valid = [], [], [], [], [], []
        for e, (r, end) in enumerate(row):
            before = np.stack(stacks[e])
            if end == "reset":
                v = obs_value(e, t + 1)
                stacks[e] = deque([frame_of(v)] * 4, maxlen=4)
            else:
                v = obs_value(e, t, final=True) if end in ("term", "trunc") else obs_value(e, t + 1)
                stacks[e].append(frame_of(v))
            after = np.stack(stacks[e])
            obs.append(before if frames else [cur[e]])
            nxt.append(after if frames else [v])
            if end != "reset":
                nexts[(e, t)] = nxt[-1]
            cur[e] = v
            rew.append(r)
            term.append(end == "term")
            trunc.append(end == "trunc")
            valid.append(end != "reset")
        dtype = torch.uint8 if frames else torch.float32
        steps.append(
            (
                torch.as_tensor(np.asarray(obs), dtype=dtype),
                torch.tensor([t, t]),
                torch.tensor(rew, dtype=torch.float32),
                torch.as_tensor(np.asarray(nxt), dtype=dtype),
                torch.tensor(term),
                torch.tensor(trunc),
                torch.tensor(valid),
                torch.tensor(term) | torch.tensor(trunc),
            )
        )
    return steps, nexts


def filled(kind: str, windows: bool = False) -> tuple[Any, dict[tuple[int, int], Any]]:
    frames = kind.startswith("frames")
    steps, nexts = stream(frames)
    if frames:
        cls: Any = PrioritizedFrameReplay if kind == "frames-per" else FrameReplay
        rb = cls(10, (4, 2, 2), 2, CPU, n_actions=16, n_step=N, gamma=GAMMA, windows=windows)
    else:
        cls = PrioritizedReplayBuffer if kind == "per" else ReplayBuffer
        rb = cls(
            10, (1,), torch.float32, (), torch.long, CPU, num_envs=2, n_step=N, gamma=GAMMA, windows=windows
        )
    for s in steps:
        rb.add(*s)
    assert rb.size == 10 and rb.pos == 6
    return rb, nexts


def key(batch_obs: torch.Tensor, j: int, frames: bool) -> tuple[int, int]:
    """(env, t) of sampled transition j, read from its observation."""
    if frames:
        fid = int(batch_obs[j, -1, 0, 0])
        v = fid / 2 if fid < 128 else (fid + 1792) / 2
    else:
        v = float(batch_obs[j, 0])
    return int(v // 1000), int(v % 1000)


def check(batch: Transitions, nexts: dict[tuple[int, int], Any], frames: bool) -> set[tuple[int, int]]:
    seen = set()
    assert batch.horizon is not None
    for j in range(batch.rewards.shape[0]):
        e, t = key(batch.obs, j, frames)
        ret, m, last, te, tr = EXPECT[(e, t)]
        assert float(batch.rewards[j]) == ret, (e, t)
        assert int(batch.horizon[j]) == m and int(batch.actions[j]) == t
        assert bool(batch.terminated[j]) == te and bool(batch.truncated[j]) == tr
        np.testing.assert_array_equal(batch.next_obs[j].numpy(), np.asarray(nexts[(e, last)]))
        # the discount the learner bootstraps with: gamma ** steps summed
        assert float(batch.discount(GAMMA)[j]) == GAMMA**m
        seen.add((e, t))
    return seen


@pytest.mark.parametrize("kind", ["plain", "per", "frames", "frames-per"])
def test_nstep_targets_built_at_sampling_by_hand(kind: str) -> None:
    rb, nexts = filled(kind)
    frames = kind.startswith("frames")
    idx = np.arange(10) if frames else torch.arange(10)
    assert check(rb.gather(idx), nexts, frames) == set(EXPECT)
    torch.manual_seed(0)
    b = rb.sample(64)
    assert check(b, nexts, frames) and b.indices is not None
    assert (b.weights is not None) == kind.endswith("per")


@pytest.mark.parametrize("windows", [False, True], ids=["nstep", "windows"])
def test_sample_many_is_the_batches_of_as_many_sample_calls(windows: bool) -> None:
    """The trainer gathers one boundary's batches in one pass (``sample_many``); each batch, every
    field, is bit for bit the one a call of ``sample`` after the one before draws."""
    rb, nexts = filled("plain", windows=windows)
    torch.manual_seed(5)
    one_by_one = [rb.sample(7) for _ in range(4)]
    torch.manual_seed(5)
    together = rb.sample_many(4, 7)
    assert len(together) == 4
    for want, got in zip(one_by_one, together, strict=True):
        for f in (
            "obs",
            "actions",
            "rewards",
            "next_obs",
            "terminated",
            "truncated",
            "horizon",
            "indices",
            "mask",
        ):
            a, b = getattr(want, f), getattr(got, f)
            assert (a is None) == (b is None), f
            if a is not None:
                torch.testing.assert_close(b, a, rtol=0, atol=0)
        assert got.gamma == want.gamma
        if not windows:
            assert check(got, nexts, frames=False)


@pytest.mark.parametrize("kind", ["plain", "frames"])
def test_window_batch_folds_into_the_same_nstep_batch(kind: str) -> None:
    """With ``windows`` a sample is the (B, n) window itself; folded with its own rewards it is the
    batch the replay builds without windows."""
    frames = kind == "frames"
    rb, _ = filled(kind)
    wb, _ = filled(kind, windows=True)
    idx = np.arange(10) if frames else torch.arange(10)
    want, got = rb.gather(idx), wb.gather(idx)
    assert got.mask is not None and got.mask.shape == (10, N) and got.obs.shape[:2] == (10, N)
    assert got.mask.sum(1).tolist() == want.horizon.long().tolist()  # type: ignore[union-attr]
    got.fold(got.rewards)
    assert got.mask is None
    for f in ("obs", "actions", "rewards", "next_obs", "terminated", "truncated", "horizon"):
        torch.testing.assert_close(getattr(got, f), getattr(want, f), rtol=0, atol=0)


def test_a_cut_stream_ends_the_window() -> None:
    """After a resume whose envs could not be restored the env's next transition starts a new
    episode: the window stops where a step does not start at the observation the one before ended
    at, and bootstraps there."""
    rb = ReplayBuffer(10, (1,), torch.float32, (), torch.long, CPU, num_envs=1, n_step=3, gamma=GAMMA)
    f = torch.zeros(1, dtype=torch.bool)
    rb.add(torch.tensor([[0.0]]), torch.tensor([0]), torch.tensor([1.0]), torch.tensor([[1.0]]), f, f)
    rb.add(torch.tensor([[50.0]]), torch.tensor([0]), torch.tensor([2.0]), torch.tensor([[51.0]]), f, f)
    b = rb.gather(torch.arange(2))
    assert b.rewards.tolist() == [1.0, 2.0] and b.next_obs[:, 0].tolist() == [1.0, 51.0]
    fr = FrameReplay(10, (4, 2, 2), 1, CPU, n_actions=4, n_step=3, gamma=GAMMA)
    stack = lambda v: torch.as_tensor(np.stack([frame_of(v)] * 4))[None]  # noqa: E731
    fr.add(stack(1), torch.tensor([0]), torch.tensor([1.0]), stack(2), f, f)
    fr.add(stack(50), torch.tensor([0]), torch.tensor([2.0]), stack(51), f, f)
    b = fr.gather(np.arange(2))
    assert b.rewards.tolist() == [1.0, 2.0] and b.horizon is not None and b.horizon.tolist() == [1.0, 1.0]
    np.testing.assert_array_equal(b.obs[1].numpy(), stack(50)[0].numpy())  # a new episode's stack


def test_windows_stop_at_the_newest_step_even_where_older_slots_would_follow() -> None:
    """An env whose observations cycle (0, 1, 2, 3, 0, ...): after the ring wraps, the slot after the
    newest transition holds an older one that starts where the newest ended; windows stop at the
    newest stored step all the same."""
    rb = ReplayBuffer(4, (1,), torch.float32, (), torch.long, CPU, num_envs=1, n_step=3, gamma=GAMMA)
    f = torch.tensor([False])
    for k in range(6):
        o, nxt = torch.tensor([[float(k % 4)]]), torch.tensor([[float((k + 1) % 4)]])
        rb.add(o, torch.tensor([k]), torch.tensor([2.0**k]), nxt, f, f)
    b = rb.gather(torch.arange(4))  # slots hold writes 4, 5, 2, 3; the newest is slot 1
    assert b.actions.tolist() == [4, 5, 2, 3]
    assert b.rewards.tolist() == [16 + 0.5 * 32, 32.0, 4 + 0.5 * 8 + 0.25 * 16, 8 + 0.5 * 16 + 0.25 * 32]
    assert b.horizon is not None and b.horizon.tolist() == [2.0, 1.0, 3.0, 3.0]


@pytest.mark.parametrize("windows", [False, True])
def test_frame_replay_keeps_box_actions(windows: bool) -> None:
    """Box actions on pixels (ALE's continuous joystick): stored as float32 of their shape, given back
    as they were stored, 1-step and per-step windows alike; each costs 4 bytes a component."""
    fr = FrameReplay(
        10, (4, 2, 2), 1, CPU, n_actions=1, n_step=2, gamma=GAMMA, windows=windows, action_shape=(3,)
    )
    f = torch.tensor([False])
    acts = [torch.tensor([[0.25 * v, -0.5, 1.5 + v]]) for v in range(3)]
    for v in range(3):
        stack = torch.as_tensor(np.stack([frame_of(max(v - 3 + i, 0)) for i in range(4)]))[None]
        nxt = torch.as_tensor(np.stack([frame_of(max(v - 2 + i, 0)) for i in range(4)]))[None]
        fr.add(stack, acts[v], torch.tensor([1.0]), nxt, f, f)
    b = fr.gather(np.arange(3))
    assert b.actions.dtype == torch.float32
    want = torch.cat(acts)
    if windows:  # (B, n, 3): each row's window of 2, the last step's window cut at the newest step
        assert b.actions.shape == (3, 2, 3)
        torch.testing.assert_close(b.actions[:, 0], want, rtol=0, atol=0)
        torch.testing.assert_close(b.actions[:2, 1], want[1:], rtol=0, atol=0)
    else:
        torch.testing.assert_close(b.actions, want, rtol=0, atol=0)
    discrete = FrameReplay(10, (4, 2, 2), 1, CPU, n_actions=4)
    assert fr.bytes_per_transition() == discrete.bytes_per_transition() + (12 - 2)


@pytest.mark.parametrize("kind", ["plain", "frames"])
def test_a_lost_life_ends_the_window_though_the_game_goes_on(kind: str) -> None:
    """Atari's life-loss termination: the env's stream (and the frame replay's episode) runs on
    across it, so only the terminated flag stops the window there."""
    f, t = torch.tensor([False]), torch.tensor([True])
    if kind == "frames":
        rb: Any = FrameReplay(10, (4, 2, 2), 1, CPU, n_actions=4, n_step=3, gamma=GAMMA)
        obs = lambda v: torch.as_tensor(np.stack([frame_of(max(v - 3 + i, 0)) for i in range(4)]))[None]  # noqa: E731
    else:
        rb = ReplayBuffer(10, (1,), torch.float32, (), torch.long, CPU, num_envs=1, n_step=3, gamma=GAMMA)
        obs = lambda v: torch.tensor([[float(v)]])  # noqa: E731
    for v, r in enumerate([1.0, 2.0, 4.0, 8.0]):
        rb.add(obs(v), torch.tensor([0]), torch.tensor([r]), obs(v + 1), t if v == 1 else f, f, t, f)
    b = rb.gather(np.arange(4) if kind == "frames" else torch.arange(4))
    assert b.rewards.tolist() == [1 + 0.5 * 2, 2.0, 4 + 0.5 * 8, 8.0]
    assert b.terminated.tolist() == [1.0, 1.0, 0.0, 0.0] and b.horizon is not None
    assert b.horizon.tolist() == [2.0, 1.0, 2.0, 1.0]


def test_frame_replay_closes_an_episode_that_ends_on_a_fire_step() -> None:
    """A game may end on the FIRE step after a lost life (not a transition); the next episode's
    stacks then start from its own first frame, not from the old episode's frames."""
    fr = FrameReplay(20, (4, 2, 2), 1, CPU, n_actions=4)
    yes, no = torch.tensor([True]), torch.tensor([False])

    def stack(*vs: float) -> torch.Tensor:
        return torch.as_tensor(np.stack([frame_of(v) for v in vs]))[None]

    a, r = torch.tensor([0]), torch.tensor([0.0])
    fr.add(stack(1, 1, 1, 1), a, r, stack(1, 1, 1, 2), yes, no, yes, no)  # a lost life
    fr.add(stack(1, 1, 1, 2), a, r, stack(1, 1, 2, 3), no, yes, no, yes)  # FIRE, the time limit ends it
    fr.add(stack(1, 1, 2, 3), a, r, stack(9, 9, 9, 9), no, no, no, no)  # the autoreset step
    fr.add(stack(9, 9, 9, 9), a, r, stack(9, 9, 9, 10), no, no, yes, no)
    b = fr.gather(np.arange(fr.size))
    np.testing.assert_array_equal(b.obs[1].numpy(), stack(9, 9, 9, 9)[0].numpy())
    np.testing.assert_array_equal(b.next_obs[1].numpy(), stack(9, 9, 9, 10)[0].numpy())


def test_prioritized_frame_replay_samples_by_priority_and_resumes() -> None:
    rb, nexts = filled("frames-per")
    assert isinstance(rb, PrioritizedFrameReplay)
    rb.update_priorities(torch.arange(10), torch.tensor([1.0] * 9 + [1e6]))
    torch.manual_seed(0)
    b = rb.sample(32)
    assert b.indices is not None and b.weights is not None
    assert (b.indices == 9).float().mean() > 0.9  # slot 9 holds ~99% of the priority mass
    check(b, nexts, frames=True)
    w = b.weights[b.indices != 9]
    assert bool((w == 1.0).all())  # the rare slots get the largest weight, normalised to 1
    again = PrioritizedFrameReplay(10, (4, 2, 2), 2, CPU, n_actions=16, n_step=N, gamma=GAMMA)
    again.load(rb.arrays(), rb.position())
    np.testing.assert_array_equal(again.tree.get(np.arange(10)), rb.tree.get(np.arange(10)))
    assert again.max_priority == rb.max_priority
    plain = FrameReplay(10, (4, 2, 2), 2, CPU, n_actions=16)
    assert rb.bytes_per_transition() == plain.bytes_per_transition() + rb.tree.tree.nbytes / 10


# --- intrinsic rewards combined per step inside the n-step sum ---------------------------------


def test_combined_nstep_reward_by_hand() -> None:
    """r_t = r_ext,t + coef * r_int,t / scale at each step of the window, then the discounted sum;
    the ring has wrapped, and the windows end truncated, terminated and at the newest step."""
    rb, _ = filled("plain", windows=True)
    space = gym.spaces.Box(-1e4, 1e4, (1,))
    module = ObsReward(NoIntrinsicConfig(), space, gym.spaces.Discrete(16))
    cfg = parse_intrinsic({"name": "curiosity", "coef": 0.5, "gamma": 0.5})
    stage = IntrinsicStage(module, cfg, IntrinsicReturnNormalizer(1, 0.5, True), num_envs=1)
    one = torch.ones(1, dtype=torch.bool)
    z = torch.zeros(1, dtype=torch.bool)
    step = Step(
        torch.zeros(1, 1), torch.zeros(1), {}, torch.zeros(1), z, z, torch.full((1, 1), 2.0), one, True
    )
    stage.defer(step)
    flushed = stage.flush()
    assert flushed is not None and flushed.tolist() == [[2.0]]  # the normaliser has seen one return, 2
    # RunningMeanStd from (mean 0, var 1, count 1e-4) updated with one return, 2: its sqrt(var + 1e-8)
    total = 1 + 1e-4
    s = ((1e-4 + 4 * 1e-4 / total) / total + 1e-8) ** 0.5
    assert float(stage.scale()) == pytest.approx(s, rel=1e-6)
    rows = [(0, 4), (1, 4), (1, 5), (0, 8)]
    slot = {(0, 4): 6, (1, 4): 7, (1, 5): 9, (0, 8): 3}  # where the stream put them
    batch = rb.gather(torch.tensor([slot[k] for k in rows]))
    terms = stage.sampled(batch, None, None, progress_remaining=1.0)
    c = lambda ext, nxt: ext + 0.5 * nxt / s  # noqa: E731  (per-step combined reward)
    want = [
        # env 0 from t4: steps t4, t5, t6 (truncated; the final observation 6.5)
        c(8, 5) + 0.5 * c(16, 6) + 0.25 * c(32, 6.5),
        # env 1 from t4, across the wrap: t4, t5, t6
        c(400, 1005) + 0.5 * c(500, 1006) + 0.25 * c(600, 1007),
        # env 1 from t5: t5, t6, t7 (terminated; final observation 1007.5)
        c(500, 1006) + 0.5 * c(600, 1007) + 0.25 * c(700, 1007.5),
        # env 0 from t8: t8, t9, then the newest stored step ends it
        c(64, 9) + 0.5 * c(128, 10),
    ]
    torch.testing.assert_close(batch.rewards, torch.tensor(want, dtype=torch.float32), rtol=1e-6, atol=1e-4)
    assert batch.horizon is not None and batch.horizon.tolist() == [3.0, 3.0, 3.0, 2.0]
    assert batch.terminated.tolist() == [0.0, 0.0, 1.0, 0.0] and batch.truncated.tolist() == [
        1.0,
        0.0,
        0.0,
        0.0,
    ]
    assert batch.next_obs[:, 0].tolist() == [6.5, 1007.0, 1007.5, 10.0]
    assert batch.obs[:, 0].tolist() == [4.0, 1004.0, 1005.0, 8.0] and batch.actions.tolist() == [4, 4, 5, 8]
    assert batch.mask is None  # folded: the learner gets an ordinary n-step batch
    # the raw intrinsic n-step sums, and the module learned from the 4 sampled transitions only
    assert batch.intrinsic is not None
    torch.testing.assert_close(
        batch.intrinsic, torch.tensor([5 + 3 + 1.625, 1005 + 503 + 251.75, 1006 + 503.5 + 251.875, 9 + 5.0])
    )
    assert terms["im_loss_seen"] == 4.0 and terms["im_obs_sum"] == 4 + 1004 + 1005 + 8
    assert terms["im_reward_mean"] == pytest.approx(
        np.mean([5, 6, 6.5, 1005, 1006, 1007, 1006, 1007, 1007.5, 9, 10])
    )
