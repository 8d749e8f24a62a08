"""On-policy storage: T steps x N envs, preallocated on the learner's device."""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass
class Rollout:
    """One on-policy batch, time-major.

    obs (T, N, *obs), actions (T, N, *act), logp/values/rewards (T, N), terminated/truncated (T, N) bool,
    valid (T, N) bool: False for the step a vector env spends resetting after an episode ended
    (Gymnasium's next-step autoreset): that step's action was ignored and it joins two episodes, so no
    loss may use it. ``next_values[t]`` = V(s_{t+1}) for every step (filled by ``finish``).
    ``intrinsic`` (T, N) stays separate from the extrinsic ``rewards`` until the trainer combines them.
    """

    obs: torch.Tensor
    actions: torch.Tensor
    logp: torch.Tensor
    values: torch.Tensor
    rewards: torch.Tensor
    intrinsic: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    valid: torch.Tensor
    next_values: torch.Tensor
    last_obs: torch.Tensor

    @classmethod
    def allocate(
        cls,
        T: int,
        N: int,
        obs_shape: tuple[int, ...],
        obs_dtype: torch.dtype,
        act_shape: tuple[int, ...],
        act_dtype: torch.dtype,
        device: torch.device,
    ) -> Rollout:
        def z(*shape: int, dtype: torch.dtype = torch.float32) -> torch.Tensor:
            return torch.zeros(shape, dtype=dtype, device=device)

        return cls(
            obs=z(T, N, *obs_shape, dtype=obs_dtype),
            actions=z(T, N, *act_shape, dtype=act_dtype),
            logp=z(T, N),
            values=z(T, N),
            rewards=z(T, N),
            intrinsic=z(T, N),
            terminated=z(T, N, dtype=torch.bool),
            truncated=z(T, N, dtype=torch.bool),
            valid=z(T, N, dtype=torch.bool),
            next_values=z(T, N),
            last_obs=z(N, *obs_shape, dtype=obs_dtype),
        )

    @property
    def T(self) -> int:
        return self.obs.shape[0]

    @property
    def N(self) -> int:
        return self.obs.shape[1]

    def finish(self, last_values: torch.Tensor) -> None:
        """Fill next_values from the stored values: with next-step autoreset, obs[t+1] is always the
        observation step t led to (the final observation when an episode ended)."""
        self.next_values[:-1] = self.values[1:]
        self.next_values[-1] = last_values
