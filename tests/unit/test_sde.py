"""gSDE (generalised state-dependent exploration, Raffin et al. 2022) in the on-policy actor-critic:
the noise is z(s) @ W with W held for ``sde_sample_freq`` steps, and the log-probability is that of
the Gaussian the noise actually draws from."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import torch

from rlstudy.config.schema import NetConfig
from rlstudy.errors import RLStudyError
from rlstudy.nets.actor_critic import ActorCritic
from rlstudy.nets.heads import TanhGaussianActor
from rlstudy.nets.sde import SDE_EPS

OBS = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
ACT = gym.spaces.Box(-2.0, 2.0, (2,), np.float32)


def network(freq: int = -1, log_std_init: float = -0.5) -> ActorCritic:
    torch.manual_seed(0)
    return ActorCritic(OBS, ACT, NetConfig(hidden=[16, 8]), log_std_init, sde=True, sde_sample_freq=freq)


def test_the_log_probability_is_the_gaussian_of_the_state_dependent_std() -> None:
    """By hand: std_j(s) = sqrt(sum_i z_i(s)^2 exp(log_std_ij)^2 + eps), the density that of
    N(mean(s), std(s)) per action dim, the entropy that Gaussian's."""
    net = network()
    with torch.no_grad():
        net.log_std.copy_(torch.linspace(-1.0, 0.5, 16).view(8, 2))
    obs = torch.randn(5, 3)
    actions = torch.randn(5, 2)
    pi, _ = net(obs)
    logp, entropy = net.logp_entropy(pi, actions)
    z = net.actor[:-1](obs)
    mean = net.actor[-1](z)
    std = (z.pow(2) @ net.log_std.exp().pow(2) + SDE_EPS).sqrt()
    want = torch.distributions.Normal(mean, std)
    torch.testing.assert_close(logp, want.log_prob(actions).sum(-1))
    torch.testing.assert_close(entropy, want.entropy().sum(-1))


def test_sampled_actions_spread_as_the_density_says() -> None:
    """One state, 20,000 envs each with its own noise matrix: the actions' mean and std are the
    density's (so log pi describes what act draws)."""
    net = network()
    obs = torch.randn(1, 3).expand(20_000, 3)
    actions, extras = net.act(obs)
    pi, _ = net(obs[:1])
    mean, log_std = net._gaussian(pi)
    torch.testing.assert_close(actions.mean(0), mean[0], atol=0.02, rtol=0.0)
    torch.testing.assert_close(actions.std(0), log_std.exp()[0], atol=0.02, rtol=0.03)
    logp, _ = net.logp_entropy(pi.expand(20_000, -1), actions)
    torch.testing.assert_close(extras["logp"], logp)


def test_noise_is_held_for_sample_freq_steps_and_redrawn_after() -> None:
    net = network(freq=3)
    obs = torch.randn(4, 3)
    acts = [net.act(obs)[0] for _ in range(7)]
    for t in (1, 2, 4, 5):
        torch.testing.assert_close(acts[t], acts[t - 1])  # the same state, the same matrix: same action
    assert not torch.allclose(acts[3], acts[2]) and not torch.allclose(acts[6], acts[5])
    same = obs[:1].expand(4, 3)
    a = net.act(same)[0]  # 4 envs in one state: they act differently only through their own matrices
    assert not torch.allclose(a[0], a[1]) and not torch.allclose(a[2], a[3])


def test_once_per_rollout_until_reset_noise() -> None:
    net = network(freq=-1)
    obs = torch.randn(2, 3)
    a = [net.act(obs)[0] for _ in range(5)]
    assert all(torch.equal(x, a[0]) for x in a)
    net.reset_noise()
    assert not torch.allclose(net.act(obs)[0], a[0])


def test_noise_is_smooth_in_the_state() -> None:
    """The point of gSDE: with W fixed, nearby states get nearby noise (independent Gaussian noise
    would not)."""
    net = network(freq=-1, log_std_init=0.0)
    obs = torch.randn(1, 3)
    near = obs + 1e-3
    pi, _ = net(torch.cat([obs, near]))
    mean = net._gaussian(pi)[0]
    noise = [net.act(x)[0] - m for x, m in ((obs, mean[:1]), (near, mean[1:]))]
    assert (noise[0] - noise[1]).abs().max() < 1e-2 < noise[0].abs().max()


def test_noise_kept_leaves_the_training_noise_alone() -> None:
    net = network(freq=-1)
    obs = torch.randn(2, 3)
    before = net.act(obs)[0]
    with net.noise_kept():
        inside = net.act(obs)[0]
    assert not torch.allclose(inside, before)
    torch.testing.assert_close(net.act(obs)[0], before)


