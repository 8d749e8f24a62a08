"""The actor-critic network of the on-policy learners (PPO, A2C, REINFORCE).

Vector observations: separate actor and critic MLPs (as SB3 and CleanRL). Pixels: one shared CNN
encoder with linear actor and critic heads. Discrete actions: categorical logits. Box actions: a
diagonal Gaussian with a state-independent log-std; the stored action is unclipped (the algorithm
clips what the env receives). ``value_heads`` 2: the critic ends in two outputs on one trunk, V1 and
V2, one per reward stream (Burda et al. 2018's two value heads); the network returns values (B, 2)
and ``act`` adds ``value2`` to its extras.
"""

from __future__ import annotations

import gymnasium as gym
import torch
from torch import nn

from rlstudy.config.schema import NetConfig
from rlstudy.nets.cnn import ImageEncoder
from rlstudy.nets.heads import (
    categorical_logp,
    categorical_logp_entropy,
    categorical_sample,
    gaussian_logp_entropy,
    make_encoder,
)
from rlstudy.nets.mlp import mlp


class ActorCritic(nn.Module):
    def __init__(
        self,
        obs_space: gym.Space,
        action_space: gym.Space,
        net: NetConfig,
        log_std_init: float = 0.0,
        value_heads: int = 1,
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
        if not self.discrete:
            self.log_std = nn.Parameter(torch.full((out,), log_std_init))

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(policy output: logits or mean (B, A), value (B,), or (B, 2) with two value heads)."""
        x = self.encoder(obs)
        v = self.critic(x)
        return self.actor(x), v.squeeze(-1) if self.value_heads == 1 else v

    def logp_entropy(self, pi: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if self.discrete:
            return categorical_logp_entropy(pi, actions)
        return gaussian_logp_entropy(pi, self.log_std, actions)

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
                actions = pi if deterministic else pi + torch.randn_like(pi) * self.log_std.exp()
                logp, _ = gaussian_logp_entropy(pi, self.log_std, actions)
        if self.value_heads == 1:
            return actions, {"logp": logp, "value": value}
        return actions, {"logp": logp, "value": value[:, 0], "value2": value[:, 1]}

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """V(s) (B,), or (B, 2) with two value heads (one column per reward stream)."""
        with torch.inference_mode():
            return self(obs)[1]
