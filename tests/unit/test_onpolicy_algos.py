"""REINFORCE and A2C: losses against hand-computed values, masking, checkpoint roundtrip, smoke runs;
the on-policy contract (PPO too)."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import rlstudy
from rlstudy.algos.a2c import A2C, A2CConfig, a2c_loss
from rlstudy.algos.reinforce import Reinforce, ReinforceConfig, reinforce_loss
from rlstudy.config.schema import NetConfig
from rlstudy.data.rollout import Rollout
from rlstudy.io.logging import read_csv

OBS = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
BOX = gym.spaces.Box(-2.0, 2.0, (2,), np.float32)
DISCRETE = gym.spaces.Discrete(2)
G = 0.9


def col(*xs: float) -> torch.Tensor:
    return torch.tensor(xs, dtype=torch.float32).unsqueeze(1)  # (T, 1)


def tiny_rollout() -> Rollout:
    """One env, six steps:

    t   0     1           2        3          4        5
        step  terminated  autoreset truncated autoreset step (rollout end)
    The autoreset steps (valid False) hold the final observation of the episode before, so their
    stored value is V(final obs): next_values[1] = 7 (never used: terminal) and next_values[3] = 9
    (bootstrapped through the truncation). The rollout ends with V(s_6) = 3.
    """
    T = 6
    r = Rollout.allocate(T, 1, (3,), torch.float32, (), torch.long, torch.device("cpu"))
    g = torch.Generator().manual_seed(0)
    r.obs.copy_(torch.randn(T, 1, 3, generator=g))
    r.actions.copy_(torch.tensor([0, 1, 1, 0, 0, 1]).unsqueeze(1))
    r.rewards.copy_(col(1, 2, 0, 3, 0, 4))
    r.values.copy_(col(0.5, 1.0, 7.0, 1.5, 9.0, 2.0))
    r.terminated.copy_(col(0, 1, 0, 0, 0, 0).bool())
    r.truncated.copy_(col(0, 0, 0, 1, 0, 0).bool())
    r.valid.copy_(col(1, 1, 0, 1, 0, 1).bool())
    r.finish(torch.tensor([3.0]))
    return r


LOGP = col(-0.1, -0.2, -0.3, -0.4, -0.5, -0.6)
ENT = col(0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
VALUE = col(0.4, 0.9, 5.0, 1.6, 5.0, 2.1)
VALID = [0, 1, 3, 5]


def mean(xs: list[float]) -> float:
    return sum(xs) / len(xs)


def standardized(xs: list[float]) -> list[float]:
    m = mean(xs)
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1))
    return [(x - m) / (sd + 1e-8) for x in xs]


# By hand, gamma 0.9, valid steps 0, 1, 3, 5 only:
#   G_5 = 4 + 0.9 * V(s_6) = 4 + 0.9 * 3 = 6.7        (rollout end: bootstrap)
#   G_3 = 3 + 0.9 * V(final obs) = 3 + 0.9 * 9 = 11.1 (truncated: bootstrap, nothing carried back)
#   G_1 = 2                                           (terminated: no bootstrap)
#   G_0 = 1 + 0.9 * G_1 = 2.8
RET_BOOT = [2.8, 2.0, 11.1, 6.7]
RET_MC = [2.8, 2.0, 3.0, 4.0]  # pure Monte-Carlo: no tails at the truncation or the rollout end
V_OLD = [0.5, 1.0, 1.5, 2.0]
LOGP_V = [-0.1, -0.2, -0.4, -0.6]
ENT_V = [0.5, 0.6, 0.8, 1.0]
VALUE_V = [0.4, 0.9, 1.6, 2.1]


def policy_loss(weights: list[float]) -> float:
    return -mean([w * lp for w, lp in zip(weights, LOGP_V, strict=True)])


def test_reinforce_loss_baseline_hand_computed() -> None:
    cfg = ReinforceConfig(gamma=G, baseline=True, normalize_returns=False)
    t = reinforce_loss(tiny_rollout(), LOGP, ENT, VALUE, cfg)
    adv = [g - v for g, v in zip(RET_BOOT, V_OLD, strict=True)]  # 2.3, 1.0, 9.6, 4.7
    assert t["loss_policy"].item() == pytest.approx(policy_loss(adv))
    assert t["loss_value"].item() == pytest.approx(
        mean([(g - v) ** 2 for g, v in zip(RET_BOOT, VALUE_V, strict=True)])
    )
    assert t["loss_entropy"].item() == pytest.approx(-mean(ENT_V))
    assert t["return_mean"].item() == pytest.approx(mean(RET_BOOT))


def test_reinforce_loss_monte_carlo_hand_computed() -> None:
    cfg = ReinforceConfig(gamma=G, baseline=False, normalize_returns=False)
    t = reinforce_loss(tiny_rollout(), LOGP, ENT, VALUE, cfg)
    assert t["loss_policy"].item() == pytest.approx(policy_loss(RET_MC))
    assert "loss_value" not in t
    t = reinforce_loss(tiny_rollout(), LOGP, ENT, VALUE, cfg.model_copy(update={"normalize_returns": True}))
    assert t["loss_policy"].item() == pytest.approx(policy_loss(standardized(RET_MC)))


def test_reinforce_normalises_weights_after_the_baseline() -> None:
    cfg = ReinforceConfig(gamma=G, baseline=True, normalize_returns=True)
    t = reinforce_loss(tiny_rollout(), LOGP, ENT, VALUE, cfg)
    adv = [g - v for g, v in zip(RET_BOOT, V_OLD, strict=True)]
    assert t["loss_policy"].item() == pytest.approx(policy_loss(standardized(adv)))
    # the baseline still regresses on the raw returns
    assert t["loss_value"].item() == pytest.approx(
        mean([(g - v) ** 2 for g, v in zip(RET_BOOT, VALUE_V, strict=True)])
    )


def test_a2c_loss_nstep_hand_computed() -> None:
    cfg = A2CConfig(gamma=G)  # gae_lambda 1: n-step bootstrapped returns, same as REINFORCE's tails
    assert cfg.gae_lambda == 1.0
    t = a2c_loss(tiny_rollout(), LOGP, ENT, VALUE, cfg)
    adv = [2.3, 1.0, 9.6, 4.7]
    assert t["loss_policy"].item() == pytest.approx(policy_loss(adv))
    assert t["loss_value"].item() == pytest.approx(
        mean([(g - v) ** 2 for g, v in zip(RET_BOOT, VALUE_V, strict=True)])
    )
    assert t["loss_entropy"].item() == pytest.approx(-mean(ENT_V))
    t = a2c_loss(tiny_rollout(), LOGP, ENT, VALUE, cfg.model_copy(update={"normalize_advantage": True}))
    assert t["loss_policy"].item() == pytest.approx(policy_loss(standardized(adv)))


def test_a2c_loss_gae_lambda_hand_computed() -> None:
    cfg = A2CConfig(gamma=G, gae_lambda=0.5)
    t = a2c_loss(tiny_rollout(), LOGP, ENT, VALUE, cfg)
    # deltas: d0 = 1 + 0.9 * 1.0 - 0.5 = 1.4, d1 = 2 - 1 = 1, d3 = 3 + 0.9 * 9 - 1.5 = 9.6, d5 = 4.7
    adv = [1.4 + 0.45 * 1.0, 1.0, 9.6, 4.7]
    ret = [a + v for a, v in zip(adv, V_OLD, strict=True)]
    assert t["loss_policy"].item() == pytest.approx(policy_loss(adv))
    assert t["loss_value"].item() == pytest.approx(
        mean([(g - v) ** 2 for g, v in zip(ret, VALUE_V, strict=True)])
    )


def make(kind: str, action_space: gym.Space, seed: int = 0, **kw):
    torch.manual_seed(seed)
    net = NetConfig(hidden=[8])
    if kind == "a2c":
        return A2C(A2CConfig(gamma=G, net=net, **kw), OBS, action_space, torch.device("cpu"), 1000)
    return Reinforce(ReinforceConfig(gamma=G, net=net, **kw), OBS, action_space, torch.device("cpu"), 1000)


def rollout_for(action_space: gym.Space) -> Rollout:
    r = tiny_rollout()
    if isinstance(action_space, gym.spaces.Box):
        box = Rollout.allocate(r.T, r.N, (3,), torch.float32, (2,), torch.float32, torch.device("cpu"))
        for name in ("obs", "rewards", "values", "terminated", "truncated", "valid", "next_values"):
            getattr(box, name).copy_(getattr(r, name))
        box.actions.copy_(torch.randn(r.T, r.N, 2, generator=torch.Generator().manual_seed(1)))
        return box
    return r


CASES = [
    ("a2c", {}),
    ("a2c", {"optimizer": "adam", "normalize_advantage": True, "ent_coef": 0.01}),
    ("reinforce", {"baseline": True}),
    ("reinforce", {"baseline": False, "ent_coef": 0.01}),
]


def params_of(algo) -> list[torch.Tensor]:
    return [p.detach().clone() for p in algo.policy.parameters()]


@pytest.mark.parametrize("space", [DISCRETE, BOX], ids=["discrete", "box"])
@pytest.mark.parametrize(("kind", "kw"), CASES)
def test_invalid_steps_change_nothing(kind: str, kw: dict, space: gym.Space) -> None:
    base = rollout_for(space)
    changed = copy.deepcopy(base)
    invalid = ~changed.valid
    changed.obs[invalid] = 1e3
    changed.rewards[invalid] = -50.0
    changed.values[invalid] = 123.0  # their own stored value; next_values (bootstraps) stay as they were
    changed.actions[invalid] = changed.actions[invalid] * 0 + 1
    a, b = make(kind, space, **kw), make(kind, space, **kw)
    ta, tb = a.update(base), b.update(changed)
    assert ta == tb
    for x, y in zip(params_of(a), params_of(b), strict=True):
        assert torch.equal(x, y)
    # and a valid step's reward does move the parameters
    moved = copy.deepcopy(base)
    moved.rewards[0, 0] += 5.0
    c = make(kind, space, **kw)
    c.update(moved)
    assert any(not torch.equal(x, y) for x, y in zip(params_of(a), params_of(c), strict=True))


@pytest.mark.parametrize("space", [DISCRETE, BOX], ids=["discrete", "box"])
@pytest.mark.parametrize(("kind", "kw"), [*CASES, ("a2c", {"lr": "lin_1e-3"})])
def test_state_dict_roundtrip_reproduces_next_update(kind: str, kw: dict, space: gym.Space) -> None:
    r1 = rollout_for(space)
    r2 = copy.deepcopy(r1)
    r2.rewards.mul_(-0.5)
    a = make(kind, space, **kw)
    a.set_progress(100, 3)
    a.update(r1)
    state = copy.deepcopy(a.state_dict())
    b = make(kind, space, seed=7, **kw)  # different initial weights, overwritten by the load
    b.load_state_dict(state)
    a.set_progress(130, 4)
    b.set_progress(130, 4)
    ta, tb = a.update(r2), b.update(r2)
    assert ta == tb
    for x, y in zip(params_of(a), params_of(b), strict=True):
        assert torch.equal(x, y)


@pytest.mark.parametrize("kind", ["a2c", "reinforce"])
def test_act_shapes_and_deterministic(kind: str) -> None:
    obs = torch.randn(4, 3)
    d = make(kind, DISCRETE)
    actions, extras = d.act(obs)
    assert actions.shape == (4,) and extras["logp"].shape == (4,) and extras["value"].shape == (4,)
    c = make(kind, BOX)
    actions, extras = c.act(obs)
    assert actions.shape == (4, 2)
    mean_action, _ = c.policy(obs)
    torch.testing.assert_close(c.act(obs, deterministic=True)[0], mean_action.detach())


def test_reinforce_without_baseline_reports_zero_values() -> None:
    algo = make("reinforce", DISCRETE, baseline=False)
    obs = torch.randn(4, 3)
    assert torch.equal(algo.act(obs)[1]["value"], torch.zeros(4))
    assert torch.equal(algo.value(obs), torch.zeros(4))


def test_a2c_optimizers() -> None:
    assert isinstance(make("a2c", DISCRETE).optimizer, torch.optim.RMSprop)
    opt = make("a2c", DISCRETE).optimizer
    assert opt.defaults["alpha"] == 0.99 and opt.defaults["eps"] == 1e-5 and opt.defaults["lr"] == 7e-4
    assert isinstance(make("a2c", DISCRETE, optimizer="adam").optimizer, torch.optim.Adam)


def test_a2c_lr_schedule() -> None:
    algo = make("a2c", DISCRETE, lr="lin_1e-3")
    algo.set_progress(750, 0)
    out = algo.update(tiny_rollout())
    assert out["lr"] == pytest.approx(2.5e-4)
    assert algo.optimizer.param_groups[0]["lr"] == pytest.approx(2.5e-4)


@pytest.mark.parametrize("env_id", ["CartPole-v1", "Pendulum-v1"])
@pytest.mark.parametrize("kind", ["a2c", "reinforce"])
def test_smoke_runs(kind: str, env_id: str, tmp_path: Path, quiet_overrides: list[str]) -> None:
    """Smoke test: a few hundred steps through the public API, with finite logged loss terms."""
    overrides = [*quiet_overrides, "env.num_envs=2"]
    if kind == "reinforce":
        overrides.append("algo.n_steps=50")  # several updates within the smoke budget
    agent = rlstudy.create(kind, env_id, run_dir=tmp_path / "run", quiet=True, overrides=overrides)
    agent.train(400)
    agent.close()
    rows = read_csv(tmp_path / "run" / "updates.csv")
    assert len(rows) >= 4
    for name in ("loss_policy", "loss_entropy", "grad_norm"):
        assert all(math.isfinite(float(row[name])) for row in rows), name


# --- two reward streams (a second value head) ----------------------------------------------------


def two_stream_rollout() -> Rollout:
    """The 3-step rollout of ``test_returns.test_two_stream_advantage_by_hand_on_a_3_step_rollout``:
    A = 2 * A1 + A2 = (8.025, -, 6.5) at the valid steps 0 and 2; G1 = (3.7, -, 3.8), G2 = (1.825, 1.3,
    1.3) (step 1, the autoreset step, carries V2 of the final observation to the reset one's return)."""
    r = Rollout.allocate(
        3, 1, (3,), torch.float32, (), torch.long, torch.device("cpu"), streams=2, gamma2=0.5
    )
    assert r.streams == 2 and r.rewards2 is not None and r.values2 is not None
    r.obs.copy_(torch.randn(3, 1, 3, generator=torch.Generator().manual_seed(0)))
    r.rewards.copy_(col(1, 0, 2))
    r.values.copy_(col(0.5, 3.0, 1.0))
    r.rewards2.copy_(col(0.5, 0, 1))
    r.values2.copy_(col(0.2, 4.0, 0.4))
    r.truncated.copy_(col(1, 0, 0).bool())
    r.valid.copy_(col(1, 0, 1).bool())
    r.finish(torch.tensor([2.0]), torch.tensor([0.6]))
    return r


def test_a2c_two_value_heads_hand_computed() -> None:
    cfg = A2CConfig(gamma=G, gae_lambda=0.5, value_heads=2)
    assert (cfg.adv_coef, cfg.adv_coef2) == (2.0, 1.0)
    logp, ent = col(-0.1, -0.2, -0.3), col(0.5, 0.6, 0.7)
    value = torch.tensor([[3.5, 1.0], [0.0, 0.0], [3.0, 1.5]]).unsqueeze(1)  # (T, N, 2)
    t = a2c_loss(two_stream_rollout(), logp, ent, value, cfg)
    # A2C follows A1 + (adv_coef2 / adv_coef) * A2 = (2 * A1 + A2) / 2: (4.0125, -, 3.25)
    assert t["loss_policy"].item() == pytest.approx(-(4.0125 * -0.1 + 3.25 * -0.3) / 2)
    assert t["loss_value1"].item() == pytest.approx(((3.7 - 3.5) ** 2 + (3.8 - 3.0) ** 2) / 2)
    # the second head learns on every step, the autoreset step's V2(final) towards 1.3 included
    assert t["loss_value2"].item() == pytest.approx(
        ((1.825 - 1.0) ** 2 + (1.3 - 0.0) ** 2 + (1.3 - 1.5) ** 2) / 3
    )
    assert t["loss_value"].item() == pytest.approx(t["loss_value1"].item() + t["loss_value2"].item())
    with pytest.raises(ValueError, match="reward stream"):
        a2c_loss(tiny_rollout(), LOGP, ENT, VALUE, cfg)  # one stream, two heads


def zero_second_stream(r: Rollout) -> Rollout:
    """``r`` (one stream) with a second stream whose rewards and stored values are all 0, so A_int = 0."""
    shapes = (r.obs.shape[2:], r.obs.dtype, r.actions.shape[2:], r.actions.dtype, r.obs.device)
    two = Rollout.allocate(r.T, r.N, *shapes, streams=2, gamma2=0.99)
    for name in ("obs", "actions", "rewards", "values", "terminated", "truncated", "valid"):
        getattr(two, name).copy_(getattr(r, name))
    assert two.rewards2 is not None and two.values2 is not None
    two.rewards2.zero_()
    two.values2.zero_()
    two.finish(r.next_values[-1], torch.zeros(r.N))
    return two


@pytest.mark.parametrize(
    "kw",
    [{}, {"ent_coef": 0.01}, {"normalize_advantage": True}, {"adv_coef": 3.0, "adv_coef2": 0.7}],
    ids=["defaults", "entropy", "normalised", "weights"],
)
def test_a2c_two_heads_with_a_zero_second_stream_step_as_the_one_head_twin(kw: dict) -> None:
    """Issue 23 (6): the IM-vs-none comparison is fair only if the second stream changes nothing when
    it is 0: same policy loss and entropy term, the same gradient on the actor, and (elementwise
    RMSprop, no clipping) the same actor after the step. With A = adv_coef * A_ext + ... the two-head
    run took twice the extrinsic policy gradient."""
    one_rollout = tiny_rollout()
    two_rollout = zero_second_stream(one_rollout)
    one = make("a2c", DISCRETE, max_grad_norm=None, **kw)
    two = make("a2c", DISCRETE, max_grad_norm=None, value_heads=2, **kw)
    for a, b in zip(one.policy.actor.parameters(), two.policy.actor.parameters(), strict=True):
        assert torch.equal(a, b)  # the actor is built first: the same initial weights

    def actor_grads(algo, rollout: Rollout) -> tuple[dict[str, torch.Tensor], list[torch.Tensor]]:
        pi, value = algo.policy(rollout.obs.reshape(rollout.T * rollout.N, 3))
        logp, entropy = algo.policy.logp_entropy(pi, rollout.actions.reshape(-1))
        shape = (rollout.T, rollout.N)
        value = value.view(*shape, -1).squeeze(-1)
        terms = algo.loss_terms(rollout, logp.view(shape), entropy.view(shape), value)
        algo.optimizer.zero_grad(set_to_none=True)
        algo.total_loss(terms).backward()
        return terms, [p.grad.clone() for p in algo.policy.actor.parameters()]

    t1, g1 = actor_grads(one, one_rollout)
    t2, g2 = actor_grads(two, two_rollout)
    assert torch.equal(t1["loss_policy"], t2["loss_policy"])
    assert torch.equal(t1["loss_entropy"], t2["loss_entropy"])
    assert all(torch.equal(a, b) for a, b in zip(g1, g2, strict=True))
    one.update(one_rollout)
    two.update(two_rollout)
    for a, b in zip(one.policy.actor.parameters(), two.policy.actor.parameters(), strict=True):
        assert torch.equal(a, b)


def test_a2c_policy_weights_keep_the_env_stream_at_one() -> None:
    from rlstudy.algos.a2c import policy_weights

    assert policy_weights(A2CConfig(value_heads=2)) == (1.0, 0.5)
    assert policy_weights(A2CConfig(value_heads=2, adv_coef=4.0, adv_coef2=1.0)) == (1.0, 0.25)
    assert policy_weights(A2CConfig(value_heads=2, adv_coef=0.0, adv_coef2=1.0)) == (0.0, 1.0)


@pytest.mark.parametrize("kind", ["ppo", "a2c"])
def test_two_value_heads_learn_both_streams(kind: str) -> None:
    from rlstudy.algos.ppo import PPO, PPOConfig

    cls, cfg_cls = (PPO, PPOConfig) if kind == "ppo" else (A2C, A2CConfig)
    cfg = cfg_cls(gamma=G, value_heads=2, net=NetConfig(hidden=[8]))
    algo = cls(cfg, OBS, DISCRETE, torch.device("cpu"), total_steps=100)
    obs = torch.zeros(4, 3)
    actions, extras = algo.act(obs)
    assert set(extras) == {"logp", "value", "value2"} and algo.value(obs).shape == (4, 2)
    r = two_stream_rollout()
    r.actions.copy_(torch.tensor([0, 1, 1]).unsqueeze(1))
    out = algo.update(r)
    assert out["loss_value2"] > 0.0 and "explained_variance2" in out
    one = cls(
        cfg_cls(gamma=G, net=NetConfig(hidden=[8])), OBS, DISCRETE, torch.device("cpu"), total_steps=100
    )
    assert "value2" not in one.act(obs)[1] and one.value(obs).shape == (4,)


def test_ppo_second_head_learns_on_the_autoreset_step_the_policy_skips() -> None:
    """With two heads PPO's minibatches hold every step: the policy, the entropy and the first head
    average over the valid ones, the second head over all (its V2 of the final observation learns
    the reset observation's return, ``returns.gae_continuing``)."""
    from rlstudy.algos.ppo import ppo_loss

    learn = torch.tensor([True, False, True])
    logp = torch.tensor([-0.1, -0.2, -0.3])
    adv = torch.tensor([4.0, 100.0, 2.0])
    value = torch.tensor([[3.5, 1.0], [9.0, 0.0], [3.0, 1.5]])
    ret = torch.tensor([[3.7, 1.825], [0.0, 1.3], [3.8, 1.3]])
    ent = torch.tensor([0.5, 50.0, 0.7])
    t = ppo_loss(logp, logp, adv, value, value, ret, ent, 0.2, None, True, learn)
    assert t["loss_policy"].item() == pytest.approx(-(4.0 + 2.0) / 2)  # ratio 1: -mean A over valid rows
    assert t["loss_entropy"].item() == pytest.approx(-(0.5 + 0.7) / 2)
    assert t["loss_value1"].item() == pytest.approx(((3.7 - 3.5) ** 2 + (3.8 - 3.0) ** 2) / 2)
    want2 = ((1.825 - 1.0) ** 2 + (1.3 - 0.0) ** 2 + (1.3 - 1.5) ** 2) / 3
    assert t["loss_value2"].item() == pytest.approx(want2)


def test_reinforce_adds_the_second_streams_return_without_episode_cuts() -> None:
    cfg = ReinforceConfig(gamma=G, normalize_returns=False)
    r = two_stream_rollout()
    logp, ent, value = col(-0.1, -0.2, -0.3), col(0.5, 0.6, 0.7), col(0.0, 0.0, 0.0)
    t = reinforce_loss(r, logp, ent, value, cfg)
    # G1 (bootstrapped tails): step 0 truncated -> 1 + 0.9 * V(s_1) = 1 + 0.9 * 3 = 3.7; step 2: 2 + 0.9 * 2 = 3.8
    # G2 (Monte-Carlo to the rollout end, autoreset step skipped, gamma2 0.5): 0.5 + 0.5 * 1 = 1.0; 1.0
    w0, w2 = 3.7 - 0.5 + 1.0, 3.8 - 1.0 + 1.0
    assert t["loss_policy"].item() == pytest.approx(-(w0 * -0.1 + w2 * -0.3) / 2)


@pytest.mark.parametrize(
    ("kind", "heads"), [("ppo", 1), ("ppo", 2), ("a2c", 1), ("a2c", 2), ("reinforce", 1)]
)
def test_act_extras_are_what_the_learner_says_it_stores(kind: str, heads: int) -> None:
    """The on-policy contract (algos/base.py, OnPolicyAlgorithm): ``act``'s extras hold exactly the
    entries of ``stored_extras`` (value2 with a second value head), each (N,), and the trainer finds a
    Rollout field for each; ``value`` is (N,) or (N, 2)."""
    from rlstudy.algos.base import OnPolicyAlgorithm
    from rlstudy.algos.ppo import PPO, PPOConfig
    from rlstudy.errors import RLStudyError
    from rlstudy.train.loop import Trainer

    kw = {} if heads == 1 else {"value_heads": 2}
    net = NetConfig(hidden=[8])
    cls, cfg = {
        "ppo": (PPO, PPOConfig(net=net, **kw)),
        "a2c": (A2C, A2CConfig(net=net, **kw)),
        "reinforce": (Reinforce, ReinforceConfig(net=net)),
    }[kind]
    algo = cls(cfg, OBS, DISCRETE, torch.device("cpu"), 1000)
    assert isinstance(algo, OnPolicyAlgorithm)
    obs = torch.randn(4, 3)
    _, extras = algo.act(obs)
    assert set(extras) == set(algo.stored_extras)
    assert all(v.shape == (4,) for v in extras.values())
    assert algo.value(obs).shape == ((4,) if heads == 1 else (4, 2))
    r = Rollout.allocate(5, 4, (3,), torch.float32, (), torch.long, torch.device("cpu"), streams=heads)
    stores = Trainer.rollout_stores(algo, r)
    assert [name for name, _ in stores] == list(algo.stored_extras)
    if heads == 2:  # a learner that stores a second value needs a rollout with a second stream
        with pytest.raises(RLStudyError, match="value2"):
            Trainer.rollout_stores(
                algo, Rollout.allocate(5, 4, (3,), torch.float32, (), torch.long, torch.device("cpu"))
            )
