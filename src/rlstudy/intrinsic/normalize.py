"""Scaling intrinsic rewards, and the one place extrinsic and intrinsic rewards are combined.

RND's rule (Burda et al. 2018, https://arxiv.org/abs/1810.12894, section 2.4): divide the intrinsic
reward by a running estimate of the standard deviation of the *discounted intrinsic return*. That
return runs along time within each env, R_t = gamma * R_{t-1} + r_t, never across envs (CleanRL's
``ppo_rnd_envpool.py`` runs its filter over the env axis, https://github.com/vwxyzjn/cleanrl/issues/360).
"""

from __future__ import annotations

from typing import Any

import torch

from rlstudy.data.normalize import RunningMeanStd


class IntrinsicReturnNormalizer:
    """Running std of the per-env discounted intrinsic return.

    ``update(r_int (T, N), done (T, N), valid (T, N))`` runs R_t = gamma * R_{t-1} + r_t for each env
    along time, feeds every valid R_t into running moments, and (when ``episodic``) resets R at an
    episode's end; ``scale()`` is sqrt(var + eps), the divisor ``combine_rewards`` takes.
    """

    def __init__(
        self, num_envs: int, gamma: float, episodic: bool = False, device: torch.device | str = "cpu"
    ):
        self.gamma = float(gamma)
        self.episodic = episodic
        self.device = torch.device(device)
        self.rms = RunningMeanStd((), self.device)
        self.ret = torch.zeros(num_envs, dtype=torch.float64, device=self.device)
        """R per env, carried over from the last update (N,)."""

    def update(
        self, r_int: torch.Tensor, done: torch.Tensor | None = None, valid: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Advance the returns over a (T, N) block of intrinsic rewards; returns the new scale ().

        done (T, N) marks steps that end an episode (terminated or truncated; used when ``episodic``);
        valid (T, N) False marks steps that are no transitions (R unchanged, not counted).
        """
        if r_int.dim() != 2 or r_int.shape[1] != self.ret.shape[0]:
            raise ValueError(f"r_int must be (T, {self.ret.shape[0]}), got {tuple(r_int.shape)}")
        returns = torch.empty(r_int.shape, dtype=torch.float64, device=self.device)
        for t in range(r_int.shape[0]):
            new = self.ret * self.gamma + r_int[t].double()
            self.ret = new if valid is None else torch.where(valid[t].bool(), new, self.ret)
            returns[t] = self.ret
            if self.episodic and done is not None:
                self.ret = torch.where(done[t].bool(), torch.zeros_like(self.ret), self.ret)
        self.rms.update(returns.reshape(-1) if valid is None else returns[valid.bool()])
        return self.scale()

    def scale(self) -> torch.Tensor:
        """sqrt(var + 1e-8) of the discounted intrinsic return seen so far, float32 ()."""
        return torch.sqrt(self.rms.var + 1e-8).float()

    def state_dict(self) -> dict[str, Any]:
        return {"rms": self.rms.state_dict(), "ret": self.ret.clone()}

    def load_state_dict(self, s: dict[str, Any]) -> None:
        self.rms.load_state_dict(s["rms"])
        self.ret = s["ret"].to(self.device, torch.float64).clone()


def combine_rewards(
    r_ext: torch.Tensor, r_int: torch.Tensor, coef: float, scale: float | torch.Tensor = 1.0
) -> torch.Tensor:
    """r = r_ext + coef * r_int / scale, elementwise for any equal shapes ((T, N) or (B,)).

    The only place extrinsic and intrinsic rewards are combined: ``coef`` is the (scheduled) weight
    at this point of the run, ``scale`` the normaliser's ``scale()`` or 1 when not normalising.
    """
    if r_ext.shape != r_int.shape:
        raise ValueError(f"r_ext {tuple(r_ext.shape)} and r_int {tuple(r_int.shape)} differ in shape")
    return r_ext + scale_intrinsic(r_int, coef, scale)


def scale_intrinsic(r_int: torch.Tensor, coef: float, scale: float | torch.Tensor = 1.0) -> torch.Tensor:
    """coef * r_int / scale: the intrinsic part of ``combine_rewards``, alone when a learner keeps it
    as a second reward stream (``intrinsic.episodic: false`` on PPO, A2C and REINFORCE)."""
    return coef * r_int / scale
