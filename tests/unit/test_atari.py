"""Atari: the two env paths agree, stacks are ordered and padded, the frame replay never mixes
episodes and fits its memory budget, rewards are clipped for learning only."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rlstudy.config.schema import EnvConfig
from rlstudy.data.frames import FrameReplay
from rlstudy.envs.factory import make_vec_env
from rlstudy.errors import RLStudyError
from rlstudy.train.collect import Collector

PLAIN = {"sticky_actions": 0.0, "noop_max": 0}


def pair(game: str, **atari) -> tuple:
    cfgs = [
        EnvConfig(id=game, vectorization=v, atari={**PLAIN, **atari}, max_episode_steps=120)
        for v in ("vector_entry_point", "sync")
    ]
    return tuple(make_vec_env(c, seed=0) for c in cfgs)


@pytest.mark.parametrize(("game", "fire"), [("ALE/SpaceInvaders-v5", True), ("ALE/Breakout-v5", False)])
def test_fast_and_gymnasium_paths_give_identical_observations(game: str, fire: bool) -> None:
    fast, slow = pair(game, fire_reset=fire)
    assert type(fast).__name__ == "FirstFramePadding" and type(slow).__name__ == "SyncVectorEnv"
    o1, _ = fast.reset(seed=0)
    o2, _ = slow.reset(seed=0)
    np.testing.assert_array_equal(o1, o2)
    ends = 0
    for t in range(300):  # crosses two time-limit truncations and their resets
        a = np.array([t % fast.single_action_space.n])
        x1, x2 = fast.step(a), slow.step(a)
        np.testing.assert_array_equal(x1[0], x2[0])
        assert float(x1[1][0]) == float(x2[1][0])
        assert bool(x1[2][0]) == bool(x2[2][0]) and bool(x1[3][0]) == bool(x2[3][0])
        ends += int(x1[2][0] or x1[3][0])
    assert ends >= 2


@pytest.mark.parametrize("path", ["vector_entry_point", "sync"])
def test_frame_stack_order_and_reset_padding(path: str) -> None:
    envs = make_vec_env(EnvConfig(id="ALE/Breakout-v5", vectorization=path, atari=PLAIN), seed=0)
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (1, 4, 84, 84) and obs.dtype == np.uint8
    first = obs[0, -1].copy()
    for k in range(4):
        np.testing.assert_array_equal(obs[0, k], first)  # every slot holds the first frame
    frames = [first]
    for _ in range(5):
        obs, *_ = envs.step(np.array([1]))  # FIRE launches the ball: frames change
        frames.append(obs[0, -1].copy())
        expect = [frames[max(len(frames) - 4 + k, 0)] for k in range(4)]  # oldest to newest
        for k in range(4):
            np.testing.assert_array_equal(obs[0, k], expect[k])
    assert not np.array_equal(frames[0], frames[-1])


def synthetic_stream(n_envs: int, steps: int, seed: int = 0):
    """Stacks of 4 frames whose pixels encode (env, episode, t), with episodes of random length."""
    rng = np.random.default_rng(seed)

    def frame(e: int, ep: int, t: int) -> np.ndarray:
        return np.full((84, 84), (e * 50 + ep * 7 + t) % 251, dtype=np.uint8) + np.eye(84, dtype=np.uint8) * (
            t % 3
        )

    def stack(e: int, ep: int, t: int) -> np.ndarray:
        return np.stack([frame(e, ep, max(t - 3 + k, 0)) for k in range(4)])

    ep = [0] * n_envs
    t = [0] * n_envs
    length = [int(rng.integers(2, 9)) for _ in range(n_envs)]
    for _ in range(steps):
        batch = []
        for e in range(n_envs):
            done = t[e] + 1 >= length[e]
            term, trunc = (done and ep[e] % 2 == 0), (done and ep[e] % 2 == 1)
            batch.append((e, stack(e, ep[e], t[e]), stack(e, ep[e], t[e] + 1), term, trunc))
            if done:
                ep[e] += 1
                t[e] = 0
                length[e] = int(rng.integers(2, 9))
            else:
                t[e] += 1
        yield batch


def test_frame_replay_rebuilds_exact_stacks_and_never_mixes_episodes() -> None:
    rb = FrameReplay(400, (4, 84, 84), 3, torch.device("cpu"), n_actions=6)
    reference = {}
    for batch in synthetic_stream(3, 300):
        e = np.array([b[0] for b in batch])
        obs = torch.as_tensor(np.stack([b[1] for b in batch]))
        nxt = torch.as_tensor(np.stack([b[2] for b in batch]))
        term = torch.tensor([b[3] for b in batch])
        trunc = torch.tensor([b[4] for b in batch])
        slots = [(rb.pos + j) % rb.capacity for j in range(len(batch))]
        assert list(e) == list(range(3))  # one row per env, in env order
        valid = torch.ones(len(batch), dtype=torch.bool)
        rb.add(obs, torch.arange(len(batch)), torch.ones(len(batch)), nxt, term, trunc, valid, term | trunc)
        for j, s in enumerate(slots):
            reference[s] = (batch[j][1], batch[j][2], batch[j][3], batch[j][4])
    assert rb.size == 400
    torch.manual_seed(0)
    for _ in range(20):
        b = rb.sample(64)
        assert b.indices is not None
        for j, s in enumerate(b.indices.tolist()):
            o, n, te, tr = reference[s]
            np.testing.assert_array_equal(b.obs[j].numpy(), o)
            np.testing.assert_array_equal(b.next_obs[j].numpy(), n)
            assert bool(b.terminated[j]) == te and bool(b.truncated[j]) == tr


def test_frame_replay_stacks_go_on_across_a_lost_life() -> None:
    """Defect 3 of the correctness review: with a lost life reported as terminated, the frame replay
    closed its episode there and rebuilt the next stacks from the newest frame repeated ([6,6,6,6])
    while the agent acted on the real stack ([3,4,5,6]). The replay follows the env's own episode
    ends; a FIRE step after the lost life (not a transition) still moves the frames on."""

    def frame(t: int) -> np.ndarray:
        return np.full((1, 84, 84), t, dtype=np.uint8)

    def stack(t: int) -> torch.Tensor:
        return torch.as_tensor(np.concatenate([frame(max(t - 3 + k, 0)) for k in range(4)]))[None]

    rb = FrameReplay(100, (4, 84, 84), 1, torch.device("cpu"), n_actions=6)
    no, yes = torch.tensor([False]), torch.tensor([True])
    for t in range(12):
        life_lost = t == 5  # the step from frame 5 to 6 loses a life; the game goes on
        fire = t == 6  # the step after it presses FIRE for the agent: not a transition
        rb.add(stack(t), torch.tensor([0]), torch.zeros(1), stack(t + 1), yes if life_lost else no, no,
               no if fire else yes, no)  # fmt: skip
    assert rb.size == 11
    batch = rb.gather(np.arange(rb.size))
    # slot 5: the step that lost the life; slot 6: the first after FIRE, acting on stack 7
    for slot, t in zip([5, 6, 7, 8], [5, 7, 8, 9], strict=True):
        np.testing.assert_array_equal(batch.obs[slot].numpy(), stack(t)[0].numpy())
        np.testing.assert_array_equal(batch.next_obs[slot].numpy(), stack(t + 1)[0].numpy())
    assert bool(batch.terminated[5]) and not bool(batch.terminated[6])


def test_frame_replay_memory_per_transition() -> None:
    rb = FrameReplay(50_000, (4, 84, 84), 8, torch.device("cpu"), n_actions=18)
    per = rb.bytes_per_transition()
    assert per <= 1.02 * 84 * 84, per
    with pytest.raises(RLStudyError, match=r"needs about [0-9.]+ GiB .* lower algo.buffer_size"):
        FrameReplay(200_000_000, (4, 84, 84), 1, torch.device("cpu"), n_actions=18)


def test_clipped_training_reward_and_raw_episode_score() -> None:
    cfg = EnvConfig(id="ALE/SpaceInvaders-v5", vectorization="sync", atari={**PLAIN, "frame_skip": 4})
    envs = make_vec_env(cfg, seed=0)
    c = Collector(
        envs,
        torch.device("cpu"),
        seed=0,
        env_actions=lambda a: a.numpy(),
        clip_reward=True,
        life_loss_terminal=True,
    )
    rng = np.random.default_rng(0)
    raw_sum, learn_sum, positives, life_terms, episodes = 0.0, 0.0, 0, 0, []
    plain = make_vec_env(cfg, seed=0)
    plain.reset(seed=0)
    while not episodes:
        a = torch.tensor([int(rng.integers(0, 6))])
        s = c.step(lambda obs, a=a: (a, {}))
        _, r, term, trunc, _ = plain.step(a.numpy())  # the same game, raw rewards
        if bool(s.valid[0]):
            raw_sum += float(r[0])
            positives += int(r[0] > 0)
            learn_sum += float(s.rewards[0])
            life_terms += int(s.terminated[0]) and not bool(term[0])
        episodes += s.episodes
    ep = episodes[0]
    assert ep.ret == raw_sum > learn_sum > 0  # the logged score is raw; the learner saw sign(r)
    assert learn_sum == positives  # each scoring step (10 to 200 points) counts +1 for the learner
    assert life_terms == 2  # Space Invaders: 3 lives, two lost before the game is over


@pytest.mark.parametrize("vectorization", ["vector_entry_point", "sync"])
def test_fire_is_pressed_after_a_lost_life_in_games_that_wait_for_it(vectorization: str) -> None:
    """Defect 7 of the correctness review: FIRE was pressed at real resets only, so with life loss as
    a training termination a Breakout agent that never chose FIRE stalled after its first lost life
    until the frame cap. Now the collector presses it once after each lost life, on both env paths:
    an always-NOOP policy loses all five lives and ends the game. The FIRE step counts as a game step
    and is not a transition (valid False)."""
    cfg = EnvConfig(id="ALE/Breakout-v5", vectorization=vectorization, atari=PLAIN, max_episode_steps=5000)
    envs = make_vec_env(cfg, seed=0)
    c = Collector(
        envs,
        torch.device("cpu"),
        seed=0,
        env_actions=lambda a: a.numpy(),
        life_loss_terminal=True,
        fire_after_life_loss=True,
    )
    noop = torch.zeros(1, dtype=torch.long)
    lost, fired, steps, episodes = 0, 0, 0, []
    after_loss = False
    while not episodes:
        s = c.step(lambda obs: (noop, {}))
        steps += 1
        if after_loss:  # the step after a lost life: FIRE, not a learning transition
            assert int(s.actions[0]) == 1 and not bool(s.valid[0])
            fired += 1
        elif not bool(s.env_done[0]):
            assert int(s.actions[0]) == 0
        after_loss = bool(s.terminated[0]) and not bool(s.env_done[0])
        lost += int(bool(s.terminated[0]))
        episodes = s.episodes
    assert lost == 5 and fired == 4  # the fifth life lost is game over: no FIRE after it
    assert episodes[0].length == steps < 5000  # FIRE steps count in the game's length