def test_the_hidden_layer_gets_no_gradient_through_the_noise_scale() -> None:
    """z(s) is detached where it scales the noise (as SB3 without learn_features): with the mean's
    output layer at zero, log pi depends on the hidden layers through the std only, and they get no
    gradient, while log_std does."""
    net = network()
    with torch.no_grad():
        net.actor[-1].weight.zero_()
        net.actor[-1].bias.zero_()
    pi, _ = net(torch.randn(6, 3))
    logp, _ = net.logp_entropy(pi, torch.randn(6, 2))
    logp.sum().backward()
    assert net.log_std.grad is not None and net.log_std.grad.abs().sum() > 0
    for p in net.actor[:-1].parameters():
        assert p.grad is None or p.grad.abs().sum() == 0


def test_deterministic_actions_are_the_mean() -> None:
    net = network()
    obs = torch.randn(3, 3)
    pi, _ = net(obs)
    torch.testing.assert_close(net.act(obs, deterministic=True)[0], net._gaussian(pi)[0])


def test_a_discrete_env_is_refused_in_one_line() -> None:
    from rlstudy.algos.ppo import PPOConfig

    with pytest.raises(RLStudyError, match=r"algo.sde .* needs Box actions.*set algo.sde: false"):
        ActorCritic.for_config(OBS, gym.spaces.Discrete(3), PPOConfig(sde=True))


def test_log_std_has_one_entry_per_hidden_unit_and_action() -> None:
    net = network(log_std_init=-2.0)
    assert tuple(net.log_std.shape) == (8, 2)
    assert math.isclose(float(net.log_std.detach().mean()), -2.0)


def test_box_turns_gsde_on_for_box_actions_only() -> None:
    """``sde: box`` (what the PPO classic-control default sets): gSDE on Box actions, a categorical
    policy on discrete ones, no error."""
    from rlstudy.algos.ppo import PPOConfig

    cfg = PPOConfig(sde="box")
    assert ActorCritic.for_config(OBS, ACT, cfg).sde
    discrete = ActorCritic.for_config(OBS, gym.spaces.Discrete(3), cfg)
    assert not discrete.sde and discrete.discrete
    assert not ActorCritic.for_config(OBS, ACT, PPOConfig()).sde


def test_an_outer_noise_kept_gives_its_steps_one_schedule() -> None:
    """A video calls predict (which keeps training's noise aside) at every frame inside one
    ``outside_training``: the frames share its matrices instead of drawing new ones each step."""
    net = network(freq=-1)
    obs = torch.randn(1, 3)
    train = net.act(obs)[0]
    with net.noise_kept():
        first = net.act(obs)[0]
        with net.noise_kept():
            again = net.act(obs)[0]
    torch.testing.assert_close(again, first)
    torch.testing.assert_close(net.act(obs)[0], train)


# --- SAC's actor with gSDE (``TanhGaussianActor(sde=True)``) -------------------------------------


def sac_actor(freq: int = -1, log_std_init: float = -1.0) -> TanhGaussianActor:
    torch.manual_seed(0)
    return TanhGaussianActor(OBS, ACT, NetConfig(hidden=[16, 8]), True, log_std_init, freq)


def test_sac_log_probability_is_the_squashed_gaussian_of_the_state_dependent_std() -> None:
    """By hand: u = mean(s) + z(s) @ W, y = tanh(u), log pi(y) = log N(u; mean, std(s)) - log(1 - y^2)
    per dim with std_j(s) = sqrt(sum_i z_i^2 exp(log_std_ij)^2 + eps); the action is center + scale * y."""
    actor = sac_actor()
    with torch.no_grad():
        actor.log_std.copy_(torch.linspace(-1.5, 0.0, 16).view(8, 2))
    obs = torch.randn(5, 3)
    actor.draw_batch_noise()
    actions, logp = actor.sample(obs)
    z = actor.body(obs)
    mean = actor.mean(z).clamp(-2.0, 2.0)
    u = mean + z @ (actor.log_std.exp() * actor._batch_eps)
    std = (z.pow(2) @ actor.log_std.exp().pow(2) + SDE_EPS).sqrt()
    want = torch.distributions.Normal(mean, std).log_prob(u) - torch.log(1.0 - torch.tanh(u).pow(2))
    torch.testing.assert_close(logp, want.sum(-1), atol=1e-4, rtol=1e-5)
    torch.testing.assert_close(actions, 2.0 * torch.tanh(u))  # ACT is [-2, 2]: center 0, scale 2


