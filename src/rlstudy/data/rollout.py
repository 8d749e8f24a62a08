"""On-policy storage: T steps x N envs, preallocated on the learner's device."""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass
class Rollout:
    """One on-policy batch, time-major.

    obs (T, N, *obs), actions (T, N, *act), logp/values (T, N), terminated/truncated (T, N) bool,
    valid (T, N) bool: False for the step a vector env spends resetting after an episode ended
    (Gymnasium's next-step autoreset): that step's action was ignored and it joins two episodes, so no
    loss may use it. ``next_values[t]`` = V(s_{t+1}) for every step (filled by ``finish``).

    ``next_obs`` (T, N, *obs) is a view of the same storage shifted by one step (with next-step
    autoreset, obs[t + 1] is the observation step t led to), so it costs one extra row, not a copy;
    the trainer writes the observation after the last step into ``next_obs[-1]``. ``raw_obs`` /
    ``raw_next_obs`` are the same before the learner's observation normaliser, kept only when one runs
    and an intrinsic module needs them (else None: they equal obs / next_obs).

    Rewards: ``extrinsic`` (T, N) is the training reward the envs gave, ``intrinsic`` (T, N) the raw
    intrinsic reward (0 without intrinsic motivation); ``rewards`` (T, N) is what the learner learns
    from, which the trainer fills by combining the two (``train/intrinsic.py``) before the update.
    """

    obs: torch.Tensor
    actions: torch.Tensor
    logp: torch.Tensor
    values: torch.Tensor
    rewards: torch.Tensor
    extrinsic: torch.Tensor
    intrinsic: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    valid: torch.Tensor
    next_values: torch.Tensor
    next_obs: torch.Tensor
    raw_obs: torch.Tensor | None = None
    raw_next_obs: torch.Tensor | None = None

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
        raw: bool = False,
    ) -> Rollout:
        """``raw``: also keep observations before the normaliser (``raw_obs`` / ``raw_next_obs``)."""

        def z(*shape: int, dtype: torch.dtype = torch.float32) -> torch.Tensor:
            return torch.zeros(shape, dtype=dtype, device=device)

        frames = z(T + 1, N, *obs_shape, dtype=obs_dtype)  # obs = frames[:T], next_obs = frames[1:]
        raw_frames = z(T + 1, N, *obs_shape, dtype=obs_dtype) if raw else None
        return cls(
            obs=frames[:T],
            actions=z(T, N, *act_shape, dtype=act_dtype),
            logp=z(T, N),
            values=z(T, N),
            rewards=z(T, N),
            extrinsic=z(T, N),
            intrinsic=z(T, N),
            terminated=z(T, N, dtype=torch.bool),
            truncated=z(T, N, dtype=torch.bool),
            valid=z(T, N, dtype=torch.bool),
            next_values=z(T, N),
            next_obs=frames[1:],
            raw_obs=None if raw_frames is None else raw_frames[:T],
            raw_next_obs=None if raw_frames is None else raw_frames[1:],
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
