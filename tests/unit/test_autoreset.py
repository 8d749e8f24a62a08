"""With next-step autoreset, no stored transition may join the end of one episode to the next."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch

from rlstudy.config.schema import EnvConfig
from rlstudy.data.replay import ReplayBuffer
from rlstudy.envs.factory import make_vec_env
from rlstudy.train.collect import Collector


def policy(obs: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    return torch.zeros(obs.shape[0], dtype=torch.long), {}


def make_collector(n: int = 3) -> Collector:
    envs = make_vec_env(EnvConfig(id="rlstudy/Counter-v0", num_envs=n), seed=0)
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    return Collector(envs, torch.device("cpu"), seed=0, env_actions=lambda a: a.numpy())


def test_valid_steps_never_cross_episodes() -> None:
    c = make_collector()
    saw_invalid = saw_term = saw_trunc = 0
    for _ in range(300):
        s = c.step(policy)
        obs, nxt = s.obs[:, 0].numpy(), s.next_obs[:, 0].numpy()
        valid = s.valid.numpy()
        # a valid transition goes from counter k to k+1 within one episode
        np.testing.assert_array_equal(nxt[valid], obs[valid] + 1)
        # the reset step (invalid) is exactly the one whose next obs starts a new episode
        assert np.all(nxt[~valid] % 1000 == 0)
        saw_invalid += int((~valid).sum())
        saw_term += int(s.terminated.sum())
        saw_trunc += int(s.truncated.sum())
        assert not (s.terminated | s.truncated)[~s.valid].any()
    assert saw_invalid > 50 and saw_term > 20 and saw_trunc > 20


def test_episode_returns_and_lengths_match_the_counter() -> None:
    c = make_collector(2)
    episodes = []
    for _ in range(200):
        s = c.step(policy)
        for ep in s.episodes:
            episodes.append(ep)
            # the final observation of an episode is its length (t counts from 0 at reset)
            assert s.next_obs[ep.env, 0].item() % 1000 == ep.length
    assert len(episodes) > 40
    assert all(3 <= ep.length <= 7 and ep.ret == ep.length for ep in episodes)


def test_replay_holds_only_within_episode_transitions() -> None:
    c = make_collector()
    rb = ReplayBuffer(10_000, (1,), torch.float32, (), torch.long, torch.device("cpu"))
    for _ in range(400):
        s = c.step(policy)
        v = s.valid
        rb.add(s.obs[v], s.actions[v], s.rewards[v], s.next_obs[v], s.terminated[v], s.truncated[v])
    n = rb.size
    assert n > 900
    np.testing.assert_array_equal(rb.next_obs[:n, 0].numpy(), rb.obs[:n, 0].numpy() + 1)
    # the final transition of each episode keeps its final observation and its flags apart
    ends = (rb.terminated[:n] + rb.truncated[:n]) > 0
    assert ends.sum() > 100
    assert (rb.terminated[:n] * rb.truncated[:n]).sum() == 0
