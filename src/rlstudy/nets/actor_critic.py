"""The actor-critic network of the on-policy learners (PPO, A2C, REINFORCE).

Vector observations: separate actor and critic MLPs (as SB3 and CleanRL). Pixels: one shared CNN
encoder with linear actor and critic heads. Discrete actions: categorical logits. Box actions: a
diagonal Gaussian with a state-independent log-std, or with ``sde`` generalised state-dependent
exploration (gSDE, Raffin et al. 2022): the noise is z(s) @ W, z(s) the actor's last hidden layer
(detached) and W (per env, drawn from N(0, exp(log_std)^2), log_std of shape (hidden, A)) kept for
``sde_sample_freq`` steps or for the rollout; the log-probability is that of the Gaussian of std
sqrt(z(s)^2 @ exp(log_std)^2) (independent of W). The stored action is unclipped (the algorithm
clips what the env receives). ``value_heads`` 2: the critic ends in two outputs on one trunk, V1 and
V2, one per reward stream (Burda et al. 2018's two value heads); the network returns values (B, 2)
and ``act`` adds ``value2`` to its extras.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import gymnasium as gym
import torch
from torch import nn

from rlstudy.config.schema import NetConfig, OnPolicyConfig
from rlstudy.errors import RLStudyError
from rlstudy.nets.cnn import ImageEncoder
from rlstudy.nets.heads import (
    categorical_logp,
    categorical_logp_entropy,
    categorical_sample,
    gaussian_logp_entropy,
    make_encoder,
)
from rlstudy.nets.mlp import mlp, mlp_out_dim

SDE_EPS = 1e-6
"""Added to gSDE's variance before the root (as SB3), so a zero hidden layer still gives a density."""


