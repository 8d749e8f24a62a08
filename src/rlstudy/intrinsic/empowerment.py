"""Empowerment by mutual-information estimation (Kumar 2018, https://arxiv.org/abs/1810.05533;
Klyubin, Polani and Nehaniv 2005, https://doi.org/10.1109/CEC.2005.1554676).

Empowerment of a state is the channel capacity from an action to the next state,
E(s) = max_omega I(A; S' | S = s), the most the agent's action can tell about where it lands. The MI is
estimated with MINE (Belghazi et al. 2018, https://arxiv.org/abs/1801.04062): for any statistics
network T,

    I(A; S' | s) >= E_joint[T] - log E_marginal[exp T]                          (Donsker-Varadhan, DV)

with joint samples (a, s') ~ omega(a|s) p(s'|s, a) and marginal ones (a, s') ~ omega(a|s) p(s'|s).
The networks, each trained (one Adam over all of them):

    phi        encoder (a CNN on pixels, ``cnn``: Nature by default; an MLP on vectors) and
    T          T(phi(s), a, phi(s')), the critic:
               trained on the batch's real transitions by the Jensen-Shannon bound (default; Hjelm et
               al. 2019, https://arxiv.org/abs/1808.06670, eq. 4, with the softplus scale beta)
                   L_T = -( E_joint[-softplus_beta(-T)] - E_marginal[softplus_beta(T)] )
               or by the DV bound; marginal samples pair each (s, s') with an action shuffled within
               the batch. The MINE objective is what shapes phi (no frozen random encoding).
    f          forward model phi(s') ~ f(phi(s), a), MSE on real transitions (phi held fixed).
    omega      source policy omega(a | s) (categorical; a tanh-Gaussian for Box actions), trained to
               maximise the DV bound at each state with samples from the model f, T held fixed:
               Discrete: exactly, over all action pairs (a, a'): joint (a, f(s, a)), marginal
               (a, f(s, a')) with a, a' ~ omega independently; Box: K reparameterised samples per
               state, marginal pairs by shuffling them within the state.

    E_hat(s)   the DV bound under omega at s (nats; with the JS critic, T * beta is the log ratio)
    reward     ``reward: state`` (default): r_int(s, a, s') = weight * E_hat(s'), the agent is paid for
               reaching states where its next action has influence (the thesis's eq. 4.14 pays
               eta * max_omega I(S', A | S), a quantity of the state, not of the step taken);
               ``reward: pointwise``: weight times the pointwise bound of the step itself,
                   g(s, a, s') - log mean_a' exp g(s, a', s')
               with g the critic's log ratio and a' every action (Box: K fixed points spread over
               the action box), the log ratio of p(s' | s, a) to p(s' | s) under a uniform choice of
               action; its mean over uniformly drawn actions is a lower bound on I(A; S' | s) for
               that source whatever the critic (Barber and Agakov's, with q(a | s, s') proportional
               to exp g). It pays for steps whose outcome the action taken tells apart from the
               other actions'. A caveat: the critic learns from the batch's actions shuffled across
               states, so where the behaviour's action depends on the state, g also carries that
               dependence (I(A; S, S'), not only I(A; S' | S)), and so does this reward: it then
               pays for acting predictably too. The state estimate is a DV bound on the model's
               channel for any critic and has no such term.

No target networks (the thesis code declared two and never used them).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import gymnasium as gym
import torch
from pydantic import Field
from torch import nn

from rlstudy.intrinsic.base import (
    IMBatch,
    IntrinsicMethodConfig,
    IntrinsicReward,
    PixelEncoder,
    make_im_encoder,
    seeded,
)
from rlstudy.nets.heads import frozen
from rlstudy.nets.mlp import ACTIVATIONS, mlp


class EmpowermentConfig(IntrinsicMethodConfig):
    name: Literal["empowerment"] = "empowerment"
    """Empowerment by MINE (Kumar 2018)."""
    bound: Literal["js", "dv"] = "js"
    """MINE bound the critic is trained on: Jensen-Shannon (stable) or Donsker-Varadhan."""
    softplus_beta: float = Field(1.0, gt=0.0)
    """Softplus scale beta of the Jensen-Shannon bound (the thesis's 1)."""
    weight: float = Field(0.01, gt=0.0)
    """Reward scale: r_int = weight * empowerment estimate (the thesis's 0.01)."""
    reward: Literal["state", "pointwise"] = "state"
    """What a step earns: ``state`` the estimate E_hat(s') of the state reached, ``pointwise`` the
    pointwise MINE bound of the transition (s, a, s') taken."""
    action_samples: int = Field(8, ge=2)
    """Box actions: source-policy samples per state for the estimate (Discrete sums over all actions)."""
    feature_dim: int = Field(64, ge=1)
    """Width of phi's features on vector observations (pixels: the CNN's width)."""
    hidden: list[int] = Field(default_factory=lambda: [128], min_length=1)
    """Hidden widths of the encoder MLP (vectors), the forward model, the source policy and the critic."""
    activation: Literal["tanh", "relu", "elu"] = "relu"
    """Activation between hidden layers."""
    cnn: PixelEncoder = "nature"
    """Encoder on pixels: ``nature`` (the Nature DQN CNN, 512 features), ``thesis`` (its thesis
    variant, 128) or ``icm`` (the ICM paper's four 32x3x3/2 ELU convolutions on 42x42 frames, 288)."""


def _softplus(x: torch.Tensor, beta: float) -> torch.Tensor:
    return nn.functional.softplus(x, beta=beta)


def mine_bound(
    t_joint: torch.Tensor,
    w_joint: torch.Tensor,
    t_marg: torch.Tensor,
    w_marg: torch.Tensor,
    kind: Literal["js", "dv"],
    beta: float = 1.0,
) -> torch.Tensor:
    """A MINE lower bound per row from weighted critic values.

    t_joint, w_joint: (B, J) critic values on joint samples and their weights (each row sums to 1);
    t_marg, w_marg: (B, M) the same for marginal samples. Returns (B,):
        dv: sum_j w_j t_j - log sum_m w_m exp(t_m)
        js: sum_j w_j (-softplus_beta(-t_j)) - sum_m w_m softplus_beta(t_m)
    """
    if kind == "dv":
        log_w = torch.log(w_marg.clamp(min=1e-30))
        return (w_joint * t_joint).sum(-1) - torch.logsumexp(t_marg + log_w, dim=-1)
    return (w_joint * -_softplus(-t_joint, beta)).sum(-1) - (w_marg * _softplus(t_marg, beta)).sum(-1)


class Critic(nn.Module):
    """T(phi(s), a, phi(s')) -> R. The first layer is split by input, so a grid of K x K (action,
    next-state) pairs per state costs K^2 additions of hidden vectors, not K^2 first layers."""

    def __init__(self, d: int, a_dim: int, hidden: list[int], activation: str) -> None:
        super().__init__()
        self.s = nn.Linear(d, hidden[0])
        self.a = nn.Linear(a_dim, hidden[0], bias=False)
        self.n = nn.Linear(d, hidden[0], bias=False)
        self.act = ACTIVATIONS[activation]()
        self.rest = mlp(hidden[0], hidden[1:], 1, activation)

    def forward(self, z: torch.Tensor, a: torch.Tensor, z_next: torch.Tensor) -> torch.Tensor:
        """z (B, d), a (B, A), z_next (B, d) -> (B,)."""
        return self.rest(self.act(self.s(z) + self.a(a) + self.n(z_next))).squeeze(-1)

    def grid(self, z: torch.Tensor, a: torch.Tensor, z_next: torch.Tensor) -> torch.Tensor:
        """z (B, d), a (B, K, A), z_next (B, K, d) -> (B, K, K): entry [b, i, j] = T(z_b, a_bi, z_next_bj)."""
        h = self.s(z)[:, None, None] + self.a(a)[:, :, None] + self.n(z_next)[:, None, :]
        return self.rest(self.act(h)).squeeze(-1)


class Empowerment(IntrinsicReward):
    """Empowerment over transitions; reads ``obs``, ``actions`` and ``next_obs`` (what the learner sees)."""

    cfg: EmpowermentConfig

    def __init__(
        self,
        cfg: EmpowermentConfig,
        obs_space: gym.Space,
        action_space: gym.Space,
        device: torch.device | str = "cpu",
        seed: int = 0,
    ) -> None:
        super().__init__(cfg, obs_space, action_space, device, seed)
        with seeded(seed):
            self.encoder = make_im_encoder(obs_space, cfg.cnn, cfg.hidden, cfg.feature_dim, cfg.activation)
            d, a_dim = self.encoder.out_dim, self.action_dim
            self.forward_model = mlp(d + a_dim, cfg.hidden, d, cfg.activation)
            self.source = mlp(d, cfg.hidden, a_dim if self.discrete else 2 * a_dim, cfg.activation)
            self.critic = Critic(d, a_dim, cfg.hidden, cfg.activation)
        self.nets = nn.ModuleDict(
            {
                "encoder": self.encoder,
                "forward_model": self.forward_model,
                "source": self.source,
                "critic": self.critic,
            }
        ).to(self.device)
        self.opt = self.adam(self.nets)
        self.eye = torch.eye(a_dim, device=self.device)
        self.eval_eps = torch.randn(cfg.action_samples, a_dim, generator=self.generator, device=self.device)
        """Box actions: the fixed noise (K, A) of the estimate, so a reward is a function of the state alone."""

    def modules(self) -> dict[str, nn.Module]:
        return {"empowerment": self.nets}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"empowerment": self.opt}

    def _log_ratio(self, t: torch.Tensor) -> torch.Tensor:
        """The critic's output as a log density ratio: beta * T for the JS critic, T for DV."""
        return t if self.cfg.bound == "dv" else self.cfg.softplus_beta * t

    def _source_actions(
        self, z: torch.Tensor, fresh: bool
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Action features (B, K, A) the grid uses and the weights of its joint (B, K) and marginal
        (B, K*K) cells. Discrete: K = n, every action, weighted by omega; Box: K reparameterised
        samples from omega, with new noise from the module's generator when ``fresh`` (training),
        else the fixed ``eval_eps`` (the estimate and the reward)."""
        b = z.shape[0]
        if self.discrete:
            w = torch.softmax(self.source(z), dim=-1)
            a = self.eye.expand(b, -1, -1)
            return a, w, (w[:, :, None] * w[:, None, :]).reshape(b, -1)
        k, a_dim = self.cfg.action_samples, self.action_dim
        mean, log_std = self.source(z).chunk(2, dim=-1)
        log_std = log_std.clamp(-5.0, 2.0)
        if fresh:
            eps = torch.randn(b, k, a_dim, generator=self.generator, device=self.device)
        else:
            eps = self.eval_eps.expand(b, -1, -1)
        u = mean[:, None] + log_std.exp()[:, None] * eps
        a = torch.tanh(u) if self.bounded_actions else u
        w_joint = torch.full((b, k), 1.0 / k, device=self.device)
        off = 1.0 - torch.eye(k, device=self.device)
        w_marg = (off / off.sum()).reshape(1, -1).expand(b, -1)
        return a, w_joint, w_marg

    def _model_bound(self, z: torch.Tensor, fresh: bool = False) -> torch.Tensor:
        """The DV bound under omega with next states from the forward model, per state (B,)."""
        b = z.shape[0]
        a, w_joint, w_marg = self._source_actions(z, fresh)
        k = a.shape[1]
        z_rep = z[:, None].expand(-1, k, -1)
        z_next = self.forward_model(torch.cat([z_rep, a], dim=-1))
        g = self._log_ratio(self.critic.grid(z, a, z_next))
        return mine_bound(torch.diagonal(g, dim1=1, dim2=2), w_joint, g.reshape(b, -1), w_marg, "dv")

    @torch.no_grad()
    def empowerment(self, obs: torch.Tensor) -> torch.Tensor:
        """The estimate E_hat(s) in nats for observations (*L, *obs) -> (*L,)."""
        lead = obs.shape[: obs.dim() - self.obs_rank]
        flat = obs.reshape(-1, *obs.shape[len(lead) :])
        return self._model_bound(self.encoder(flat)).reshape(lead)

    def _reference_actions(self) -> torch.Tensor:
        """The actions a' (K, A) the pointwise bound compares the one taken with, each weighted 1 / K:
        every action (Discrete); K fixed points spread uniformly over the action box in feature space,
        [-1, 1]^A, made from ``eval_eps`` (bounded Box), or ``eval_eps`` itself (unbounded Box)."""
        if self.discrete:
            return self.eye
        if self.bounded_actions:
            return torch.erf(self.eval_eps / 2**0.5)  # N(0, 1) -> uniform on [-1, 1]
        return self.eval_eps

    def _pointwise(self, z: torch.Tensor, actions: torch.Tensor, z_next: torch.Tensor) -> torch.Tensor:
        """The pointwise bound of real transitions (B,): g(z, a, z') - log mean_a' exp g(z, a', z'), g the
        critic's log ratio, a' the reference actions: the log ratio of p(s' | s, a) to p(s' | s) under
        a uniform choice of action, by the critic. Where s' does not depend on the action, g does not
        either (at the critic's optimum) and the reward is 0."""
        ref = self._reference_actions()
        g_all = self._log_ratio(self.critic.grid(z, ref.expand(z.shape[0], -1, -1), z_next[:, None]))
        g_real = self._log_ratio(self.critic(z, self.action_features(actions), z_next))
        return g_real - (torch.logsumexp(g_all.squeeze(-1), dim=-1) - math.log(ref.shape[0]))

    def _reward_of(self, z: torch.Tensor, actions: torch.Tensor, z_next: torch.Tensor) -> torch.Tensor:
        if self.cfg.reward == "pointwise":
            return self.cfg.weight * self._pointwise(z, actions, z_next)
        return self.cfg.weight * self._model_bound(z_next)

    def _reward(self, batch: IMBatch) -> torch.Tensor:
        if self.cfg.reward == "state":  # phi(s) is not needed
            return self.cfg.weight * self._model_bound(self.encoder(batch.next_obs))
        z, z_next = batch.encode_pair(self.encoder)
        return self._reward_of(z, batch.actions, z_next)

    def extra_state(self) -> dict[str, Any]:
        return {"eval_eps": self.eval_eps}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        self.eval_eps = state["eval_eps"].to(self.device).clone()

    def _update(self, batch: IMBatch) -> dict[str, torch.Tensor | float]:
        z, z_next = batch.encode_pair(self.encoder)
        return self._learn(z, z_next, batch.actions)

    def _reward_and_update(self, batch: IMBatch) -> tuple[torch.Tensor, dict[str, torch.Tensor | float]]:
        # One encoder pass serves both: the reward reads phi(s) and phi(s') before the step.
        z, z_next = batch.encode_pair(self.encoder)
        with torch.no_grad():
            r = self._reward_of(z, batch.actions, z_next)
        return r, self._learn(z, z_next, batch.actions)

    def _learn(
        self, z: torch.Tensor, z_next: torch.Tensor, actions: torch.Tensor
    ) -> dict[str, torch.Tensor | float]:
        """The critic's, forward model's and source policy's losses and one optimizer step."""
        cfg = self.cfg
        b = z.shape[0]
        a = self.action_features(actions)
        # Critic and encoder on real transitions; marginal: actions shuffled within the batch.
        perm = torch.randperm(b, generator=self.generator, device=self.device)
        t_joint, t_marg = self.critic(z, a, z_next), self.critic(z, a[perm], z_next)
        uniform = torch.full((1, b), 1.0 / b, device=self.device)
        critic_bound = mine_bound(t_joint[None], uniform, t_marg[None], uniform, cfg.bound, cfg.softplus_beta)
        critic_loss = -critic_bound.mean()
        # Forward model in feature space, phi held fixed.
        pred = self.forward_model(torch.cat([z.detach(), a], dim=-1))
        forward_loss = 0.5 * (pred - z_next.detach()).pow(2).sum(-1).mean()
        # Source policy: maximise the model-based DV bound; the critic and the model held fixed.
        with frozen(self.critic, self.forward_model):
            source_bound = self._model_bound(z.detach(), fresh=True)
        source_loss = -source_bound.mean()
        loss = critic_loss + forward_loss + source_loss
        self.step(loss, self.opt, list(self.nets.parameters()))
        return {
            "loss_critic": critic_loss.detach(),
            "loss_forward": forward_loss.detach(),
            "loss_source": source_loss.detach(),
            "empowerment": source_bound.detach().mean(),
        }
