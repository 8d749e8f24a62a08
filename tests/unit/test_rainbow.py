"""Prioritised replay, n-step transitions and noisy layers against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rlstudy.algos.dqn import NoisyLinear
from rlstudy.data.nstep import NStepAccumulator
from rlstudy.data.replay import PrioritizedReplay, SumTree
from rlstudy.returns import nstep


def test_sum_tree_prefix_search() -> None:
    t = SumTree(5)
    t.set(np.arange(5), np.array([1.0, 2.0, 3.0, 4.0, 0.0]))
    assert t.total == 10.0
    np.testing.assert_array_equal(
        t.find(np.array([0.0, 0.99, 1.0, 2.5, 3.0, 5.99, 6.0, 9.99])), [0, 0, 1, 1, 2, 2, 3, 3]
    )
    t.set(np.array([1]), np.array([7.0]))
    assert t.total == 15.0 and t.find(np.array([7.9]))[0] == 1


def make_per(alpha: float = 1.0, beta: float = 1.0) -> PrioritizedReplay:
    rb = PrioritizedReplay(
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


def test_nstep_accumulator_matches_nstep_returns() -> None:
    gamma, n = 0.9, 3
    T = 9
    rewards = torch.tensor([[1.0], [2.0], [3.0], [4.0], [5.0], [6.0], [7.0], [8.0], [9.0]])
    term = torch.zeros(T, 1, dtype=torch.bool)
    trunc = torch.zeros(T, 1, dtype=torch.bool)
    term[3, 0] = True  # episode 1: steps 0..3 end by termination
    trunc[6, 0] = True  # episode 2: steps 4..6 end by truncation; steps 7, 8 continue
    acc = NStepAccumulator(n, gamma, 1)
    got = []
    obs = torch.arange(T + 1, dtype=torch.float32).view(-1, 1, 1)
    for t in range(T):
        out = acc.add(
            obs[t], torch.zeros(1), rewards[t], obs[t + 1], term[t], trunc[t], torch.ones(1, dtype=torch.bool)
        )
        if out is not None:
            for i in range(out["obs"].shape[0]):
                got.append(
                    (
                        int(out["obs"][i, 0]),
                        float(out["rewards"][i]),
                        int(out["next_obs"][i, 0]),
                        bool(out["terminated"][i]),
                        int(out["horizon"][i]),
                    )
                )
    got.sort()
    # with V = 0 the n-step return is the discounted reward sum up to the horizon
    expect_r = nstep(rewards, torch.zeros(T, 1), term, trunc, gamma, n)[:, 0]
    horizons = {0: 3, 1: 3, 2: 2, 3: 1, 4: 3, 5: 2, 6: 1}
    assert [g[0] for g in got] == list(range(7))  # steps 7 and 8 are still in flight
    for s, r, nxt, te, h in got:
        assert h == horizons[s] and nxt == s + h
        assert r == pytest.approx(float(expect_r[s]))
        # the bootstrap state s+h is terminal only for the steps whose horizon reaches the termination
        assert te == (1 <= s <= 3)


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
    """n_step is an option of every off-policy learner: the replay stores 3-step targets."""
    import rlstudy

    agent = rlstudy.create(
        algo,
        "Pendulum-v1",
        seed=0,
        run_dir=tmp_path / "run",
        quiet=True,
        total_steps=50,
        overrides=["algo.n_step=3", "algo.gamma=0.5", "algo.learning_starts=1000", "train.eval_every=null"],
    )
    agent.train()
    rb = agent.trainer.replay
    k = rb.size
    assert k > 0 and torch.all(rb.horizon[:k] == 3)  # Pendulum never terminates inside 50 steps
    # the next obs of stored transition i is the obs of stored transition i + 3 (one env, in order)
    torch.testing.assert_close(rb.next_obs[: k - 3], rb.obs[3:k])
    # Pendulum's reward from the obs acted on and the torque: -(theta^2 + 0.1 thetadot^2 + 0.001 u^2)
    cos, sin, thdot = rb.obs[:k].double().unbind(-1)
    u = torch.as_tensor(agent.algo.env_actions(rb.actions[:k]), dtype=torch.float64).reshape(-1).clamp(-2, 2)
    r = -(torch.atan2(sin, cos) ** 2 + 0.1 * thdot**2 + 0.001 * u**2)
    expected = r[: k - 2] + 0.5 * r[1 : k - 1] + 0.25 * r[2:k]
    torch.testing.assert_close(rb.rewards[: k - 2].double(), expected, rtol=1e-4, atol=1e-4)
    agent.close()
