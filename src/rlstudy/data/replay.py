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
    terminated (B,) float (1 where s' is terminal), truncated (B,) float.

    ``rewards`` is the extrinsic reward as stored until the trainer hands the batch on: with intrinsic
    motivation it then holds the combined reward the learner learns from, and ``intrinsic`` (B,) the
    raw intrinsic reward computed at sampling (``train/intrinsic.py``); without, ``intrinsic`` is None.

    ``horizon`` (B,): steps between obs and next_obs (1, or m <= n for n-step returns, where
    ``rewards`` is then the discounted sum of m rewards); the bootstrap is gamma**horizon * V(next_obs).
    ``weights`` (B,): importance-sampling weights (prioritised replay), else None; ``indices``: the
    buffer slots sampled; an update may set ``new_priorities`` (B,) for the replay to store.
    """

    obs: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    next_obs: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    intrinsic: torch.Tensor | None = None
    horizon: torch.Tensor | None = None
    weights: torch.Tensor | None = None
    indices: torch.Tensor | None = None
    new_priorities: torch.Tensor | None = None

    def discount(self, gamma: float) -> torch.Tensor:
        """gamma ** horizon per transition, (B,)."""
        if self.horizon is None:
            return torch.full_like(self.rewards, gamma)
        return torch.pow(gamma, self.horizon)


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
        self.horizon = torch.ones(capacity, device=device)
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
        horizon: torch.Tensor | None = None,
    ) -> torch.Tensor | slice | None:
        """Add a batch of k transitions (k may be 0); returns the slots written."""
        k = obs.shape[0]
        if k == 0:
            return None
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
        self.horizon[idx] = 1.0 if horizon is None else horizon.float()
        self.pos = (self.pos + k) % self.capacity
        self.size = min(self.size + k, self.capacity)
        return idx

    def sample(self, batch_size: int) -> Transitions:
        idx = torch.randint(0, self.size, (batch_size,), device=self.device)
        return self.gather(idx)

    def gather(self, idx: torch.Tensor) -> Transitions:
        return Transitions(
            obs=self.obs[idx],
            actions=self.actions[idx],
            rewards=self.rewards[idx],
            next_obs=self.next_obs[idx],
            terminated=self.terminated[idx],
            truncated=self.truncated[idx],
            horizon=self.horizon[idx],
            indices=idx,
        )

    FIELDS = ("obs", "next_obs", "actions", "rewards", "terminated", "truncated", "horizon")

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


class SumTree:
    """Binary tree whose leaves hold priorities and whose inner nodes hold sums: O(log n) updates and
    prefix-sum searches, vectorised over a batch with numpy."""

    def __init__(self, capacity: int) -> None:
        self.leaves = 1 << max(capacity - 1, 1).bit_length()
        self.tree = np.zeros(2 * self.leaves, dtype=np.float64)

    @property
    def total(self) -> float:
        return float(self.tree[1])

    def set(self, idx: np.ndarray, values: np.ndarray) -> None:
        node = np.asarray(idx, dtype=np.int64) + self.leaves
        self.tree[node] = values
        node = np.unique(node // 2)
        while node[0] >= 1:
            self.tree[node] = self.tree[2 * node] + self.tree[2 * node + 1]
            if node[0] == 1:
                break
            node = np.unique(node // 2)

    def get(self, idx: np.ndarray) -> np.ndarray:
        return self.tree[np.asarray(idx, dtype=np.int64) + self.leaves]

    def find(self, mass: np.ndarray) -> np.ndarray:
        """For each mass in [0, total), the leaf whose prefix-sum interval contains it."""
        node = np.ones(len(mass), dtype=np.int64)
        mass = mass.astype(np.float64).copy()
        while node[0] < self.leaves:
            left = self.tree[2 * node]
            right = mass >= left
            mass -= left * right
            node = 2 * node + right
        return node - self.leaves


class PrioritizedReplay(ReplayBuffer):
    """Proportional prioritised replay (Schaul et al. 2016, https://arxiv.org/abs/1511.05952).

    P(i) = p_i^alpha / sum_k p_k^alpha, with p_i = |delta_i| + eps (new transitions get the largest
    priority seen); importance weights w_i = (size * P(i))^-beta, divided by the batch's largest
    (as Dopamine does). ``beta`` is set by the trainer as it anneals towards 1.
    """

    def __init__(self, *args, alpha: float = 0.6, beta: float = 0.4, eps: float = 1e-6, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.alpha, self.beta, self.eps = alpha, beta, eps
        self.tree = SumTree(self.capacity)
        self.max_priority = 1.0

    def add(self, obs, actions, rewards, next_obs, terminated, truncated, horizon=None):  # type: ignore[no-untyped-def]
        idx = super().add(obs, actions, rewards, next_obs, terminated, truncated, horizon)
        if idx is not None:
            slots = np.arange(idx.start, idx.stop) if isinstance(idx, slice) else idx.cpu().numpy()
            self.tree.set(slots, np.full(len(slots), self.max_priority**self.alpha))
        return idx

    def sample(self, batch_size: int) -> Transitions:
        # stratified: one draw from each of batch_size equal slices of the total priority mass
        u = torch.rand(batch_size, dtype=torch.float64).numpy()
        mass = (np.arange(batch_size) + u) * (self.tree.total / batch_size)
        slots = np.minimum(self.tree.find(mass), self.size - 1)
        probs = self.tree.get(slots) / self.tree.total
        weights = (self.size * probs) ** (-self.beta)
        batch = self.gather(torch.as_tensor(slots, device=self.device))
        batch.weights = torch.as_tensor(weights / weights.max(), dtype=torch.float32, device=self.device)
        return batch

    def update_priorities(self, indices: torch.Tensor, td_abs: torch.Tensor) -> None:
        p = td_abs.detach().double().cpu().numpy() + self.eps
        self.tree.set(indices.cpu().numpy(), p**self.alpha)
        self.max_priority = max(self.max_priority, float(p.max()))

    def arrays(self) -> dict[str, np.ndarray]:
        out = super().arrays()
        out["replay_priorities"] = self.tree.get(np.arange(self.size))
        return out

    def position(self) -> dict[str, int]:
        return {**super().position(), "max_priority": self.max_priority}  # type: ignore[dict-item]

    def load(self, arrays: dict[str, np.ndarray], position: dict[str, int]) -> None:
        super().load(arrays, position)
        self.tree.set(np.arange(self.size), arrays["replay_priorities"])
        self.max_priority = float(position["max_priority"])
