"""GAE, n-step and discounted returns against values worked out by hand."""

from __future__ import annotations

import pytest
import torch

from rlstudy.returns import discounted, gae, nstep

G = 0.9
L = 0.5


def col(*xs: float) -> torch.Tensor:
    return torch.tensor(xs, dtype=torch.float32).unsqueeze(1)  # (T, 1)


def flags(*xs: int) -> torch.Tensor:
    return torch.tensor(xs, dtype=torch.bool).unsqueeze(1)


def test_gae_no_episode_end() -> None:
    r, v, nv = col(1, 2, 3), col(0.5, 1.0, 1.5), col(1.0, 1.5, 2.0)
    adv, ret = gae(r, v, nv, flags(0, 0, 0), flags(0, 0, 0), G, L)
    d2 = 3 + 0.9 * 2.0 - 1.5  # 3.3
    d1 = 2 + 0.9 * 1.5 - 1.0  # 2.35
    d0 = 1 + 0.9 * 1.0 - 0.5  # 1.4
    a2 = d2
    a1 = d1 + 0.45 * a2
    a0 = d0 + 0.45 * a1
    torch.testing.assert_close(adv, col(a0, a1, a2))
    torch.testing.assert_close(ret, col(a0, a1, a2) + v)


def test_gae_terminated_neither_bootstraps_nor_carries() -> None:
    r, v, nv = col(1, 2, 3), col(0.5, 1.0, 1.5), col(1.0, 9.0, 2.0)
    adv, _ = gae(r, v, nv, flags(0, 1, 0), flags(0, 0, 0), G, L)
    a2 = 3 + 0.9 * 2.0 - 1.5
    a1 = 2 - 1.0  # terminal: no V(s'), no A_{t+1}
    a0 = (1 + 0.9 * 1.0 - 0.5) + 0.45 * a1
    torch.testing.assert_close(adv, col(a0, a1, a2))


def test_gae_truncated_bootstraps_but_does_not_carry() -> None:
    r, v, nv = col(1, 2, 3), col(0.5, 1.0, 1.5), col(1.0, 9.0, 2.0)
    adv, _ = gae(r, v, nv, flags(0, 0, 0), flags(0, 1, 0), G, L)
    a2 = 3 + 0.9 * 2.0 - 1.5
    a1 = 2 + 0.9 * 9.0 - 1.0  # V(final obs) bootstrapped, A_{t+1} of the next episode not carried
    a0 = (1 + 0.9 * 1.0 - 0.5) + 0.45 * a1
    torch.testing.assert_close(adv, col(a0, a1, a2))


def test_gae_terminated_and_truncated_at_once_is_terminal() -> None:
    r, v, nv = col(1, 2), col(0.5, 1.0), col(1.0, 9.0)
    adv, _ = gae(r, v, nv, flags(0, 1), flags(0, 1), G, L)
    a1 = 2 - 1.0
    a0 = (1 + 0.9 * 1.0 - 0.5) + 0.45 * a1
    torch.testing.assert_close(adv, col(a0, a1))


def test_gae_columns_are_independent_envs() -> None:
    r = torch.tensor([[1.0, 0.0], [1.0, 5.0]])
    v = torch.zeros(2, 2)
    nv = torch.zeros(2, 2)
    term = torch.tensor([[False, True], [False, False]])
    adv, _ = gae(r, v, nv, term, torch.zeros(2, 2, dtype=torch.bool), G, 1.0)
    torch.testing.assert_close(adv[:, 0], torch.tensor([1 + 0.9 * 1.0, 1.0]))
    torch.testing.assert_close(adv[:, 1], torch.tensor([0.0, 5.0]))


def test_gae_rank_check() -> None:
    with pytest.raises(ValueError, match="rank 2"):
        gae(torch.zeros(3), torch.zeros(3), torch.zeros(3), torch.zeros(3), torch.zeros(3), G, L)


def test_nstep_hand_computed() -> None:
    r = col(1, 2, 3, 4)
    nv = col(10, 20, 30, 40)
    none = flags(0, 0, 0, 0)
    out = nstep(r, nv, none, none, G, 2)
    expect = col(1 + 0.9 * 2 + 0.81 * 20, 2 + 0.9 * 3 + 0.81 * 30, 3 + 0.9 * 4 + 0.81 * 40, 4 + 0.9 * 40)
    torch.testing.assert_close(out, expect)


def test_nstep_terminated_truncated_and_both() -> None:
    r = col(1, 2, 3, 4)
    nv = col(10, 20, 30, 40)
    # terminated at t=1: nothing after s_2 counts
    out = nstep(r, nv, flags(0, 1, 0, 0), flags(0, 0, 0, 0), G, 3)
    torch.testing.assert_close(out[0], torch.tensor([1 + 0.9 * 2]))
    torch.testing.assert_close(out[1], torch.tensor([2.0]))
    torch.testing.assert_close(out[2], torch.tensor([3 + 0.9 * 4 + 0.81 * 40]))
    # truncated at t=1: bootstrap from V(s_2) = nv[1], stop there
    out = nstep(r, nv, flags(0, 0, 0, 0), flags(0, 1, 0, 0), G, 3)
    torch.testing.assert_close(out[0], torch.tensor([1 + 0.9 * 2 + 0.81 * 20]))
    torch.testing.assert_close(out[1], torch.tensor([2 + 0.9 * 20]))
    # both at t=1: terminal wins
    out = nstep(r, nv, flags(0, 1, 0, 0), flags(0, 1, 0, 0), G, 3)
    torch.testing.assert_close(out[0], torch.tensor([1 + 0.9 * 2]))
    # n = 1 is the one-step TD target
    out = nstep(r, nv, flags(0, 1, 0, 0), flags(0, 0, 0, 0), G, 1)
    torch.testing.assert_close(out, col(1 + 0.9 * 10, 2, 3 + 0.9 * 30, 4 + 0.9 * 40))


def test_discounted_reward_to_go() -> None:
    r = col(1, 2, 3, 4)
    out = discounted(r, flags(0, 1, 0, 0), flags(0, 0, 0, 0), G)
    torch.testing.assert_close(out, col(1 + 0.9 * 2, 2, 3 + 0.9 * 4, 4))
    nv = col(0, 50, 0, 7)
    out = discounted(r, flags(0, 0, 0, 0), flags(0, 1, 0, 0), G, next_values=nv)
    torch.testing.assert_close(
        out, col(1 + 0.9 * (2 + 0.9 * 50), 2 + 0.9 * 50, 3 + 0.9 * (4 + 0.9 * 7), 4 + 0.9 * 7)
    )
