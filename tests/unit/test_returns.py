"""GAE, n-step and discounted returns against values worked out by hand."""

from __future__ import annotations

import pytest
import torch

from rlstudy.returns import discounted, gae, gae_continuing, nstep, two_stream_gae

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
    # one window of 3 steps per column; nothing ends: G = r0 + g r1 + g^2 r2 over all 3 steps
    ret, m = nstep(col(1, 2, 3), flags(0, 0, 0), flags(0, 0, 0), G)
    torch.testing.assert_close(ret, torch.tensor([1 + 0.9 * 2 + 0.81 * 3]))
    assert m.tolist() == [3]
    # columns are independent windows
    r = torch.tensor([[1.0, 10.0], [2.0, 20.0]])
    ret, m = nstep(r, torch.tensor([[False, True], [False, False]]), torch.zeros(2, 2, dtype=torch.bool), G)
    torch.testing.assert_close(ret, torch.tensor([1 + 0.9 * 2, 10.0]))
    assert m.tolist() == [2, 1]


def test_nstep_terminated_truncated_and_both() -> None:
    r = col(1, 2, 3, 4)
    # an end at step 1 (terminated, truncated or both) is the window's last step: m = 2; whether the
    # bootstrap gamma^m V(s_{t+m}) is kept is the caller's, from the last step's terminated flag
    for term, trunc in ((1, 0), (0, 1), (1, 1)):
        ret, m = nstep(r, flags(0, term, 0, 0), flags(0, trunc, 0, 0), G)
        torch.testing.assert_close(ret, torch.tensor([1 + 0.9 * 2]))
        assert m.tolist() == [2]
    # an end at step 0: one step, nothing after it counts
    ret, m = nstep(r, flags(1, 0, 0, 0), flags(0, 0, 0, 0), G)
    assert ret.tolist() == [1.0] and m.tolist() == [1]
    # n = 1 is the one-step reward
    ret, m = nstep(col(5), flags(0), flags(0), G)
    assert ret.tolist() == [5.0] and m.tolist() == [1]


def test_nstep_stops_at_the_first_missing_step() -> None:
    """Steps a replay does not hold (past its newest step, or not continuing the one before) end the
    window, even if a later step is there again."""
    r = col(1, 2, 3, 4)
    none = flags(0, 0, 0, 0)
    ret, m = nstep(r, none, none, G, available=flags(1, 1, 0, 1))
    torch.testing.assert_close(ret, torch.tensor([1 + 0.9 * 2]))
    assert m.tolist() == [2]
    ret, m = nstep(r, none, none, G, available=flags(1, 0, 1, 1))
    assert ret.tolist() == [1.0] and m.tolist() == [1]


def test_discounted_reward_to_go() -> None:
    r = col(1, 2, 3, 4)
    out = discounted(r, flags(0, 1, 0, 0), flags(0, 0, 0, 0), G)
    torch.testing.assert_close(out, col(1 + 0.9 * 2, 2, 3 + 0.9 * 4, 4))
    nv = col(0, 50, 0, 7)
    out = discounted(r, flags(0, 0, 0, 0), flags(0, 1, 0, 0), G, next_values=nv)
    torch.testing.assert_close(
        out, col(1 + 0.9 * (2 + 0.9 * 50), 2 + 0.9 * 50, 3 + 0.9 * (4 + 0.9 * 7), 4 + 0.9 * 7)
    )


# --- a continuing (non-episodic) second stream ---------------------------------------------------


def test_gae_continuing_equals_gae_without_episode_ends() -> None:
    g = torch.Generator().manual_seed(0)
    r, v = torch.randn(7, 3, generator=g), torch.randn(7, 3, generator=g)
    nv = torch.cat([v[1:], torch.randn(1, 3, generator=g)])
    no = torch.zeros(7, 3, dtype=torch.bool)
    a, ret = gae_continuing(r, v, nv, ~no, G, L)
    a_ref, ret_ref = gae(r, v, nv, no, no, G, L)
    torch.testing.assert_close(a, a_ref)
    torch.testing.assert_close(ret, ret_ref)


