"""Empowerment's ``reward: pointwise`` critic against a marginal conditional on the state: actions from
a behaviour model b(a | s) fitted to the batch's actions, at the same state (issue 23, defect 4). Its
loss by hand, the reward on noise under a deterministic Box behaviour, and the behaviour model in the
checkpoint (``reward: state`` has none and keeps the shuffled marginal)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from torch import nn

from rlstudy.intrinsic import IMBatch, make_intrinsic, parse_intrinsic
from rlstudy.intrinsic.empowerment import Empowerment

VEC = gym.spaces.Box(-10.0, 10.0, shape=(6,), dtype=np.float32)
DISCRETE = gym.spaces.Discrete(4)
BOX = gym.spaces.Box(-2.0, 2.0, shape=(2,), dtype=np.float32)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def empowerment(obs_space: gym.Space, act_space: gym.Space, seed: int = 0, **kw) -> Empowerment:
    m = make_intrinsic(parse_intrinsic({"name": "empowerment", **kw}), obs_space, act_space, seed=seed)
    assert isinstance(m, Empowerment)
    return m


def vector_batch(act_space: gym.Space, n: int, seed: int = 0) -> IMBatch:
    """Vector transitions s' = s + effect(a) + noise, s ~ N(0, 1) of width 6."""
    g = torch.Generator().manual_seed(seed)
    s = torch.randn(n, 6, generator=g)
    if isinstance(act_space, gym.spaces.Discrete):
        a = torch.randint(0, int(act_space.n), (n,), generator=g)
        effect = nn.functional.one_hot(a, 6).float()
    else:
        a = torch.rand(n, 2, generator=g) * 4.0 - 2.0
        effect = torch.cat([a, -a, a], dim=-1) / 2.0
    return IMBatch(s, a, s + effect + 0.1 * torch.randn(n, 6, generator=g))


@pytest.mark.parametrize(("bound", "act_space"), [("js", DISCRETE), ("dv", DISCRETE), ("js", BOX)])
def test_pointwise_critic_learns_against_the_behaviour_at_the_same_state(
    bound: str, act_space: gym.Space
) -> None:
    """The update's critic loss, by hand: joint T(s, a, s') on the batch's transitions, marginal
    T(s, a', s') with a' from b(. | s) at the same row's state (Discrete: every action, weighted by b;
    Box: K draws tanh(mean + std * eps), eps the module generator's first normal draws of the update),
    and the behaviour loss is b's negative log-likelihood of the batch's actions."""
    beta = 2.0
    m = empowerment(VEC, act_space, reward="pointwise", bound=bound, softplus_beta=beta)
    batch = vector_batch(act_space, 9)
    for _ in range(3):  # away from the initial weights
        m.update(batch)
    g = torch.Generator().manual_seed(0)
    g.set_state(m.generator.get_state())
    with torch.no_grad():
        z, z_next = m.encoder(batch.obs), m.encoder(batch.next_obs)
        a = m.action_features(batch.actions)
        out = m.behaviour(z)
        if isinstance(act_space, gym.spaces.Discrete):
            log_b = torch.log_softmax(out, dim=-1)
            refs = [e.expand(9, -1) for e in torch.eye(4)]
            w = log_b.exp()  # (B, n)
            nll = -(log_b * a).sum(-1).mean()
        else:
            mean, log_std = out[:, :2], out[:, 2:].clamp(-5.0, 2.0)
            eps = torch.randn(9, m.cfg.action_samples, 2, generator=g)
            refs = [torch.tanh(mean + log_std.exp() * eps[:, k]) for k in range(m.cfg.action_samples)]
            w = torch.full((9, len(refs)), 1.0 / len(refs))
            u = torch.atanh(a.clamp(-0.999, 0.999))
            nll = (0.5 * ((u - mean) / log_std.exp()).pow(2) + log_std).sum(-1).mean()
        t_joint = m.critic(z, a, z_next)  # (B,)
        t_marg = torch.stack([m.critic(z, r, z_next) for r in refs], dim=-1)  # (B, K)
        if bound == "dv":
            want = -(t_joint.mean() - torch.log((w * t_marg.exp()).sum(-1).mean()))
        else:
            sp = nn.functional.softplus
            want = -((-sp(-t_joint, beta=beta)).mean() - (w * sp(t_marg, beta=beta)).sum(-1).mean())
    terms = m.update(batch)
    assert terms["loss_critic"] == pytest.approx(float(want), rel=1e-4, abs=1e-6)
    assert terms["loss_behaviour"] == pytest.approx(float(nll), rel=1e-4, abs=1e-6)


