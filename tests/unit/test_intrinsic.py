"""Intrinsic-motivation modules: the reward combiner and normaliser by hand, ICM and RND learning what
they have seen (and only that), empowerment against its known values, exact state round trips, every
method on pixels and vectors with Discrete and Box actions, and the strict config."""

from __future__ import annotations

import io
import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from pydantic import TypeAdapter, ValidationError

from rlstudy.envs.toy import ControllabilityEnv, GridEnv
from rlstudy.errors import RLStudyError
from rlstudy.intrinsic import (
    INTRINSIC,
    IMBatch,
    IntrinsicReturnNormalizer,
    IntrinsicReward,
    IntrinsicSection,
    combine_rewards,
    make_intrinsic,
    parse_intrinsic,
)
from rlstudy.intrinsic.curiosity import Curiosity
from rlstudy.intrinsic.empowerment import Empowerment, mine_bound
from rlstudy.intrinsic.rnd import RND

METHODS = ["curiosity", "rnd", "empowerment"]
VEC = gym.spaces.Box(-10.0, 10.0, shape=(6,), dtype=np.float32)
PIXELS = gym.spaces.Box(0, 255, shape=(4, 84, 84), dtype=np.uint8)
DISCRETE = gym.spaces.Discrete(4)
BOX = gym.spaces.Box(-2.0, 2.0, shape=(2,), dtype=np.float32)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def module(name: str, obs_space: gym.Space, act_space: gym.Space, seed: int = 0, **kw) -> IntrinsicReward:
    m = make_intrinsic(parse_intrinsic({"name": name, **kw}), obs_space, act_space, seed=seed)
    assert m is not None
    return m


def synthetic(act_space: gym.Space, lead: tuple[int, ...], shift: float = 0.0, seed: int = 0) -> IMBatch:
    """Vector transitions s' = s + effect(a) with s ~ N(shift, 1) of width 6."""
    g = torch.Generator().manual_seed(seed)
    s = torch.randn(*lead, 6, generator=g) + shift
    if isinstance(act_space, gym.spaces.Discrete):
        a = torch.randint(0, int(act_space.n), lead, generator=g)
        effect = torch.nn.functional.one_hot(a, 6).float()
    else:
        a = torch.rand(*lead, 2, generator=g) * 4.0 - 2.0
        effect = torch.cat([a, -a, a], dim=-1) / 2.0
    return IMBatch(s, a, s + effect)


def pixel_batch(act_space: gym.Space, lead: tuple[int, ...], seed: int = 0) -> IMBatch:
    g = torch.Generator().manual_seed(seed)
    obs = torch.randint(0, 256, (*lead, 4, 84, 84), generator=g, dtype=torch.uint8)
    nxt = torch.randint(0, 256, (*lead, 4, 84, 84), generator=g, dtype=torch.uint8)
    if isinstance(act_space, gym.spaces.Discrete):
        a = torch.randint(0, int(act_space.n), lead, generator=g)
    else:
        a = torch.rand(*lead, 2, generator=g) * 4.0 - 2.0
    return IMBatch(obs, a, nxt)


# --- combining and normalising --------------------------------------------------------------------


def test_combine_rewards_by_hand() -> None:
    r_ext = torch.tensor([[1.0, 0.0], [0.0, -1.0]])
    r_int = torch.tensor([[2.0, 4.0], [6.0, 8.0]])
    out = combine_rewards(r_ext, r_int, coef=0.5, scale=2.0)
    assert torch.equal(out, torch.tensor([[1.5, 1.0], [1.5, 1.0]]))
    assert torch.equal(combine_rewards(r_ext, r_int, 0.0), r_ext)
    with pytest.raises(ValueError):
        combine_rewards(r_ext, r_int[0], 1.0)


def _pop_std(values: list[float]) -> float:
    return float(np.std(np.array(values)))