def test_gae_continuing_runs_through_episode_ends_and_the_final_observation() -> None:
    # step 0 ends an episode (terminated or not: the stream ignores it), step 1 is the autoreset
    # step (valid False; its obs is the final observation, V 4.0), step 2 starts the next episode
    # (V(reset obs) 0.4): step 0 bootstraps V(final) as a rollout's last step would, and the autoreset
    # step is a link with no reward or discount whose target is the reset observation's return
    r, v, nv = col(0.5, 0.0, 1.0), col(0.2, 4.0, 0.4), col(4.0, 0.4, 0.6)
    a, ret = gae_continuing(r, v, nv, flags(1, 0, 1), 0.5, 0.5)
    a2 = 1.0 + 0.5 * 0.6 - 0.4  # 0.9
    a1 = 0.4 - 4.0 + a2  # the link: -2.7
    a0 = 0.5 + 0.5 * 4.0 - 0.2 + 0.25 * a1  # 1.625 = 0.5 + 0.25 * 4.0 + 0.25 * (0.4 + 0.9) - 0.2
    torch.testing.assert_close(a, col(a0, a1, a2))
    torch.testing.assert_close(a, col(1.625, -2.7, 0.9))
    torch.testing.assert_close(ret, col(a0 + 0.2, 0.4 + a2, a2 + 0.4))  # V(final)'s target: 1.3
    # with V(final) = V(reset) it is the references' reset-within-the-step return: 0.5 + 0.5 * 0.4 - 0.2
    # + 0.25 * 0.9
    same, _ = gae_continuing(r, col(0.2, 0.4, 0.4), col(0.4, 0.4, 0.6), flags(1, 0, 1), 0.5, 0.5)
    torch.testing.assert_close(same[0], torch.tensor([0.725]))


def test_gae_continuing_bootstraps_a_rollout_end_as_inside_one() -> None:
    """An episode that ends on a rollout's last step bootstraps V(final), as one that ends inside a
    rollout does; the next rollout's first step (the autoreset link) trains V(final) towards the
    reset observation's return. Split at the episode end, the two rollouts give what the one does
    with lambda 1 (GAE(1): the return does not depend on where a rollout is cut)."""
    r, v, nv = col(0.5, 0.0, 1.0), col(0.2, 4.0, 0.4), col(4.0, 0.4, 0.6)
    whole, ret = gae_continuing(r, v, nv, flags(1, 0, 1), 0.5, 1.0)
    first, ret_first = gae_continuing(r[:1], v[:1], nv[:1], flags(1), 0.5, 1.0)
    rest, ret_rest = gae_continuing(r[1:], v[1:], nv[1:], flags(0, 1), 0.5, 1.0)
    torch.testing.assert_close(first, col(0.5 + 0.5 * 4.0 - 0.2))  # V(final), as inside
    torch.testing.assert_close(ret_rest, ret[1:])  # V(final) learns the reset observation's return
    torch.testing.assert_close(ret_rest[0], torch.tensor([0.4 + (1.0 + 0.5 * 0.6 - 0.4)]))
    # with lambda 1, the whole rollout's step 0 target is r + gamma * (target of V(final))
    torch.testing.assert_close(ret[0], 0.5 + 0.5 * ret_rest[0])


def test_two_stream_advantage_by_hand_on_a_3_step_rollout() -> None:
    """Stream 1 (extrinsic, episodic) truncated after step 0; step 1 is the autoreset step; stream 2
    (continuing) gamma2 0.5; lambda 0.5; A = 2 * A1 + 1 * A2 as Burda et al."""
    r1, v1, nv1 = col(1, 0, 2), col(0.5, 3.0, 1.0), col(3.0, 1.0, 2.0)
    r2, v2, nv2 = col(0.5, 0, 1), col(0.2, 4.0, 0.4), col(4.0, 0.4, 0.6)
    term, trunc, valid = flags(0, 0, 0), flags(1, 0, 0), flags(1, 0, 1)
    adv, ret1, ret2 = two_stream_gae(
        r1, v1, nv1, term, trunc, G, r2, v2, nv2, valid, 0.5, L, coef=2.0, coef2=1.0
    )
    # stream 1 (gae, gamma 0.9, lambda 0.5): deltas 3.2, -2.1, 2.8; the truncation stops the carry
    a1 = [3.2, -2.1 + 0.45 * 2.8, 2.8]  # [3.2, -0.84, 2.8]
    # stream 2 (continuing): 1.625, -2.7 (the autoreset link), 0.9 (above)
    a2 = [1.625, -2.7, 0.9]
    torch.testing.assert_close(adv, col(*[2 * x + y for x, y in zip(a1, a2, strict=True)]))
    torch.testing.assert_close(adv, col(8.025, -4.38, 6.5))
    torch.testing.assert_close(ret1, col(3.7, 2.16, 3.8))
    torch.testing.assert_close(ret2, col(1.825, 1.3, 1.3))
