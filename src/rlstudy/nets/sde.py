"""Generalised state-dependent exploration (gSDE; Raffin et al. 2022, https://arxiv.org/abs/2005.05719),
the parts the on-policy actor-critic and SAC's actor share.

The exploration noise of a state is z(s) @ W: z(s) the policy's last hidden layer (detached, so the
noise scale teaches the features nothing), W a (hidden, A) matrix drawn from N(0, exp(log_std)^2) and
kept for several steps, so the noise is a smooth function of the state instead of a fresh draw each
step. Per action dim the noise is Gaussian with variance z(s)^2 @ exp(log_std)^2 (``sde_log_std``).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import torch

SDE_EPS = 1e-6
"""Added to gSDE's variance before the root (as SB3), so a zero hidden layer still gives a density."""


def sde_log_std(z: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """log of the noise's std per action dim, (B, A), for hidden layers z (B, hidden) and the
    matrix of log-stds (hidden, A): 0.5 * log(z^2 @ exp(log_std)^2 + SDE_EPS)."""
    var = z.pow(2) @ (2.0 * log_std).exp()
    return 0.5 * (var + SDE_EPS).log()


class NoiseMatrices:
    """The acting side of gSDE: one noise matrix per env, drawn from torch's global RNG when due (the
    first act, a change in the number of envs, every ``sample_freq`` acting steps when that is > 0)
    and after ``reset`` (which the learner calls where its schedule starts again: an on-policy
    rollout, an off-policy train_freq boundary)."""

    def __init__(self, sample_freq: int = -1) -> None:
        self.sample_freq = sample_freq
        self.matrices: torch.Tensor | None = None
        """(N, hidden, A), or None: drawn at the next act."""
        self.age = 0
        """Acting steps since ``reset``; the matrices are redrawn at its multiples of sample_freq."""
        self._kept = 0  # how deep inside ``kept`` acting is

    def reset(self) -> None:
        """The next act draws new matrices."""
        self.matrices, self.age = None, 0

    def noise(self, z: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
        """z(s) @ W_env for a batch of hidden layers (N, hidden) -> (N, A), drawing W when due."""
        n, freq = z.shape[0], self.sample_freq
        due = self.matrices is None or self.matrices.shape[0] != n or (freq > 0 and self.age % freq == 0)
        if due:
            std = log_std.exp()
            self.matrices = torch.randn((n, *std.shape), device=std.device) * std
        self.age += 1
        assert self.matrices is not None
        return torch.bmm(z.unsqueeze(1), self.matrices).squeeze(1)

    @contextmanager
    def kept(self) -> Iterator[None]:
        """Acting inside this (evaluation, video, ``predict``) draws matrices of its own, on the same
        schedule, and leaves training's as they were, so it does not change the training run. Inside
        an outer ``kept`` it changes nothing (a video's steps share one schedule)."""
        if self._kept:
            yield
            return
        saved = self.matrices, self.age
        self.reset()
        self._kept += 1
        try:
            yield
        finally:
            self._kept -= 1
            self.matrices, self.age = saved

    def state_dict(self) -> dict[str, Any]:
        """The matrices in use and their age (a checkpoint taken between two redraws needs them)."""
        m = None if self.matrices is None else self.matrices.detach().clone()
        return {"matrices": m, "age": self.age}

    def load_state_dict(self, state: dict[str, Any], device: torch.device | str) -> None:
        m = state["matrices"]
        self.matrices = None if m is None else m.to(device)
        self.age = int(state["age"])
