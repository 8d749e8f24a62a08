"""Off-policy storage: a ring buffer of transitions on the learner's device.

Only real transitions are stored: the collector drops the step a vector env spends resetting, so
``next_obs`` is always the observation the action led to (the final one at an episode's end).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from rlstudy.errors import RLStudyError


@dataclass
class Transitions:
    """A sampled batch: obs (B, *obs), actions (B, *act), rewards (B,), next_obs (B, *obs),
    terminated (B,) float (1 where s' is terminal), truncated (B,) float, intrinsic (B,)."""

    obs: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    next_obs: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    intrinsic: torch.Tensor


def available_memory_bytes() -> int | None:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


class ReplayBuffer:
    """Uniform replay. obs and next_obs are stored separately (frames-once storage for Atari is its own class)."""

    def __init__(
        self,
        capacity: int,
        obs_shape: tuple[int, ...],
        obs_dtype: torch.dtype,
        act_shape: tuple[int, ...],
        act_dtype: torch.dtype,
        device: torch.device,
    ) -> None:
        obs_bytes = int(np.prod(obs_shape)) * torch.empty((), dtype=obs_dtype).element_size()
        need = capacity * (2 * obs_bytes + 64)
        free = available_memory_bytes() if device.type == "cpu" else None
        if free is not None and need > 0.9 * free:
            raise RLStudyError(
                f"replay buffer of {capacity:,} transitions needs about {need / 2**30:.1f} GiB but only "
                f"{free / 2**30:.1f} GiB is available; lower algo.buffer_size"
            )
        self.capacity = capacity
        self.device = device
        self.obs = torch.zeros((capacity, *obs_shape), dtype=obs_dtype, device=device)
        self.next_obs = torch.zeros((capacity, *obs_shape), dtype=obs_dtype, device=device)
        self.actions = torch.zeros((capacity, *act_shape), dtype=act_dtype, device=device)
        self.rewards = torch.zeros(capacity, device=device)
        self.terminated = torch.zeros(capacity, device=device)
        self.truncated = torch.zeros(capacity, device=device)
        self.pos = 0
        self.size = 0

    def add(
        self,
        obs: torch.Tensor,
        actions: torch.Tensor,
        rewards: torch.Tensor,
        next_obs: torch.Tensor,
        terminated: torch.Tensor,
        truncated: torch.Tensor,
    ) -> None:
        """Add a batch of k transitions (k may be 0)."""
        k = obs.shape[0]
        if k == 0:
            return
        if self.pos + k <= self.capacity:
            idx: slice | torch.Tensor = slice(self.pos, self.pos + k)
        else:
            idx = (torch.arange(k, device=self.device) + self.pos) % self.capacity
        self.obs[idx] = obs
        self.next_obs[idx] = next_obs
        self.actions[idx] = actions.to(self.actions.dtype)
        self.rewards[idx] = rewards.float()
        self.terminated[idx] = terminated.float()
        self.truncated[idx] = truncated.float()
        self.pos = (self.pos + k) % self.capacity
        self.size = min(self.size + k, self.capacity)

    def sample(self, batch_size: int) -> Transitions:
        idx = torch.randint(0, self.size, (batch_size,), device=self.device)
        return Transitions(
            obs=self.obs[idx],
            actions=self.actions[idx],
            rewards=self.rewards[idx],
            next_obs=self.next_obs[idx],
            terminated=self.terminated[idx],
            truncated=self.truncated[idx],
            intrinsic=torch.zeros(batch_size, device=self.device),
        )

    FIELDS = ("obs", "next_obs", "actions", "rewards", "terminated", "truncated")

    def arrays(self) -> dict[str, np.ndarray]:
        """The filled part of the buffer as numpy arrays (saved as .npy files in a checkpoint)."""
        n = self.size
        return {f"replay_{name}": getattr(self, name)[:n].cpu().numpy() for name in self.FIELDS}

    def position(self) -> dict[str, int]:
        return {"pos": self.pos, "size": self.size}

    def load(self, arrays: dict[str, np.ndarray], position: dict[str, int]) -> None:
        n = int(position["size"])
        for name in self.FIELDS:
            data = torch.from_numpy(arrays[f"replay_{name}"])
            if data.shape[0] != n:
                raise RLStudyError(f"replay file replay_{name}.npy holds {data.shape[0]} rows, expected {n}")
            getattr(self, name)[:n] = data.to(self.device)
        self.pos, self.size = int(position["pos"]), n