def test_normaliser_runs_the_discounted_return_per_env_along_time() -> None:
    # 3 steps x 2 envs, gamma 0.5. Per env along time:
    #   env 0: R = 1, 0.5 * 1 + 3 = 3.5, 0.5 * 3.5 + 5 = 6.75
    #   env 1: R = 2, 0.5 * 2 + 4 = 5.0, 0.5 * 5.0 + 6 = 8.5
    r = torch.tensor([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    norm = IntrinsicReturnNormalizer(num_envs=2, gamma=0.5)
    scale = norm.update(r)
    expected = _pop_std([1.0, 3.5, 6.75, 2.0, 5.0, 8.5])
    assert float(scale) == pytest.approx(expected, rel=1e-3)
    assert norm.ret.tolist() == [6.75, 8.5]
    # The across-envs mistake (a filter over the env axis at each step) would see other returns:
    across = [1.0, 0.5 * 1.0 + 2.0, 3.0, 0.5 * 3.0 + 4.0, 5.0, 0.5 * 5.0 + 6.0]
    assert float(scale) != pytest.approx(_pop_std(across), rel=0.02)
    # The returns carry over to the next block: one more step of 1 in each env.
    norm.update(torch.ones(1, 2))
    assert norm.ret.tolist() == [0.5 * 6.75 + 1.0, 0.5 * 8.5 + 1.0]


def test_normaliser_episodic_reset_and_invalid_steps() -> None:
    r = torch.tensor([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    done = torch.tensor([[False, True], [False, False], [False, False]])
    valid = torch.tensor([[True, True], [True, False], [True, True]])
    norm = IntrinsicReturnNormalizer(num_envs=2, gamma=0.5, episodic=True)
    scale = norm.update(r, done=done, valid=valid)
    # env 0 as before; env 1: R = 2 (episode ends: reset to 0), step 2 invalid (skipped), then R = 6.
    assert float(scale) == pytest.approx(_pop_std([1.0, 3.5, 6.75, 2.0, 6.0]), rel=1e-3)
    assert norm.ret.tolist() == [6.75, 6.0]
    non_episodic = IntrinsicReturnNormalizer(num_envs=2, gamma=0.5, episodic=False)
    non_episodic.update(r, done=done, valid=valid)
    assert non_episodic.ret.tolist() == [6.75, 0.5 * 2.0 + 6.0]  # runs on through the episode end
    restored = IntrinsicReturnNormalizer(num_envs=2, gamma=0.5, episodic=True)
    restored.load_state_dict(norm.state_dict())
    assert torch.equal(restored.update(r), norm.update(r))


def test_mine_bounds_by_hand() -> None:
    t_joint, t_marg = torch.tensor([[1.0, 3.0]]), torch.tensor([[0.0, math.log(3.0)]])
    half = torch.tensor([[0.5, 0.5]])
    dv = mine_bound(t_joint, half, t_marg, half, "dv")
    assert float(dv) == pytest.approx(2.0 - math.log(2.0))  # mean 2, log mean exp = log((1 + 3) / 2)
    sp = torch.nn.functional.softplus
    js = mine_bound(t_joint, half, t_marg, half, "js")
    assert float(js) == pytest.approx(float(-(sp(-t_joint) * half).sum() - (sp(t_marg) * half).sum()))


# --- ICM and RND learn what they see ------------------------------------------------------------------


@pytest.mark.parametrize("name", ["curiosity", "rnd"])
@pytest.mark.parametrize("act_space", [DISCRETE, BOX], ids=["discrete", "box"])
def test_reward_falls_on_a_seen_batch_and_stays_on_unseen(name: str, act_space: gym.Space) -> None:
    m = module(name, VEC, act_space, lr=1e-3)
    seen, unseen = synthetic(act_space, (64,)), synthetic(act_space, (64,), shift=3.0, seed=1)
    m.init_stats(seen.obs)
    start = m.reward(seen).mean()
    inverse = []
    for _ in range(200):
        terms = m.update(seen)
        inverse.append(terms.get("loss_inverse", 0.0))
    end, novel = m.reward(seen).mean(), m.reward(unseen).mean()
    assert end < 0.5 * start, (float(start), float(end))
    assert novel > 2.0 * end, (float(end), float(novel))
    if name == "curiosity":
        assert np.mean(inverse[-10:]) < 0.5 * np.mean(inverse[:10]), (inverse[:3], inverse[-3:])


def test_rnd_normalises_the_last_frame_with_its_own_statistics() -> None:
    m = module("rnd", PIXELS, DISCRETE)
    assert isinstance(m, RND)
    frames = torch.zeros(3, 2, 4, 84, 84, dtype=torch.uint8)
    frames[..., :3, :, :] = 200  # older frames must not count
    frames[..., 3, :, :] = torch.arange(6, dtype=torch.uint8).reshape(3, 2, 1, 1) * 10
    m.init_stats(frames)
    assert m.rms.mean.shape == (1, 84, 84)
    assert torch.allclose(m.rms.mean, torch.full((1, 84, 84), 25.0, dtype=torch.float64), atol=1e-2)
    z = m._normalise(torch.full((1, 1, 84, 84), 255.0))
    assert float(z.max()) == 5.0  # clipped to [-5, 5]
    vec = module("rnd", VEC, DISCRETE)
    obs = synthetic(DISCRETE, (100,)).obs
    vec.init_stats(obs)
    assert torch.allclose(vec.rms.mean.float(), obs.mean(0), atol=1e-4)  # type: ignore[attr-defined]


def test_modules_leave_the_global_rng_alone() -> None:
    for name in METHODS:
        for act_space in (DISCRETE, BOX):
            m = module(name, VEC, act_space)
            batch = synthetic(act_space, (32,))
            before = torch.get_rng_state()
            m.update(batch)
            m.reward(batch)
            assert torch.equal(before, torch.get_rng_state()), (name, act_space)
    torch.manual_seed(0)
    state = torch.get_rng_state()
    module("curiosity", VEC, DISCRETE, seed=3)
    assert torch.equal(state, torch.get_rng_state())  # building seeds its own init too


def test_rnd_trains_on_a_fraction_of_the_batch() -> None:
    m = module("rnd", VEC, DISCRETE, update_proportion=0.25)
    batch = synthetic(DISCRETE, (400,))
    twin = module("rnd", VEC, DISCRETE, update_proportion=0.25)
    twin.load_state_dict(m.state_dict())
    assert isinstance(twin, RND)
    loss = m.update(batch)["loss_rnd"]
    # By hand: statistics updated with the batch, then the error on the rows the module's own
    # generator picks with probability 0.25.
    twin.rms.update(batch.next_obs)
    with torch.no_grad():
        err = twin._error(twin._normalise(batch.next_obs))
    g = torch.Generator().manual_seed(0)
    g.set_state(twin.generator.get_state())
    mask = torch.rand(400, generator=g) < 0.25
    assert 60 < int(mask.sum()) < 140
    assert loss == pytest.approx(float(err[mask].mean()), rel=1e-5)
    assert loss != pytest.approx(float(err.mean()), rel=1e-3)


# --- empowerment ------------------------------------------------------------------------------


def grid_transitions(env: GridEnv) -> IMBatch:
    """Every (cell, action) pair of the grid once: uniform random actions from all states."""
    obs, act, nxt = [], [], []
    env.reset(seed=0)
    for r in range(env.size):
        for c in range(env.size):
            for a in range(5):
                env.set_state({"pos": [r, c], "t": 0})
                obs.append(env._obs())
                act.append(a)
                nxt.append(env.step(a)[0])
    return IMBatch(torch.as_tensor(np.array(obs)), torch.as_tensor(act), torch.as_tensor(np.array(nxt)))


@pytest.mark.parametrize("bound", ["js", "dv"])
def test_empowerment_of_the_grid_centre_exceeds_a_corner(bound: str) -> None:
    env = GridEnv(5)
    m = module("empowerment", env.observation_space, env.action_space, bound=bound)
    assert isinstance(m, Empowerment)
    batch = grid_transitions(env)
    for _ in range(400):
        m.update(batch)
    e = m.empowerment(torch.eye(25)).reshape(5, 5)
    centre, corners = float(e[2, 2]), [float(e[0, 0]), float(e[0, 4]), float(e[4, 0]), float(e[4, 4])]
    assert centre > 1.3, e  # true value log 5 = 1.61
    assert max(corners) < math.log(3.0) + 0.1, e  # true value log 3 = 1.10; a lower bound
    assert centre > max(corners) + 0.3, e
    # The reward is the weighted estimate at the state reached.
    r = m.reward(batch)
    assert torch.allclose(r, m.cfg.weight * m.empowerment(batch.next_obs))  # type: ignore[attr-defined]


CONTROL_PARTS = {"control": slice(0, 4), "noise": slice(4, 8)}
"""The controllability toy's observation columns: the last action (one-hot) and the noise (one-hot)."""


def controllability_batches(behaviour: str = "uniform") -> tuple[dict[str, IMBatch], gym.Space]:
    """512 steps on the controllability toy (4 actions, 4 noise values), split into one batch per part
    of the observation, and the space of one part. ``behaviour``: ``uniform``, uniformly random
    actions; ``noise``, the action is the noise symbol of the state it is taken in, so on the noise
    part it is a deterministic function of the state (and the next state is still pure noise), while
    on the control part it is uniform and independent of that part's state."""
    env = ControllabilityEnv(n_actions=4, n_noise=4)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(1)  # not 0: the env draws its noise from a PCG64 seeded 0 too
    o, a, n = [], [], []
    for _ in range(512):
        action = int(rng.integers(0, 4)) if behaviour == "uniform" else int(np.argmax(obs[4:]))
        nxt, *_ = env.step(action)
        o.append(obs)
        a.append(action)
        n.append(nxt)
        obs = nxt
    o_t, a_t, n_t = torch.as_tensor(np.array(o)), torch.as_tensor(a), torch.as_tensor(np.array(n))
    batches = {label: IMBatch(o_t[:, cols], a_t, n_t[:, cols]) for label, cols in CONTROL_PARTS.items()}
    return batches, gym.spaces.Box(0.0, 1.0, shape=(4,), dtype=np.float32)


def test_empowerment_separates_control_from_noise() -> None:
    batches, part = controllability_batches()
    estimates = {}
    for label, batch in batches.items():
        m = module("empowerment", part, gym.spaces.Discrete(4))
        assert isinstance(m, Empowerment)
        for _ in range(300):
            m.update(batch)
        estimates[label] = float(m.empowerment(batch.obs).mean())
    assert estimates["control"] > 1.0, estimates  # true value log 4 = 1.39
    assert estimates["noise"] < 0.2, estimates  # true value 0
    assert estimates["control"] > estimates["noise"] + 0.8, estimates


@pytest.mark.parametrize(("bound", "act_space"), [("js", DISCRETE), ("dv", DISCRETE), ("js", BOX)])
def test_empowerment_pointwise_reward_by_hand(bound: str, act_space: gym.Space) -> None:
    """reward: pointwise pays weight * (g(s, a, s') - log sum_a' b(a' | s) exp g(s, a', s')), g the
    critic's log ratio (beta * T for the JS critic), b the behaviour model at the same state, a' every
    action weighted by b (Box: K draws tanh(mean + std * eps) from b's tanh-Gaussian with the fixed
    normal draws eps, each 1 / K), computed here one reference action at a time."""
    m = module("empowerment", VEC, act_space, reward="pointwise", bound=bound, softplus_beta=2.0)
    assert isinstance(m, Empowerment)
    batch = synthetic(act_space, (7,))
    for _ in range(5):  # away from the initial weights
        m.update(batch)
    scale = 1.0 if bound == "dv" else 2.0
    with torch.no_grad():
        z, z_next = m.encoder(batch.obs), m.encoder(batch.next_obs)
        out = m.behaviour(z)
        if isinstance(act_space, gym.spaces.Discrete):
            refs = [a.expand(7, -1) for a in torch.eye(int(act_space.n))]
            weights = list(torch.softmax(out, dim=-1).T)
        else:  # Box(-2, 2): features in [-1, 1]
            mean, log_std = out[:, :2], out[:, 2:].clamp(-5.0, 2.0)
            refs = [torch.tanh(mean + log_std.exp() * e) for e in m.eval_eps]
            weights = [torch.full((7,), 1.0 / len(refs))] * len(refs)
        g = torch.stack([scale * m.critic(z, r, z_next) for r in refs], dim=-1)
        w = torch.stack(weights, dim=-1)
        real = scale * m.critic(z, m.action_features(batch.actions), z_next)
        want = m.cfg.weight * (real - torch.log((w * g.exp()).sum(-1)))
    torch.testing.assert_close(m.reward(batch), want, rtol=1e-5, atol=1e-7)
    r, _ = m.reward_and_update(batch)  # the same reward before the step
    torch.testing.assert_close(r, want, rtol=1e-5, atol=1e-7)


def test_empowerment_pointwise_reward_pays_for_control() -> None:
    """On the controllability toy's controllable part, the pointwise reward of the steps taken is
    about log 4 (times the weight) and well above that of the same steps with their actions swapped
    for others; on the noise part it is about 0 either way."""
    batches, part = controllability_batches()
    paid = {}
    for label, batch in batches.items():
        m = module("empowerment", part, gym.spaces.Discrete(4), reward="pointwise", weight=1.0)
        for _ in range(300):
            m.update(batch)
        wrong = IMBatch(batch.obs, (batch.actions + 1) % 4, batch.next_obs)
        paid[label] = (float(m.reward(batch).mean()), float(m.reward(wrong).mean()))
    assert paid["control"][0] > 1.0, paid  # log 4 = 1.39
    assert paid["control"][0] > paid["control"][1] + 2.0, paid
    assert abs(paid["noise"][0]) < 0.2 and abs(paid["noise"][1]) < 0.2, paid


def test_empowerment_pointwise_reward_does_not_pay_for_acting_predictably() -> None:
    """The behaviour takes the noise symbol of its state as the action: on the noise part the action is
    a deterministic function of the state and the next state is still pure noise, I(A; S' | S) = 0, so
    the steps earn about 0 (the critic's marginal is the behaviour at the same state; with actions
    shuffled across the batch it learnt I(A; S, S') and paid 1.34 here). On the control part the same
    actions are uniform and independent of that part's state and earn about log 4 (measured 1.33)."""
    batches, part = controllability_batches("noise")
    paid = {}
    for label, batch in batches.items():
        m = module("empowerment", part, gym.spaces.Discrete(4), reward="pointwise", weight=1.0)
        for _ in range(150):
            m.update(batch)
        paid[label] = float(m.reward(batch).mean())
    assert abs(paid["noise"]) < 0.2, paid  # true value 0
    assert paid["control"] > 1.0, paid  # log 4 = 1.39


# --- every method on every kind of input ------------------------------------------------------------


def _params(m: IntrinsicReward) -> dict[str, torch.Tensor]:
    return {
        f"{k}.{n}": p.detach().clone() for k, mod in m.modules().items() for n, p in mod.named_parameters()
    }


@pytest.mark.parametrize("name", METHODS)
@pytest.mark.parametrize("act_space", [DISCRETE, BOX], ids=["discrete", "box"])
@pytest.mark.parametrize("pixels", [False, True], ids=["vector", "pixels"])
def test_every_method_on_every_input(name: str, act_space: gym.Space, pixels: bool) -> None:
    obs_space = PIXELS if pixels else VEC
    m = module(name, obs_space, act_space)
    batch = pixel_batch(act_space, (3, 2)) if pixels else synthetic(act_space, (5, 4))
    lead = (3, 2) if pixels else (5, 4)
    r = m.reward(batch)
    assert r.shape == lead and r.dtype == torch.float32 and not r.requires_grad
    assert torch.isfinite(r).all()
    assert torch.equal(m.reward(batch), r)  # a function of the module's state and the batch alone
    before = _params(m)
    terms = m.update(batch)
    assert terms and all(isinstance(v, float) and math.isfinite(v) for v in terms.values())
    after = _params(m)
    changed = {k for k in before if not torch.equal(before[k], after[k])}
    # Every network the module declares learns, except RND's fixed random target.
    groups = {k.split(".")[0] + "." + k.split(".")[1] for k in before}
    if name == "rnd":
        assert not any(k.startswith("target.") for k in changed)
        assert any(k.startswith("predictor.") for k in changed)
    else:
        for group in groups:
            assert any(k.startswith(group + ".") for k in changed), (group, sorted(changed)[:5])
    if pixels and name != "rnd":
        # uint8 frames are scaled inside the encoder only; a same-valued float batch gives the same reward
        as_float = IMBatch(batch.obs.float(), batch.actions, batch.next_obs.float())
        assert torch.allclose(m.reward(as_float), m.reward(batch))


@pytest.mark.parametrize("name", METHODS)
def test_the_icm_papers_small_encoder_trains_on_pixels(name: str) -> None:
    """``cnn: icm`` (ICMCNN) in place of the Nature CNN: 288 features, and its convolutions learn
    (RND: the predictor's, never the target's)."""
    m = module(name, PIXELS, DISCRETE, cnn="icm")
    batch = pixel_batch(DISCRETE, (3, 2))
    if name == "rnd":
        m.init_stats(batch.obs)
    before = _params(m)
    m.update(batch)
    after = _params(m)
    # RND's predictor is Sequential(convs, dense): its convolutions are "predictor.0.*"
    prefix = {
        "rnd": "predictor.0.",
        "curiosity": "icm.encoder.convs.",
        "empowerment": "empowerment.encoder.convs.",
    }[name]
    convs = [k for k in before if k.startswith(prefix)]
    assert convs and all(not torch.equal(before[k], after[k]) for k in convs), sorted(before)[:8]
    if name == "rnd":
        assert all(torch.equal(before[k], after[k]) for k in before if k.startswith("target."))
        return
    assert m.encoder.out_dim == 288  # type: ignore[attr-defined]
    as_float = IMBatch(batch.obs.float(), batch.actions, batch.next_obs.float())
    assert torch.allclose(m.reward(as_float), m.reward(batch))


@pytest.mark.parametrize("name", METHODS)
def test_invalid_steps_get_no_reward_and_no_learning(name: str) -> None:
    m = module(name, VEC, DISCRETE)
    batch = synthetic(DISCRETE, (4, 3))
    valid = torch.ones(4, 3, dtype=torch.bool)
    valid[1, 2] = False
    poisoned = batch.next_obs.clone()
    poisoned[1, 2] = float("nan")
    masked = IMBatch(batch.obs, batch.actions, poisoned, valid=valid)
    r = m.reward(masked)
    assert r[1, 2] == 0.0 and torch.isfinite(r).all()
    terms = m.update(masked)
    assert all(math.isfinite(v) for v in terms.values())
    assert all(torch.isfinite(p).all() for mod in m.modules().values() for p in mod.parameters())
    assert (
        m.update(IMBatch(batch.obs, batch.actions, batch.next_obs, valid=torch.zeros(4, 3, dtype=torch.bool)))
        == {}
    )


@pytest.mark.parametrize("name", METHODS)
@pytest.mark.parametrize("act_space", [DISCRETE, BOX], ids=["discrete", "box"])
def test_reward_and_update_equals_reward_then_update(name: str, act_space: gym.Space) -> None:
    """The one-pass call the trainer makes gives the rewards of the module before it learns and the
    same step as ``reward`` followed by ``update``; invalid rows (here NaN) reach neither."""
    a, b = module(name, VEC, act_space), module(name, VEC, act_space)
    b.load_state_dict(a.state_dict())
    batch = synthetic(act_space, (8, 4))
    valid = torch.ones(8, 4, dtype=torch.bool)
    valid[3, 1] = valid[6, 0] = False
    poisoned = batch.next_obs.clone()
    poisoned[3, 1] = float("nan")
    masked = IMBatch(batch.obs, batch.actions, poisoned, valid=valid)
    for _ in range(3):
        r_sep = a.reward(masked)
        terms_sep = a.update(masked)
        r_one, terms_one = b.reward_and_update(masked)
        assert r_one.shape == (8, 4) and r_one[3, 1] == 0.0 and r_one[6, 0] == 0.0
        assert torch.allclose(r_one, r_sep, rtol=1e-5, atol=1e-7)
        assert terms_one.keys() == terms_sep.keys()
        for k in terms_sep:
            assert terms_one[k] == pytest.approx(terms_sep[k], rel=1e-4, abs=1e-6)
    for (ka, ma), (kb, mb) in zip(a.modules().items(), b.modules().items(), strict=True):
        assert ka == kb
        for pa, pb in zip(ma.parameters(), mb.parameters(), strict=True):
            assert torch.isfinite(pb).all() and torch.allclose(pa, pb, rtol=1e-4, atol=1e-6)
    none_valid = IMBatch(batch.obs, batch.actions, batch.next_obs, valid=torch.zeros(8, 4, dtype=torch.bool))
    r, terms = b.reward_and_update(none_valid)
    assert terms == {} and not r.any()


@pytest.mark.parametrize("name", METHODS)
@pytest.mark.parametrize("act_space", [DISCRETE, BOX], ids=["discrete", "box"])
def test_state_dict_round_trip_is_exact(name: str, act_space: gym.Space) -> None:
    a = module(name, VEC, act_space, seed=0)
    batch = synthetic(act_space, (32,))
    a.init_stats(batch.obs)
    for _ in range(3):
        a.update(batch)
    buf = io.BytesIO()
    torch.save(a.state_dict(), buf)
    buf.seek(0)
    b = module(name, VEC, act_space, seed=123)
    b.load_state_dict(torch.load(buf, weights_only=True))
    for _ in range(2):
        assert a.update(batch) == b.update(batch)
    assert torch.equal(a.reward(batch), b.reward(batch))
    pa, pb = _params(a), _params(b)
    assert all(torch.equal(pa[k], pb[k]) for k in pa)


def test_saved_state_is_a_copy() -> None:
    m = module("curiosity", VEC, DISCRETE)
    batch = synthetic(DISCRETE, (16,))
    saved = m.state_dict()
    first = next(iter(saved["modules"]["icm"].values())).clone()
    m.update(batch)
    assert torch.equal(next(iter(saved["modules"]["icm"].values())), first)


def test_icm_reward_scale_is_eta_over_two() -> None:
    one = module("curiosity", VEC, DISCRETE, eta=1.0)
    four = module("curiosity", VEC, DISCRETE, eta=4.0)
    assert isinstance(one, Curiosity) and isinstance(four, Curiosity)
    batch = synthetic(DISCRETE, (8,))
    with torch.no_grad():
        err = one._forward_error(
            one.encoder(batch.obs), one.action_features(batch.actions), one.encoder(batch.next_obs)
        )
    assert torch.allclose(one.reward(batch), 0.5 * err)
    assert torch.allclose(four.reward(batch), 4.0 * one.reward(batch))  # same seed, same networks


@pytest.mark.parametrize("encoder_loss", ["both", "inverse"])
def test_icm_encoder_learns_from_the_losses_encoder_loss_names(encoder_loss: str) -> None:
    """``encoder_loss: both`` (the ICM authors' code): the forward loss's gradient reaches phi;
    ``inverse``: phi's gradient in the module's update is (1 - beta) times the inverse loss's alone
    (recorded by hooks during ``update``, against that gradient computed here)."""
    m = module("curiosity", VEC, DISCRETE, encoder_loss=encoder_loss, beta=0.5)
    assert isinstance(m, Curiosity)
    batch = synthetic(DISCRETE, (16,))
    params = list(m.encoder.parameters())
    phi, phi_next = m.encoder(batch.obs), m.encoder(batch.next_obs)
    logits = m.inverse(torch.cat([phi, phi_next], dim=-1))
    inverse_loss = torch.nn.functional.cross_entropy(logits, batch.actions)
    want = torch.autograd.grad(0.5 * inverse_loss, params)
    seen: dict[int, torch.Tensor] = {}
    hooks = [p.register_hook(lambda g, k=k: seen.setdefault(k, g.clone())) for k, p in enumerate(params)]
    m.update(batch)
    for h in hooks:
        h.remove()
    got = [seen[k] for k in range(len(params))]
    close = all(torch.allclose(g, w, atol=1e-7, rtol=1e-5) for g, w in zip(got, want, strict=True))
    assert close == (encoder_loss == "inverse")


@pytest.mark.parametrize("every", [1, 3])
def test_update_every_trains_the_module_on_every_kth_batch(every: int) -> None:
    """``intrinsic.update_every``: the stage trains the module on batches 0, k, 2k, ... and gives
    every batch the reward of the module as it is; the count survives a checkpoint."""
    from rlstudy.data.replay import Transitions
    from rlstudy.train.intrinsic import IntrinsicStage

    section = parse_intrinsic({"name": "rnd", "update_every": every, "normalize": False})
    m = make_intrinsic(section, VEC, DISCRETE, seed=0)
    assert m is not None
    stage = IntrinsicStage(m, section, None, num_envs=1)
    trained = []
    for i in range(7):
        b = synthetic(DISCRETE, (16,), seed=i)
        before, expect = _params(m), m.reward(b)
        zeros = torch.zeros(16)
        batch = Transitions(b.obs, b.actions, zeros.clone(), b.next_obs, zeros, zeros)
        terms = stage.sampled(batch, None, None, progress_remaining=1.0)
        assert batch.intrinsic is not None and torch.equal(batch.intrinsic, expect)
        changed = any(not torch.equal(before[k], p) for k, p in _params(m).items())
        assert changed == ("im_loss_rnd" in terms)
        trained.append(changed)
    assert trained == [i % every == 0 for i in range(7)]
    again = IntrinsicStage(m, section, None, num_envs=1)
    again.load_state_dict(stage.state_dict())
    assert again.learns() == (7 % every == 0)


# --- config -----------------------------------------------------------------------------------


def test_registry_keeps_none_and_every_method() -> None:
    assert set(INTRINSIC) == {"none", *METHODS}
    assert INTRINSIC["none"][1] is None
    assert make_intrinsic(parse_intrinsic({}), VEC, DISCRETE) is None


def test_parse_intrinsic_accepts_a_method_section() -> None:
    cfg = parse_intrinsic({"name": "rnd", "update_proportion": 0.25})
    assert cfg.name == "rnd" and cfg.update_proportion == 0.25  # type: ignore[attr-defined]
    assert cfg.episodic is False  # RND's non-episodic intrinsic return
    assert parse_intrinsic({"name": "curiosity", "coef": "lin_0.5"}).coef == "lin_0.5"
    adapter = TypeAdapter(IntrinsicSection)
    assert adapter.validate_python({"name": "empowerment", "weight": 0.01}).name == "empowerment"
    with pytest.raises(ValidationError):
        adapter.validate_python({"name": "rnd", "beta": 0.2})


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        ({"name": "rnd", "beta": 0.2}, "'beta' belongs to curiosity"),
        ({"name": "curiosity", "bta": 0.2}, "did you mean 'beta'"),
        ({"name": "rdn"}, "did you mean 'rnd'"),
        ({"name": "rnd", "coef": -1.0}, "coef must be >= 0"),
        ({"name": "rnd", "coef": "lin_-1"}, "coef must be >= 0"),
        ({"name": "rnd", "update_proportion": 0.0}, "intrinsic.update_proportion"),
    ],
)
def test_parse_intrinsic_refuses_with_a_hint(data: dict, needle: str) -> None:
    with pytest.raises(RLStudyError) as err:
        parse_intrinsic(data)
    assert needle in str(err.value)
    assert "\n" not in str(err.value)


def trajectory(act_space: gym.Space, t: int, n: int, end: tuple[int, int]) -> IMBatch:
    """A (t, n) block along time: step k's next observation is step k + 1's observation, except at the
    episode end ``end`` = (step, env), after which the env starts from a fresh observation."""
    g = torch.Generator().manual_seed(3)
    states = torch.randn(t + 1, n, 6, generator=g)
    obs, nxt = states[:-1].clone(), states[1:].clone()
    obs[end[0] + 1, end[1]] = torch.randn(6, generator=g)  # the reset observation: not the final one
    if isinstance(act_space, gym.spaces.Discrete):
        a = torch.randint(0, int(act_space.n), (t, n), generator=g)
    else:
        a = torch.rand(t, n, 2, generator=g) * 4.0 - 2.0
    return IMBatch(obs, a, nxt)


def test_next_row_finds_the_next_observation_along_time_but_not_across_an_episode_end() -> None:
    batch = trajectory(DISCRETE, 4, 2, end=(1, 0))
    flat, _ = batch.flatten(1)
    # row = t * 2 + env; env 0's step 1 ended its episode, the last step's next rows are not in the block
    assert flat.next_row is not None and flat.next_row.tolist() == [2, 3, -1, 5, 6, 7, -1, -1]
    keep = torch.tensor([True, True, True, False, True, True, True, True])  # row 3 dropped (invalid)
    # kept rows 0 1 2 4 5 6 7 are renumbered 0-6: row 4 -> 6 becomes 3 -> 5, row 1 -> 3 is lost
    assert flat.select(keep).next_row.tolist() == [2, -1, -1, 5, 6, -1, -1]
    assert IMBatch(batch.obs[0], batch.actions[0], batch.next_obs[0]).flatten(1)[0].next_row is None


@pytest.mark.parametrize("name", ["curiosity", "empowerment"])
@pytest.mark.parametrize("act_space", [DISCRETE, BOX], ids=["discrete", "box"])
def test_shared_observations_are_encoded_once_with_the_same_result(name: str, act_space: gym.Space) -> None:
    """A (T, N) block whose next observations repeat its observations is encoded in one pass over the
    distinct observations: rewards, loss terms and the learned weights match two full passes (the same
    block given as a flat (T * N,) batch, where nothing is shared), invalid rows included."""
    a, b = module(name, VEC, act_space), module(name, VEC, act_space)
    b.load_state_dict(a.state_dict())
    block = trajectory(act_space, 8, 3, end=(4, 1))
    valid = torch.ones(8, 3, dtype=torch.bool)
    valid[5, 1] = False
    block = IMBatch(block.obs, block.actions, block.next_obs, valid=valid)
    flat = IMBatch(
        block.obs.reshape(24, 6), block.actions.reshape(24, *block.actions.shape[2:]),
        block.next_obs.reshape(24, 6), valid=valid.reshape(24),
    )  # fmt: skip
    calls: list[int] = []
    b.encoder.register_forward_hook(lambda _m, inp, _out: calls.append(inp[0].shape[0]))
    for _ in range(3):
        r_flat, terms_flat = a.reward_and_update(flat)
        r_block, terms_block = b.reward_and_update(block)
        assert torch.allclose(r_block.reshape(24), r_flat, rtol=1e-5, atol=1e-6)
        for k in terms_flat:
            assert terms_block[k] == pytest.approx(terms_flat[k], rel=1e-4, abs=1e-6)
    # the 23 valid rows, then the next observations of the 3 last steps and of the episode end (the
    # invalid row is the step after it, as an autoreset step is): 23 + 3 + 1, not 2 x 23
    assert calls == [27, 27, 27]
    for ma, mb in zip(a.modules().values(), b.modules().values(), strict=True):
        for pa, pb in zip(ma.parameters(), mb.parameters(), strict=True):
            assert torch.allclose(pa, pb, rtol=1e-4, atol=1e-6)
