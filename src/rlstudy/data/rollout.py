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

    Two reward streams (``allocate(..., streams=2)``): ``rewards2`` (T, N) is a second reward the
    learner learns apart from ``rewards``, whose returns do not stop at episode ends (no termination
    or truncation cut; ``returns.gae_continuing``), discounted by ``gamma2``; ``values2`` /
    ``next_values2`` hold a second value head's V2(s_t) / V2(s_{t+1}) when the learner has one (else
    zeros). With one stream the three are None.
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
    rewards2: torch.Tensor | None = None
    values2: torch.Tensor | None = None
    next_values2: torch.Tensor | None = None
    gamma2: float = 0.99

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
        streams: int = 1,
        gamma2: float = 0.99,
    ) -> Rollout:
        """``raw``: also keep observations before the normaliser (``raw_obs`` / ``raw_next_obs``);
        ``streams`` 2: also a second reward stream discounted by ``gamma2`` (``rewards2``, ...)."""
        if streams not in (1, 2):
            raise ValueError(f"streams must be 1 or 2, got {streams}")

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
            rewards2=z(T, N) if streams == 2 else None,
            values2=z(T, N) if streams == 2 else None,
            next_values2=z(T, N) if streams == 2 else None,
            gamma2=float(gamma2),
        )

    @property
    def T(self) -> int:
        return self.obs.shape[0]

    @property
    def N(self) -> int:
        return self.obs.shape[1]

    @property
    def streams(self) -> int:
        """How many reward streams the rollout holds: 1, or 2 with ``rewards2``."""
        return 1 if self.rewards2 is None else 2

    def second_stream(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(rewards2, values2, next_values2); raises when the rollout has one stream."""
        if self.rewards2 is None or self.values2 is None or self.next_values2 is None:
            raise ValueError("this rollout has one reward stream (no rewards2)")
        return self.rewards2, self.values2, self.next_values2

    def finish(self, last_values: torch.Tensor, last_values2: torch.Tensor | None = None) -> None:
        """Fill next_values from the stored values: with next-step autoreset, obs[t+1] is always the
        observation step t led to (the final observation when an episode ended). ``last_values2``:
        the second value head's V2 of the observation after the last step (two streams)."""
        self.next_values[:-1] = self.values[1:]
        self.next_values[-1] = last_values
        if self.values2 is not None and self.next_values2 is not None:
            self.next_values2[:-1] = self.values2[1:]
            self.next_values2[-1] = 0.0 if last_values2 is None else last_values2
