"""Prioritised replay, n-step returns and noisy layers against hand-computed values (the n-step targets
of each replay kind: ``test_nstep_replay.py``)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rlstudy.algos.dqn import NoisyLinear
from rlstudy.data.replay import PrioritizedReplayBuffer, SumTree


def test_sum_tree_prefix_search() -> None:
    t = SumTree(5)
    t.set(np.arange(5), np.array([1.0, 2.0, 3.0, 4.0, 0.0]))
    assert t.total == 10.0
    np.testing.assert_array_equal(
        t.find(np.array([0.0, 0.99, 1.0, 2.5, 3.0, 5.99, 6.0, 9.99])), [0, 0, 1, 1, 2, 2, 3, 3]
    )
    t.set(np.array([1]), np.array([7.0]))
    assert t.total == 15.0 and t.find(np.array([7.9]))[0] == 1


def make_per(alpha: float = 1.0, beta: float = 1.0) -> PrioritizedReplayBuffer:
    rb = PrioritizedReplayBuffer(
        8, (1,), torch.float32, (), torch.long, torch.device("cpu"), alpha=alpha, beta=beta, eps=0.0
    )
    z = torch.zeros(4)
    rb.add(torch.arange(4.0).view(4, 1), z.long(), z, z.view(4, 1), z, z)
    rb.update_priorities(torch.arange(4), torch.tensor([1.0, 2.0, 3.0, 4.0]))
    return rb


def test_prioritized_sampling_frequencies_and_weights() -> None:
    torch.manual_seed(0)
    rb = make_per()
    counts = np.zeros(4)
    for _ in range(500):
        b = rb.sample(10)
        assert b.indices is not None and b.weights is not None
        idx = b.indices.numpy()
        np.add.at(counts, idx, 1)
        # w_i = (N * P(i))^-beta / max over the batch, P(i) = p_i / sum p
        p = np.array([1.0, 2.0, 3.0, 4.0])[idx] / 10.0
        w = (4 * p) ** -1.0
        np.testing.assert_allclose(b.weights.numpy(), w / w.max(), rtol=1e-6)
    np.testing.assert_allclose(counts / counts.sum(), [0.1, 0.2, 0.3, 0.4], atol=0.01)


def test_prioritized_alpha_and_new_transitions_get_max_priority() -> None:
    rb = make_per(alpha=0.5)
    np.testing.assert_allclose(rb.tree.get(np.arange(4)), np.sqrt([1.0, 2.0, 3.0, 4.0]))
    z = torch.zeros(1)
    rb.add(torch.ones(1, 1), z.long(), z, z.view(1, 1), z, z)
    assert rb.tree.get(np.array([4]))[0] == pytest.approx(np.sqrt(4.0))


def test_noisy_linear_formula_and_resampling() -> None:
    torch.manual_seed(0)
    layer = NoisyLinear(3, 2, 0.5)
    x = torch.randn(4, 3)
    expect = x @ (layer.mu_w + layer.sigma_w * layer.eps_w).T + layer.mu_b + layer.sigma_b * layer.eps_b
    torch.testing.assert_close(layer(x), expect)
    before = layer.eps_w.clone()
    layer.resample()
    assert not torch.equal(before, layer.eps_w)
    # factorised: eps_w is an outer product (rank 1)
    assert torch.linalg.matrix_rank(layer.eps_w) == 1


@pytest.mark.parametrize("algo", ["sac", "td3", "ddpg"])
def test_nstep_returns_reach_the_continuous_learners(algo: str, tmp_path) -> None:
    """n_step is an option of every off-policy learner: the replay builds 3-step targets when sampled."""
    import rlstudy

    agent = rlstudy.create(
        algo,
        "Pendulum-v1",
        seed=0,
        run_dir=tmp_path / "run",
        quiet=True,
        total_steps=50,
        overrides=[
            "algo.n_step=3",
            "algo.gamma=0.5",
            "algo.learning_starts=1000",
            "train.eval_every=null",
            "env.num_envs=1",  # the checks below read one env's stream in order
        ],
    )
    agent.train()
    rb = agent.trainer.replay
    k = rb.size
    assert k > 0
    b = rb.gather(torch.arange(k))
    # Pendulum never terminates inside 50 steps: 3 steps each, but the newest two stop at the newest
    assert b.horizon is not None and b.horizon.tolist() == [3.0] * (k - 2) + [2.0, 1.0]
    # the next obs of sampled transition i is the obs of stored transition i + 3 (one env, in order)
    torch.testing.assert_close(b.next_obs[: k - 3], rb.obs[3:k])
    # Pendulum's reward from the obs acted on and the torque: -(theta^2 + 0.1 thetadot^2 + 0.001 u^2)
    cos, sin, thdot = rb.obs[:k].double().unbind(-1)
    u = torch.as_tensor(agent.algo.env_actions(rb.actions[:k]), dtype=torch.float64).reshape(-1).clamp(-2, 2)
    r = -(torch.atan2(sin, cos) ** 2 + 0.1 * thdot**2 + 0.001 * u**2)
    torch.testing.assert_close(rb.rewards[:k].double(), r, rtol=1e-4, atol=1e-4)  # stored: 1-step
    expected = r[: k - 2] + 0.5 * r[1 : k - 1] + 0.25 * r[2:k]
    torch.testing.assert_close(b.rewards[: k - 2].double(), expected, rtol=1e-4, atol=1e-4)
    agent.close()


def test_dqn_trains_with_nstep_and_prioritized_replay_on_the_frame_replay(tmp_path) -> None:
    """Pixels keep their frames-once replay with Rainbow's n-step returns and prioritised replay:
    priorities per stored slot, 3-step targets built when sampled."""
    import rlstudy
    from rlstudy.data.frames import PrioritizedFrameReplay

    agent = rlstudy.create(
        "dqn",
        "ALE/Pong-v5",
        seed=0,
        run_dir=tmp_path / "run",
        quiet=True,
        total_steps=96,
        overrides=[
            "log.tensorboard=false",
            "train.eval_every=null",
            "env.vectorization=sync",
            "env.num_envs=2",
            "train.torch_threads=2",
            "algo.learning_starts=32",
            "algo.batch_size=8",
            "algo.buffer_size=500",
            "algo.train_freq=8",
            "algo.n_step=3",
            "algo.prioritized=true",
        ],
    )
    horizons: list[torch.Tensor] = []
    update = agent.algo.update

    def spy(batch):  # type: ignore[no-untyped-def]
        assert batch.weights is not None and batch.indices is not None and batch.obs.dtype == torch.uint8
        horizons.append(batch.horizon.clone())
        return update(batch)

    agent.algo.update = spy  # type: ignore[method-assign]
    before = [p.detach().clone() for p in agent.algo.modules()["q"].parameters()]
    agent.train()
    rb = agent._trainer.replay
    assert isinstance(rb, PrioritizedFrameReplay) and rb.size == 96
    priorities = rb.tree.get(np.arange(rb.size))
    assert len(np.unique(priorities)) > 8  # TD errors replaced the initial (largest) priority
    h = torch.cat(horizons)
    assert len(horizons) == 8 and set(h.tolist()) <= {1.0, 2.0, 3.0} and bool((h == 3).any())
    after = list(agent.algo.modules()["q"].parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after, strict=True))
    agent.close()