class ActorCritic(nn.Module):
    def __init__(
        self,
        obs_space: gym.Space,
        action_space: gym.Space,
        net: NetConfig,
        log_std_init: float = 0.0,
        value_heads: int = 1,
        sde: bool = False,
        sde_sample_freq: int = -1,
    ) -> None:
        super().__init__()
        if value_heads not in (1, 2):
            raise ValueError(f"value_heads must be 1 or 2, got {value_heads}")
        self.value_heads = value_heads
        self.discrete = isinstance(action_space, gym.spaces.Discrete)
        if isinstance(action_space, gym.spaces.Discrete):
            out = int(action_space.n)
        else:
            assert action_space.shape is not None
            out = int(action_space.shape[0])
        enc = make_encoder(obs_space, net)
        self.encoder = enc  # a CNN for pixels; flatten / one-hot (no parameters) otherwise
        hidden = [] if isinstance(enc, ImageEncoder) else net.hidden
        ortho = net.ortho_init
        self.actor = mlp(enc.out_dim, hidden, out, net.activation, ortho, out_gain=0.01)
        self.critic = mlp(enc.out_dim, hidden, value_heads, net.activation, ortho, out_gain=1.0)
        self.sde = sde
        self.sde_sample_freq = sde_sample_freq
        self._noise: torch.Tensor | None = None  # gSDE: (N, hidden, A) noise matrices, one per env
        # acting steps since reset_noise (the rollout's start); the matrices are redrawn at multiples of freq
        self._noise_age = 0
        self._kept = 0  # how deep inside noise_kept acting is
        if sde:
            if self.discrete:
                raise ValueError("gSDE (algo.sde) needs Box actions")
            latent = mlp_out_dim(enc.out_dim, hidden)
            self.log_std = nn.Parameter(torch.full((latent, out), log_std_init))
        elif not self.discrete:
            self.log_std = nn.Parameter(torch.full((out,), log_std_init))

    @classmethod
    def for_config(
        cls, obs_space: gym.Space, action_space: gym.Space, cfg: OnPolicyConfig, value_heads: int = 1
    ) -> ActorCritic:
        """The network an on-policy config (``OnPolicyConfig``) asks for: its ``net``,
        ``log_std_init``, ``sde`` and ``sde_sample_freq``."""
        box = isinstance(action_space, gym.spaces.Box)
        if cfg.sde is True and not box:
            raise RLStudyError(
                f"algo.sde (gSDE) needs Box actions but this env has {action_space}; set algo.sde: false "
                "(or 'box': gSDE only where the actions are Box)"
            )
        return cls(
            obs_space,
            action_space,
            cfg.net,
            cfg.log_std_init,
            value_heads,
            sde=box and cfg.sde in (True, "box"),
            sde_sample_freq=cfg.sde_sample_freq,
        )

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(policy output, value): the output is the logits or the mean (B, A), with gSDE the mean and
        the detached last hidden layer side by side (B, A + hidden); the value (B,), or (B, 2) with two
        value heads."""
        x = self.encoder(obs)
        v = self.critic(x)
        v = v.squeeze(-1) if self.value_heads == 1 else v
        if not self.sde:
            return self.actor(x), v
        z = self.actor[:-1](x)
        return torch.cat([self.actor[-1](z), z.detach()], -1), v

    def _mean_latent(self, pi: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """gSDE's policy output split into the mean (B, A) and the hidden layer z(s) (B, hidden)."""
        return pi.split([self.log_std.shape[1], self.log_std.shape[0]], -1)

    def _gaussian(self, pi: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(mean, log-std) of the action's Gaussian, (B, A) or (A,) for the log-std."""
        if not self.sde:
            return pi, self.log_std
        mean, z = self._mean_latent(pi)
        var = z.pow(2) @ (2.0 * self.log_std).exp()
        return mean, 0.5 * (var + SDE_EPS).log()

    def logp_entropy(self, pi: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if self.discrete:
            return categorical_logp_entropy(pi, actions)
        mean, log_std = self._gaussian(pi)
        return gaussian_logp_entropy(mean, log_std, actions)

    def reset_noise(self) -> None:
        """gSDE: the next act draws new noise matrices (the learner calls it when a rollout ends)."""
        self._noise, self._noise_age = None, 0

    @contextmanager
    def noise_kept(self) -> Iterator[None]:
        """Acting inside this (evaluation, video, ``predict``) draws noise matrices of its own, on the
        same schedule, and leaves training's as they were, so it does not change the training run. Inside
        an outer ``noise_kept`` it changes nothing (a video's steps share one schedule)."""
        if self._kept:
            yield
            return
        kept = self._noise, self._noise_age
        self.reset_noise()
        self._kept += 1
        try:
            yield
        finally:
            self._kept -= 1
            self._noise, self._noise_age = kept

    def _sde_noise(self, z: torch.Tensor) -> torch.Tensor:
        """z(s) @ W_env for a batch (N, hidden) -> (N, A), drawing W when due."""
        n = z.shape[0]
        freq = self.sde_sample_freq
        due = self._noise is None or self._noise.shape[0] != n or (freq > 0 and self._noise_age % freq == 0)
        if due:
            std = self.log_std.exp()
            self._noise = torch.randn((n, *std.shape), device=std.device) * std
        self._noise_age += 1
        assert self._noise is not None
        return torch.bmm(z.unsqueeze(1), self._noise).squeeze(1)

    def act(
        self, obs: torch.Tensor, deterministic: bool = False
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Actions for a batch, with the log-probabilities and values the rollout stores."""
        with torch.inference_mode():
            pi, value = self(obs)
            if self.discrete:
                actions = pi.argmax(-1) if deterministic else categorical_sample(pi)
                logp = categorical_logp(pi, actions)
            else:
                mean, log_std = self._gaussian(pi)
                if deterministic:
                    actions = mean
                elif self.sde:
                    actions = mean + self._sde_noise(self._mean_latent(pi)[1])
                else:
                    actions = mean + torch.randn_like(mean) * log_std.exp()
                logp, _ = gaussian_logp_entropy(mean, log_std, actions)
        if self.value_heads == 1:
            return actions, {"logp": logp, "value": value}
        return actions, {"logp": logp, "value": value[:, 0], "value2": value[:, 1]}

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """V(s) (B,), or (B, 2) with two value heads (one column per reward stream)."""
        with torch.inference_mode():
            return self(obs)[1]