def noise_toy(behaviour: str, n: int = 256, seed: int = 0) -> tuple[dict[str, IMBatch], gym.Space, gym.Space]:
    """n steps of a state that is a one-hot noise symbol (4 values, redrawn uniformly every step) and a
    Box(-2, 2) action of width 1: ``deterministic``, the action is a fixed level per symbol of the
    state; ``uniform``, uniform on [-2, 2]. Batches ``noise`` (s' the next noise symbol, whatever the
    action) and ``control`` (s' the quarter of [-2, 2] the action fell in)."""
    g = torch.Generator().manual_seed(seed)
    sym = torch.randint(0, 4, (n + 1,), generator=g)
    obs = nn.functional.one_hot(sym, 4).float()
    if behaviour == "deterministic":
        acts = torch.tensor([-1.5, -0.5, 0.5, 1.5])[sym[:-1]][:, None]
    else:
        acts = torch.rand(n, 1, generator=g) * 4.0 - 2.0
    quarter = nn.functional.one_hot(((acts[:, 0] + 2.0) / 4.0 * 3.999).long(), 4).float()
    batches = {"noise": IMBatch(obs[:-1], acts, obs[1:]), "control": IMBatch(obs[:-1], acts, quarter)}
    space = gym.spaces.Box(0.0, 1.0, shape=(4,), dtype=np.float32)
    return batches, space, gym.spaces.Box(-2.0, 2.0, shape=(1,), dtype=np.float32)


def test_pointwise_reward_is_zero_on_noise_under_a_deterministic_box_behaviour() -> None:
    """Box actions, a deterministic state-dependent behaviour, pure-noise next states: the steps earn
    about 0 (measured 0.00; the shuffled marginal paid 1.00 nats here); uniform actions that pick the
    next state's quarter of the action range earn about log 4 = 1.39 (measured 1.03 after these few
    steps on 128 transitions; 1.32 after 300 on 512)."""
    paid = {}
    for behaviour, label in [("deterministic", "noise"), ("uniform", "control")]:
        batches, space, act_space = noise_toy(behaviour, n=128)
        m = empowerment(space, act_space, reward="pointwise", weight=1.0)
        for _ in range(150):
            m.update(batches[label])
        paid[label] = float(m.reward(batches[label]).mean())
    assert abs(paid["noise"]) < 0.2, paid  # true value 0
    assert paid["control"] > 0.9, paid  # true value log 4 = 1.39


@pytest.mark.parametrize("act_space", [DISCRETE, BOX])
def test_the_behaviour_model_is_in_the_checkpoint_of_the_pointwise_reward_only(act_space: gym.Space) -> None:
    m = empowerment(VEC, act_space, reward="pointwise")
    assert "behaviour" in m.nets and m.behaviour is not None
    names = {n for n, _ in m.modules()["empowerment"].named_parameters()}
    assert any(n.startswith("behaviour.") for n in names)
    batch = vector_batch(act_space, 16)
    assert "loss_behaviour" in m.update(batch)
    twin = empowerment(VEC, act_space, seed=1, reward="pointwise")
    twin.load_state_dict(m.state_dict())
    for mine, theirs in zip(m.nets.parameters(), twin.nets.parameters(), strict=True):
        assert torch.equal(mine, theirs)
    torch.testing.assert_close(twin.reward(batch), m.reward(batch), rtol=0.0, atol=0.0)
    r_m, terms_m = m.reward_and_update(batch)
    r_t, terms_t = twin.reward_and_update(batch)  # the same step, Box's fresh draws included
    torch.testing.assert_close(r_t, r_m, rtol=0.0, atol=0.0)
    assert terms_t == terms_m
    # reward: state keeps the shuffled marginal and has no behaviour model.
    s = empowerment(VEC, act_space)
    assert s.behaviour is None and "behaviour" not in s.nets
    assert "loss_behaviour" not in s.update(batch)