def test_sac_batch_noise_is_one_matrix_per_batch_and_reparameterised() -> None:
    """Within a batch every row shares W (SB3: one draw per gradient step), a new draw changes it,
    and the gradient of the sampled actions reaches log_std through W; the hidden layers get none
    through the noise scale (z detached)."""
    actor = sac_actor()
    obs = torch.randn(4, 3)
    actor.draw_batch_noise()
    a1, _ = actor.sample(obs)
    torch.testing.assert_close(actor.sample(obs)[0], a1)
    actor.draw_batch_noise()
    assert not torch.allclose(actor.sample(obs)[0], a1)
    with torch.no_grad():
        actor.mean.weight.zero_()
        actor.mean.bias.zero_()
    actor.sample(obs)[0].sum().backward()
    assert actor.log_std.grad is not None and actor.log_std.grad.abs().sum() > 0
    for p in actor.body.parameters():
        assert p.grad is None or p.grad.abs().sum() == 0


def test_sac_acting_holds_each_envs_matrix_for_sample_freq_steps() -> None:
    actor = sac_actor(freq=3)
    obs = torch.randn(4, 3)
    acts = [actor.explore(obs) for _ in range(7)]
    for t in (1, 2, 4, 5):
        torch.testing.assert_close(acts[t], acts[t - 1])
    assert not torch.allclose(acts[3], acts[2]) and not torch.allclose(acts[6], acts[5])
    same = actor.explore(obs[:1].expand(4, 3))
    assert not torch.allclose(same[0], same[1])  # one matrix per env
    actor.noise.reset()
    assert not torch.allclose(actor.explore(obs), acts[6])


def test_sac_gsde_mean_is_clipped_before_the_tanh() -> None:
    actor = sac_actor()
    with torch.no_grad():
        actor.mean.bias.fill_(50.0)
    mean, _ = actor(torch.randn(3, 3))
    assert float(mean.detach().max()) == TanhGaussianActor.MEAN_CLIP
    torch.testing.assert_close(actor.mode(torch.randn(3, 3)), torch.full((3, 2), 2.0 * math.tanh(2.0)))


@pytest.mark.parametrize("freq", [-1, 3])
def test_sac_update_redraws_the_acting_matrices_only_without_a_sample_freq(freq: int) -> None:
    """sde_sample_freq -1: SAC's acting matrices last until the next update (a train_freq boundary);
    3: every 3 acting steps whatever the updates do. Acting inside ``outside_training`` leaves them
    alone."""
    from rlstudy.algos.sac import SAC, SACConfig
    from rlstudy.data.replay import Transitions

    torch.manual_seed(0)
    cfg = SACConfig(sde=True, sde_sample_freq=freq, net=NetConfig(hidden=[16, 16]))
    algo = SAC(cfg, OBS, ACT, "cpu", 1000)
    obs = torch.randn(2, 3)
    a = algo.act(obs)[0]
    with algo.outside_training():
        assert not torch.allclose(algo.act(obs)[0], a)
    torch.testing.assert_close(algo.act(obs)[0], a)
    b = 8
    batch = Transitions(
        obs=torch.randn(b, 3),
        actions=torch.rand(b, 2) * 4 - 2,
        rewards=torch.randn(b),
        next_obs=torch.randn(b, 3),
        terminated=torch.zeros(b),
        truncated=torch.zeros(b),
    )
    held = algo.actor.noise.matrices
    assert held is not None
    algo.update(batch)
    algo.act(obs)  # the third step of the matrix's life with freq 3
    now = algo.actor.noise.matrices
    assert now is not None and torch.equal(now, held) == (freq == 3)


def test_sac_sde_state_survives_a_checkpoint() -> None:
    from rlstudy.algos.sac import SAC, SACConfig

    torch.manual_seed(0)
    cfg = SACConfig(sde=True, sde_sample_freq=5, net=NetConfig(hidden=[16, 16]))
    algo = SAC(cfg, OBS, ACT, "cpu", 1000)
    obs = torch.randn(2, 3)
    algo.act(obs)
    algo.act(obs)
    state = algo.state_dict()
    want = [algo.act(obs)[0] for _ in range(4)]
    other = SAC(cfg, OBS, ACT, "cpu", 1000)
    other.load_state_dict(state)
    got = [other.act(obs)[0] for _ in range(2)]  # the first two of the matrix's life left: same actions
    torch.testing.assert_close(got, want[:2])
