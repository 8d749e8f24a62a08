"""The report's statistics on hand-made scores whose answers are known: seed-paired effects and
interactions, the seed rule for intervals, ties, and the Jensen-Shannon noise floor."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from rlstudy.study import stats


def test_a_constant_effect_has_a_zero_width_interval_at_that_effect() -> None:
    none = {0: 0.0, 1: 100.0, 2: 200.0, 3: 300.0, 4: 400.0}
    im = {s: v + 10.0 for s, v in none.items()}
    e = stats.paired_effect(im, none)
    assert (e.value, e.low, e.high, e.n, e.seeds) == (10.0, 10.0, 10.0, 5, (0, 1, 2, 3, 4))
    assert e.side() == 1
    # non-integer scores: the per-seed differences carry rounding noise, and so does the interval
    e = stats.paired_effect({s: v + 0.1 for s, v in none.items()}, none)
    assert e.low == pytest.approx(0.1) and e.high == pytest.approx(0.1) and e.side() == 1


def test_a_failed_baseline_seed_is_left_out_and_does_not_flip_the_sign() -> None:
    base = {0: 0.0, 1: 100.0, 2: 200.0, 3: 300.0, 4: 1000.0}
    im = {s: v - 50.0 for s, v in base.items()}
    none = {s: v for s, v in base.items() if s != 4}  # seed 4 of the baseline failed
    assert np.mean(list(im.values())) - np.mean(list(none.values())) > 0  # what unpaired means gave
    e = stats.paired_effect(im, none)
    assert (e.value, e.low, e.high, e.seeds) == (-50.0, -50.0, -50.0, (0, 1, 2, 3))
    assert e.side() == -1


def test_paired_interval_is_the_percentile_bootstrap_of_the_mean_difference() -> None:
    x = {0: 3.0, 1: 9.0, 2: 4.0, 3: 12.0, 4: 5.0, 5: 7.0}
    y = {0: 1.0, 1: 2.0, 2: 5.0, 3: 3.0, 4: 4.0, 5: 1.0}
    d = np.array([x[s] - y[s] for s in range(6)])
    rng = np.random.default_rng(stats.BOOTSTRAP_SEED)
    means = d[rng.integers(0, 6, size=(stats.BOOTSTRAP_REPS, 6))].mean(axis=1)
    e = stats.paired_effect(x, y)
    assert e.value == pytest.approx(d.mean())
    assert (e.low, e.high) == pytest.approx(tuple(np.percentile(means, [2.5, 97.5])))
    assert e.low < e.value < e.high
    assert stats.paired_effect(x, y) == e  # the same interval every time


def test_interaction_by_hand_per_env_and_over_envs() -> None:
    seeds = range(4)
    ppo_none = {s: 10.0 * s for s in seeds}
    dqn_none = {s: 5.0 * s for s in seeds}
    ppo_im = {s: ppo_none[s] + 30.0 for s in seeds}  # IM adds 30 to PPO
    dqn_im = {s: dqn_none[s] - 10.0 for s in seeds}  # and takes 10 from DQN
    e = stats.interaction(ppo_im, ppo_none, dqn_im, dqn_none)
    assert (e.value, e.low, e.high, e.n) == (40.0, 40.0, 40.0, 4)
    # a second env where the difference varies with the seed; only seeds every cell has count
    on_x, on_y = {0: 5.0, 1: 8.0, 2: 1.0, 3: 4.0}, {0: 0.0, 1: 0.0, 2: 0.0, 3: 0.0}
    off_x, off_y = {0: 1.0, 1: 1.0, 2: 1.0}, {0: 0.0, 1: 0.0, 2: 0.0, 3: 0.0}
    d2 = stats.interaction_differences(on_x, on_y, off_x, off_y)
    assert d2 == {0: 4.0, 1: 7.0, 2: 0.0}
    e2 = stats.interaction(on_x, on_y, off_x, off_y)
    assert e2.value == pytest.approx(11.0 / 3) and e2.n == 3 and e2.low < e2.value < e2.high
    d1 = stats.interaction_differences(ppo_im, ppo_none, dqn_im, dqn_none)
    over = stats.across_tasks({"a": d1, "b": d2})  # per seed the mean over envs: (40 + d2) / 2
    assert over.seeds == (0, 1, 2)
    assert over.value == pytest.approx(np.mean([(40 + 4) / 2, (40 + 7) / 2, (40 + 0) / 2]))


def test_intervals_need_three_seeds() -> None:
    assert stats.MIN_SEEDS_FOR_INTERVAL == 3
    one = stats.paired_effect({0: 213.0}, {0: 200.0})
    assert (one.value, one.low, one.high, one.n) == (13.0, None, None, 1) and one.side() is None
    two = stats.paired_effect({0: 1.0, 1: 5.0}, {0: 0.0, 1: 0.0})
    assert (two.value, two.low, two.high) == (3.0, None, None) and not two.has_interval
    assert stats.paired_effect({0: 1.0, 1: 5.0, 2: 3.0}, {0: 0.0, 1: 0.0, 2: 0.0}).has_interval
    assert stats.no_interval_reason(1) == "1 seed" and stats.no_interval_reason(2) == "2 seeds"


def test_rliable_wrappers_follow_the_seed_rule_and_iqm_equals_the_mean_to_three_seeds() -> None:
    pytest.importorskip("rliable")
    one = stats.interval(np.array([[213.0]]), "mean")
    assert (one.value, one.low, one.high, one.n) == (213.0, None, None, 1)
    two = stats.interval(np.array([[1.0], [3.0]]), "iqm")
    assert (two.value, two.low, two.high) == (2.0, None, None)
    three = np.array([[1.0], [2.0], [30.0]])
    assert stats.interval(three, "iqm").value == pytest.approx(11.0)  # the mean: nothing trimmed
    four = np.array([[1.0], [2.0], [3.0], [30.0]])
    assert stats.IQM_MIN_SEEDS == 4
    assert stats.interval(four, "iqm", reps=100).value == pytest.approx(2.5)  # the middle two
    e = stats.interval(four, "mean", reps=100)
    assert e.value == pytest.approx(9.0) and e.low is not None and e.low <= 9.0 <= e.high
    p = stats.improvement(np.array([[1.0], [2.0]]), np.array([[0.0], [3.0]]))
    assert p.value == pytest.approx(0.5) and not p.has_interval


def test_ties_are_equal_to_within_a_relative_tolerance() -> None:
    assert stats.tied(0.0, 0.0) and stats.tied(0.693, 0.693 * (1 + 1e-12))
    assert stats.tied(0.1 + 0.2, 0.3)  # rounding noise near a value
    assert not stats.tied(0.693, 0.6931) and not stats.tied(0.0, 1e-6)
    groups = stats.rank([("a", 0.0), ("b", 5.0), ("c", 0.0), ("d", 5.0 + 1e-13), ("e", 1.0)])
    assert [[n for n, _ in g] for g in groups] == [["b", "d"], ["e"], ["a", "c"]]


def test_js_divergence_and_noise_floor_by_hand() -> None:
    p, q = np.array([0.5, 0.5]), np.array([1.0, 0.0])
    m = (p + q) / 2
    by_hand = 0.5 * (0.5 * math.log(0.5 / m[0]) + 0.5 * math.log(0.5 / m[1])) + 0.5 * math.log(1.0 / m[0])
    assert stats.js_divergence(p, q) == pytest.approx(by_hand)
    assert stats.js_divergence(p, p) == 0.0
    assert stats.js_divergence(np.array([1.0, 0.0]), np.array([0.0, 1.0])) == pytest.approx(math.log(2))
    shares = {0: np.array([0.5, 0.5]), 1: np.array([0.9, 0.1]), 2: np.array([0.2, 0.8])}
    pairs = [stats.js_divergence(shares[a], shares[b]) for a, b in itertools.combinations(range(3), 2)]
    assert stats.noise_floor(shares) == pytest.approx(np.mean(pairs))
    assert stats.noise_floor({0: shares[0]}) is None
    # the paired divergence: per seed against the same seed of the twin, interval from 3 seeds
    twin = {0: np.array([0.5, 0.5]), 1: np.array([0.5, 0.5]), 2: np.array([0.5, 0.5])}
    e = stats.paired_divergence(shares, twin)
    per = [stats.js_divergence(shares[s], twin[s]) for s in range(3)]
    assert e.value == pytest.approx(np.mean(per)) and e.n == 3 and e.has_interval
    assert not stats.paired_divergence({0: shares[0], 1: shares[1]}, twin).has_interval
    assert stats.action_shares({"0": 1, "2": 3}, ["0", "1", "2"]) == pytest.approx([0.25, 0.0, 0.75])


def test_normalised_scores_use_the_published_atari_table_and_stated_ranges() -> None:
    # Atari-57 random and human scores (Mnih et al. 2015's random play; the human table of DQN Zoo)
    for env, pair in {
        "ALE/SpaceInvaders-v5": (148.0, 1668.7),
        "ALE/Qbert-v5": (163.9, 13455.0),
        "ALE/MontezumaRevenge-v5": (0.0, 4753.3),
        "ALE/Breakout-v5": (1.7, 30.5),
        "ALE/Pong-v5": (-20.7, 14.6),
    }.items():
        r = stats.score_range(env)
        assert r is not None and (r.random, r.top, r.kind) == (*pair, "human")
    si = stats.score_range("ALE/SpaceInvaders-v5")
    assert si is not None and si.normalise(148.0) == 0.0 and si.normalise(1668.7) == pytest.approx(1.0)
    cart, pend = stats.score_range("CartPole-v1"), stats.score_range("Pendulum-v1")
    assert cart is not None and (cart.random, cart.top, cart.kind) == (22.0, 500.0, "solved")
    assert pend is not None and pend.normalise(-675.0) == pytest.approx(0.5)
    assert stats.score_range("Acrobot-v1") is None
    stated = {"CartPole-v1": {"random": 0.0, "solved": 200.0}}  # the study's own wins
    mine = stats.score_range("CartPole-v1", stated)
    assert mine is not None and (mine.kind, mine.normalise(50.0)) == ("study", 0.25)


def test_aggregates_by_hand_and_the_seed_rule() -> None:
    pytest.importorskip("rliable")
    from scipy import stats as sp

    mat = np.array([[0.1, 0.5, 1.4], [0.3, 0.2, 0.9], [0.2, 0.8, 1.1], [0.4, 0.6, 1.2]])  # (runs, envs)
    agg = stats.aggregates(mat, reps=200)
    assert list(agg) == list(stats.AGGREGATES)
    assert agg["iqm"].value == pytest.approx(sp.trim_mean(mat.ravel(), 0.25))
    assert agg["mean"].value == pytest.approx(mat.mean())
    assert agg["median"].value == pytest.approx(np.median(mat.mean(axis=0)))
    assert agg["optimality_gap"].value == pytest.approx(np.mean(1.0 - np.minimum(mat, 1.0)))
    for e in agg.values():
        assert e.n == 4 and e.value is not None and e.low is not None and e.high is not None
        assert e.low <= e.value <= e.high
    np.random.seed(123)  # rliable resamples from numpy's global generator: seeded for each call
    assert stats.aggregates(mat, reps=200) == agg  # the same intervals every time
    assert stats.interval(mat, "mean", reps=200) == stats.interval(mat, "mean", reps=200)
    two = stats.aggregates(mat[:2])
    assert all(not e.has_interval and e.n == 2 for e in two.values())
    assert two["mean"].value == pytest.approx(mat[:2].mean())


def test_performance_profile_is_rliables_score_distribution() -> None:
    pytest.importorskip("rliable")
    from rliable import library as rly

    mat = np.array([[0.1, 0.5], [0.3, 0.2], [0.2, 0.8]])
    taus = np.linspace(0.0, 1.0, 21)
    point, low, high = stats.performance_profile(mat, taus, reps=100)
    assert point == pytest.approx(rly.score_distributions(mat, taus))
    assert point[0] == 1.0 and point[-1] == 0.0 and point[4] == pytest.approx(3 / 6)  # > 0.2: 3 of 6
    assert (
        low is not None
        and high is not None
        and np.all(low <= point + 1e-12)
        and np.all(point <= high + 1e-12)
    )
    point2, low2, high2 = stats.performance_profile(mat[:2], taus)
    assert low2 is None and high2 is None and point2 == pytest.approx(rly.score_distributions(mat[:2], taus))


def test_intrinsic_share_of_the_reward_paid() -> None:
    share = stats.intrinsic_share(np.array([3.0, 0.0, -1.0, 0.0, 2.0]), np.array([1.0, 2.0, 1.0, 0.0, -2.0]))
    assert share[:3].tolist() == [0.25, 1.0, 0.5] and math.isnan(share[3]) and share[4] == -0.5
