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

from contextlib import AbstractContextManager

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
from rlstudy.nets.sde import NoiseMatrices, sde_log_std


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
        self.noise = NoiseMatrices(sde_sample_freq)
        """gSDE: the acting noise matrices, one per env, redrawn every ``sde_sample_freq`` steps."""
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
        return mean, sde_log_std(z, self.log_std)

    def logp_entropy(self, pi: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if self.discrete:
            return categorical_logp_entropy(pi, actions)
        mean, log_std = self._gaussian(pi)
        return gaussian_logp_entropy(mean, log_std, actions)

    def reset_noise(self) -> None:
        """gSDE: the next act draws new noise matrices (the learner calls it when a rollout ends)."""
        self.noise.reset()

    def noise_kept(self) -> AbstractContextManager[None]:
        """Acting inside this (evaluation, video, ``predict``) leaves training's noise matrices as they
        were (``NoiseMatrices.kept``)."""
        return self.noise.kept()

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
                    actions = mean + self.noise.noise(self._mean_latent(pi)[1], self.log_std)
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
