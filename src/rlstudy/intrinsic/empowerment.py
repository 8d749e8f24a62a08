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
               or by the DV bound. Marginal samples: ``reward: state``, each (s, s') paired with an
               action shuffled within the batch; ``reward: pointwise``, each (s, s') with actions from
               b(. | s) at the same state (Discrete: every action, weighted by b, the expectation
               exactly; Box: ``action_samples`` draws from the module's generator), b held fixed
               there. The MINE objective is what shapes phi (no frozen random encoding).
    b          ``reward: pointwise`` only: a behaviour model b(a | phi(s)) of the actions the batch
               holds (categorical; a tanh-Gaussian for bounded Box actions, a Gaussian otherwise),
               fitted by maximum likelihood (phi held fixed).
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
                   g(s, a, s') - log sum_a' b(a' | s) exp g(s, a', s')
               with g the critic's log ratio and a' the behaviour model's actions at s (Discrete:
               every action, weighted by b; Box: K draws from b with the fixed ``eval_eps``), which
               is log q(a | s, s') - log b(a | s) with q(a | s, s') proportional to b(a | s) exp g, so
               its mean over the behaviour's actions is Barber and Agakov's lower bound on
               I(A; S' | s) under the behaviour whatever the critic, plus b's misfit KL(pi_b || b). With
               joint actions from the behaviour pi_b and marginal ones from some q(a | s), the
               critic's optimum is log p(a | s, s') / q(a | s) (plus a function of (s, s'), which the
               reward cancels); where s' is noise that is log pi_b(a | s) / q(a | s), 0 only if q is
               the behaviour at that state. Hence b for the critic's marginal and for the
               reference: at the optimum the reward is log p(s' | s, a) / p(s' | s) with p(s' | s)
               under the behaviour at s, 0 on noise whatever the behaviour (deterministic and
               state-dependent included), and log(#actions) on steps the action controls where the
               behaviour is uniform. The actions shuffled across the batch (q = p(a)) made g carry
               log pi_b(a | s) / p(a), I(A; S, S') rather than I(A; S' | S): the reward paid for
               acting predictably (log 4 per step on the controllability toy's noise under a
               behaviour that is a function of the state). What this reward cannot be is the log
               ratio under a uniform choice of action: p(s' | s, a') for an action a' the behaviour
               never takes at s is not in the data, and a critic queried there (trained with b's
               vanishing marginal weight on it) paid about 1 nat on that same noise. So it is the
               step's information under the behaviour: it shrinks where the behaviour is
               predictable, and is 0 on every step where the behaviour is deterministic, controlled
               or not. Learning the critic from model samples instead has the same gap: the forward
               model is deterministic and extrapolates to the actions never taken.
               ``reward: state`` keeps the shuffled marginal: its estimate is a DV bound on the
               model's channel under omega for any critic; the shuffle's term log pi_b(a | s) / p(a)
               does not depend on s', so on noise it leaves the bound <= 0 (Jensen), and on a channel
               where s' determines a it cancels (the critic is log p(s' | s, a) - log p(a)), whereas
               the conditional critic, log p(s' | s, a) - log pi_b(a | s) there, gave a looser state
               estimate under a state-dependent behaviour (1.08 nats against the shuffle's 1.37, true
               log 4, on the toy's controlled part with the action chosen by the state 80% of the
               time). Under ``reward: pointwise`` E_hat (logged as ``empowerment``) uses the
               conditional critic.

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
    """Softplus scale beta of the Jensen-Shannon bound (the thesis's 1); refused with ``bound: dv``,
    which has no softplus."""
    weight: float = Field(1.0, gt=0.0)
    """Reward scale: r_int = weight * empowerment estimate (the thesis's eta, 0.01 in its preset).
    Under ``normalize: true`` the normaliser divides it out, so a weight other than 1 is refused there:
    size the bonus with ``coef`` (a small weight there only let the normaliser's epsilon act)."""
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

    def inert(self, on_policy: bool) -> str | None:
        if self.scale_cancelled("weight"):
            return self.scale_refusal("weight", "weight * empowerment")
        if self.changed("softplus_beta") and self.bound == "dv":
            return "intrinsic.softplus_beta shapes the js bound only; with intrinsic.bound=dv leave it out"
        return super().inert(on_policy)

    def inert_on(self, obs_space: gym.Space, action_space: gym.Space) -> str | None:
        if self.changed("action_samples") and isinstance(action_space, gym.spaces.Discrete):
            return (
                "intrinsic.action_samples applies to Box actions only; with Discrete actions the estimate "
                "sums over every action: leave it out"
            )
        return self._space_key(obs_space, pixels_only=("cnn",), vectors_only=("feature_dim",))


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
            # Built last, so the other networks' initial weights do not depend on whether it exists.
            self.behaviour = (
                mlp(d, cfg.hidden, a_dim if self.discrete else 2 * a_dim, cfg.activation)
                if cfg.reward == "pointwise"
                else None
            )
            """``reward: pointwise`` only: b(a | phi(s)), phi(s) (B, d) -> logits (B, n) for Discrete, the
            mean and log std (B, 2A) of a Gaussian over the action features (bounded Box: over their
            atanh, a tanh-Gaussian) for Box."""
        nets: dict[str, nn.Module] = {
            "encoder": self.encoder,
            "forward_model": self.forward_model,
            "source": self.source,
            "critic": self.critic,
        }
        if self.behaviour is not None:
            nets["behaviour"] = self.behaviour
        self.nets = nn.ModuleDict(nets).to(self.device)
        self.opt = self.adam(self.nets)
        self.eye = torch.eye(a_dim, device=self.device)
        k = 0 if self.discrete else cfg.action_samples  # Discrete sums over every action
        self.eval_eps = torch.randn(k, a_dim, generator=self.generator, device=self.device)
        """Box actions: the fixed noise (K, A) of the estimate, so a reward is a function of the state
        alone; (0, A) for Discrete actions, which draw nothing."""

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
        k = self.cfg.action_samples
        mean, log_std = self.source(z).chunk(2, dim=-1)
        a = self._gaussian_samples(mean, log_std.clamp(-5.0, 2.0), fresh)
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

    _ATANH_CLAMP = 1.0 - 1e-3
    """Bounded Box: action features are clamped to +-this before atanh (actions on the bounds)."""

    def _behaviour_params(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """b(. | z) for z (B, d). Discrete: log-probabilities (B, n) and an empty tensor; Box: the mean
        and log std (B, A) each of the Gaussian (bounded Box: over atanh of the features)."""
        assert self.behaviour is not None, "the behaviour model exists with reward: pointwise only"
        out = self.behaviour(z)
        if self.discrete:
            return torch.log_softmax(out, dim=-1), out.new_empty(0)
        mean, log_std = out.chunk(2, dim=-1)
        return mean, log_std.clamp(-5.0, 2.0)

    def _behaviour_nll(self, z: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        """-log b(a | z) (B,) of action features a (B, A), up to terms free of b's parameters (the
        Gaussian's log sqrt(2 pi) and, bounded Box, the tanh Jacobian)."""
        p, log_std = self._behaviour_params(z)
        if self.discrete:
            return -(p * a).sum(-1)
        u = torch.atanh(a.clamp(-self._ATANH_CLAMP, self._ATANH_CLAMP)) if self.bounded_actions else a
        return (0.5 * ((u - p) / log_std.exp()).pow(2) + log_std).sum(-1)

    def _behaviour_actions(self, z: torch.Tensor, fresh: bool) -> tuple[torch.Tensor, torch.Tensor]:
        """Actions a' (B, K, A) drawn from (or spanning) the behaviour model b(. | z) at each state and
        their log weights (B, K) (each row's weights sum to 1): the critic's marginal (training) and the
        pointwise reward's reference. Discrete: K = n, every action, weighted by b (the expectation
        exactly); Box: K samples, each weighted 1 / K, with new noise from the module's generator when
        ``fresh`` (training), else the fixed ``eval_eps`` (the reward)."""
        b = z.shape[0]
        p, log_std = self._behaviour_params(z)
        if self.discrete:
            return self.eye.expand(b, -1, -1), p
        k = self.cfg.action_samples
        return self._gaussian_samples(p, log_std, fresh), torch.full((b, k), -math.log(k), device=self.device)

    def _gaussian_samples(self, mean: torch.Tensor, log_std: torch.Tensor, fresh: bool) -> torch.Tensor:
        """``action_samples`` = K action features (B, K, A) of a diagonal Gaussian (mean, log_std (B, A)),
        squashed by tanh for bounded Box actions; new noise from the module's generator when ``fresh``
        (training), else the fixed ``eval_eps`` (estimates and rewards, functions of the state alone)."""
        b, k = mean.shape[0], self.cfg.action_samples
        if fresh:
            eps = torch.randn(b, k, self.action_dim, generator=self.generator, device=self.device)
        else:
            eps = self.eval_eps.expand(b, -1, -1)
        u = mean[:, None] + log_std.exp()[:, None] * eps
        return torch.tanh(u) if self.bounded_actions else u

    def _pointwise(self, z: torch.Tensor, actions: torch.Tensor, z_next: torch.Tensor) -> torch.Tensor:
        """The pointwise bound of real transitions (B,): g(z, a, z') - log sum_a' b(a' | z) exp g(z, a', z'),
        g the critic's log ratio, a' the behaviour model's actions at the same state (Discrete: every
        action, weighted by b; Box: K draws with the fixed ``eval_eps``, each 1 / K): the log ratio of
        p(s' | s, a) to p(s' | s) under the behaviour at s, by the critic. Where s' does not depend on
        the action, that is 0 whatever the behaviour (at the critic's optimum)."""
        ref, log_w = self._behaviour_actions(z, fresh=False)
        g_all = self._log_ratio(self.critic.grid(z, ref, z_next[:, None])).squeeze(-1)
        g_real = self._log_ratio(self.critic(z, self.action_features(actions), z_next))
        return g_real - torch.logsumexp(g_all + log_w, dim=-1)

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
        """The critic's, forward model's, source policy's (and, ``reward: pointwise``, the behaviour
        model's) losses and one optimizer step. z, z_next (B, d), actions as the batch holds them."""
        cfg = self.cfg
        b = z.shape[0]
        a = self.action_features(actions)
        uniform = torch.full((1, b), 1.0 / b, device=self.device)
        t_joint = self.critic(z, a, z_next)  # critic and encoder on the real transitions (B,)
        terms: dict[str, torch.Tensor | float] = {}
        if self.behaviour is None:  # reward: state: marginal, actions shuffled within the batch
            perm = torch.randperm(b, generator=self.generator, device=self.device)
            t_marg, w_marg = self.critic(z, a[perm], z_next)[None], uniform
            behaviour_loss = torch.zeros((), device=self.device)
        else:
            # Behaviour model b(a | phi(s)) by maximum likelihood on the batch's actions, phi held fixed.
            behaviour_loss = self._behaviour_nll(z.detach(), a).mean()
            terms["loss_behaviour"] = behaviour_loss.detach()
            # Marginal: each (s, s') with actions from b(. | s) at the same state (b held fixed), so the
            # optimum is log p(s' | s, a) / p(s' | s) under the behaviour at s (a function of (s, s')
            # aside), not the shuffle's log p(a | s, s') / p(a): I(A; S' | S), not I(A; S, S').
            with torch.no_grad():
                ref, log_w = self._behaviour_actions(z.detach(), fresh=True)
            t_marg = self.critic.grid(z, ref, z_next[:, None]).reshape(1, -1)  # (1, B*K)
            w_marg = (log_w.exp() / b).reshape(1, -1)
        critic_bound = mine_bound(t_joint[None], uniform, t_marg, w_marg, cfg.bound, cfg.softplus_beta)
        critic_loss = -critic_bound.mean()
        # Forward model in feature space, phi held fixed.
        pred = self.forward_model(torch.cat([z.detach(), a], dim=-1))
        forward_loss = 0.5 * (pred - z_next.detach()).pow(2).sum(-1).mean()
        # Source policy: maximise the model-based DV bound; the critic and the model held fixed.
        with frozen(self.critic, self.forward_model):
            source_bound = self._model_bound(z.detach(), fresh=True)
        source_loss = -source_bound.mean()
        loss = critic_loss + behaviour_loss + forward_loss + source_loss
        self.step(loss, self.opt, list(self.nets.parameters()))
        return {
            "loss_critic": critic_loss.detach(),
            **terms,
            "loss_forward": forward_loss.detach(),
            "loss_source": source_loss.detach(),
            "empowerment": source_bound.detach().mean(),
        }
