"""Off-policy storage: ring buffers of 1-step transitions; n-step targets are built when sampled.

``add`` takes one vector step, a row per env in env order, and stores only the rows that are
transitions (``valid``; the collector marks the step a vector env spends resetting invalid), so
``next_obs`` is always the observation the action led to (the final one at an episode's end).

n-step returns (``n_step > 1``) are built from the stored 1-step transitions when a batch is sampled,
as SB3's ``NStepReplayBuffer`` does: from each sampled transition a window follows its env's next
stored transitions (``follow``), each starting at the observation where the one before it ended, up
to the first terminated or truncated one and never past the newest transition stored; its reward
sum is ``returns.nstep``. Nothing is summed when stored, so a reward known only at sampling can enter
every step of the sum: with ``windows`` a sample is the (B, n) window of 1-step transitions itself,
which the trainer's intrinsic stage folds into the n-step batch once each step's reward is combined
(``Transitions.fold``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from rlstudy.errors import RLStudyError
from rlstudy.returns import nstep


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

    A window batch (``mask`` set; a replay with ``windows`` and ``n_step > 1``) holds every field per
    step instead, (B, n, ...): step k of window b is the k-th transition after the sampled one in its
    env, ``mask`` (B, n) marks the steps that enter the n-step sum, and ``gamma`` is its discount.
    ``fold`` makes it the n-step batch above; learners only ever see folded batches.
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
    mask: torch.Tensor | None = None
    gamma: float | None = None

    def split(self, size: int) -> list[Transitions]:
        """Consecutive batches of ``size`` rows (views; ``gamma`` is shared)."""
        parts: list[Transitions] = []
        for start in range(0, self.obs.shape[0], size):
            rows = slice(start, start + size)
            values: dict[str, Any] = {}
            for f in fields(self):
                v = getattr(self, f.name)
                values[f.name] = v[rows] if isinstance(v, torch.Tensor) else v
            parts.append(Transitions(**values))
        return parts

    def discount(self, gamma: float) -> torch.Tensor:
        """gamma ** horizon per transition, (B,)."""
        if self.horizon is None:
            return torch.full_like(self.rewards, gamma)
        return torch.pow(gamma, self.horizon)

    def fold(self, rewards: torch.Tensor, intrinsic: torch.Tensor | None = None) -> None:
        """Make a window batch the n-step batch a learner takes, in place: obs and actions of each
        window's first step; ``rewards`` the n-step sum (``returns.nstep``) of the per-step rewards
        given (B, n); next_obs, terminated and truncated of its last step; ``horizon`` the steps
        summed. ``intrinsic`` (B, n), when given, is summed the same way."""
        if self.mask is None or self.gamma is None:
            raise ValueError("fold takes a window batch (mask and gamma set)")
        flags = (self.terminated.T, self.truncated.T, self.gamma, self.mask.T)
        ret, m = nstep(rewards.T, *flags)
        if intrinsic is not None:
            self.intrinsic = nstep(intrinsic.T, *flags)[0]
        rows, last = torch.arange(m.shape[0], device=m.device), m - 1
        self.obs, self.actions = self.obs[:, 0], self.actions[:, 0]
        self.next_obs = self.next_obs[rows, last]
        self.terminated, self.truncated = self.terminated[rows, last], self.truncated[rows, last]
        self.rewards, self.horizon = ret, m.float()
        self.mask = self.gamma = None


def follow(
    first: torch.Tensor,
    n: int,
    env: torch.Tensor,
    ahead: torch.Tensor,
    num_envs: int,
    follows: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
) -> tuple[torch.Tensor, torch.Tensor]:
    """The slots of n-step windows in a ring written one vector step at a time: (slots, available),
    each (B, n).

    Window b starts at slot ``first[b]``; its step k is the k-th slot after it holding the same env
    (``env`` per slot) among the ``ahead[b]`` slots written after it, and is available when step
    k - 1 is and step k ``follows`` it (starts where it ended). Within an episode an env's next
    transition lies at most ``num_envs`` slots on (each vector step writes one row per valid env, in
    env order, and mid-episode steps are valid), so step k lies within k * num_envs slots. The slot
    of a step that is not available is some stored slot (to be masked).
    """
    cap, b = env.shape[0], first.shape[0]
    k = torch.arange(1, n, device=first.device)
    if num_envs == 1:  # one env: its next transitions are the next slots
        found = k <= ahead[:, None]
        nxt = (first[:, None] + k) % cap
    else:
        span = max(min((n - 1) * num_envs, cap - 1), 1)
        d = torch.arange(1, span + 1, device=first.device)
        cand = (first[:, None] + d) % cap  # (B, span): the slots written after each first slot
        same = (env[cand] == env[first][:, None]) & (d <= ahead[:, None])
        rank = same.cumsum(1)  # same-env slots up to each candidate
        found = rank[:, -1:] >= k  # (B, n - 1)
        # the k-th same-env slot is the candidate after all those with fewer than k before them
        at = (rank[:, :, None] < k).sum(1).clamp(max=span - 1)
        nxt = cand.gather(1, at)
    slots = torch.cat([first[:, None], nxt], 1)
    ok = found & follows(slots[:, :-1].reshape(-1), nxt.reshape(-1)).reshape(b, n - 1)
    available = torch.cat([torch.ones_like(ok[:, :1]), ok], 1).cummin(1).values
    return slots, available


def window_mask(m: torch.Tensor, n: int) -> torch.Tensor:
    """(B, n): the first m[b] steps of each window, those that enter its n-step sum."""
    return torch.arange(n, device=m.device)[None] < m[:, None]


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
    """Uniform replay of 1-step transitions; obs and next_obs stored apart (frames-once storage for
    Atari is its own class). Each slot also records its env, so n-step windows can follow it."""

    def __init__(
        self,
        capacity: int,
        obs_shape: tuple[int, ...],
        obs_dtype: torch.dtype,
        act_shape: tuple[int, ...],
        act_dtype: torch.dtype,
        device: torch.device,
        num_envs: int = 1,
        n_step: int = 1,
        gamma: float = 0.99,
        windows: bool = False,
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
        self.num_envs, self.n_step, self.gamma, self.windows = num_envs, n_step, gamma, windows
        self.obs = torch.zeros((capacity, *obs_shape), dtype=obs_dtype, device=device)
        self.next_obs = torch.zeros((capacity, *obs_shape), dtype=obs_dtype, device=device)
        self.actions = torch.zeros((capacity, *act_shape), dtype=act_dtype, device=device)
        self.rewards = torch.zeros(capacity, device=device)
        self.terminated = torch.zeros(capacity, device=device)
        self.truncated = torch.zeros(capacity, device=device)
        self.env = torch.zeros(capacity, dtype=torch.int32, device=device)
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
        valid: torch.Tensor | None = None,
        env_done: torch.Tensor | None = None,
    ) -> torch.Tensor | slice | None:
        """Add one vector step, row i from env i; ``valid`` (N,) False drops a row (None: every row is
        a transition). ``env_done`` is unused here (the frame replay's episode bookkeeping needs it).
        Returns the slots written."""
        envs = torch.arange(obs.shape[0], dtype=torch.int32, device=self.device)
        if valid is not None:
            obs, actions, rewards, next_obs = obs[valid], actions[valid], rewards[valid], next_obs[valid]
            terminated, truncated, envs = terminated[valid], truncated[valid], envs[valid]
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
        self.env[idx] = envs
        self.pos = (self.pos + k) % self.capacity
        self.size = min(self.size + k, self.capacity)
        return idx

    def sample(self, batch_size: int) -> Transitions:
        idx = torch.randint(0, self.size, (batch_size,), device=self.device)
        return self.gather(idx)

    def sample_many(self, count: int, batch_size: int) -> list[Transitions]:
        """``count`` batches, gathered (and their n-step targets built) in one pass: the per-call cost
        of ``gather`` is tens of small tensor operations, paid once instead of ``count`` times. On the
        CPU the batches are bit for bit those of ``count`` calls of ``sample`` when nothing else draws
        from torch's generator in between (torch's generator draws one index after the other either
        way); a learner whose update draws (SAC, TD3, noisy DQN) gets other, equally random batches."""
        idx = torch.randint(0, self.size, (count * batch_size,), device=self.device)
        return self.gather(idx).split(batch_size)

    def _index(self, slots: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(slots, device=self.device)

    def _usable(self, slots: np.ndarray) -> np.ndarray:
        return np.ones(len(slots), dtype=bool)

    def windows_of(self, idx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """n-step windows from slots ``idx`` (``follow``): a step follows the one before when its
        observation is that one's next observation, bit for bit (both are the same collected tensor)."""

        def follows(prev: torch.Tensor, nxt: torch.Tensor) -> torch.Tensor:
            return (self.obs[nxt] == self.next_obs[prev]).reshape(len(nxt), -1).all(1)

        ahead = (self.pos - 1 - idx) % self.capacity
        return follow(idx, self.n_step, self.env, ahead, self.num_envs, follows)

    def gather(self, idx: torch.Tensor) -> Transitions:
        """The transitions at slots ``idx``: 1-step, n-step (built here) or n-step windows."""
        if self.n_step == 1:
            return Transitions(
                obs=self.obs[idx],
                actions=self.actions[idx],
                rewards=self.rewards[idx],
                next_obs=self.next_obs[idx],
                terminated=self.terminated[idx],
                truncated=self.truncated[idx],
                horizon=torch.ones(idx.shape[0], device=self.device),
                indices=idx,
            )
        slots, available = self.windows_of(idx)
        rewards, term, trunc = self.rewards[slots], self.terminated[slots], self.truncated[slots]
        ret, m = nstep(rewards.T, term.T, trunc.T, self.gamma, available.T)
        if self.windows:
            return Transitions(
                obs=self.obs[slots],
                actions=self.actions[slots],
                rewards=rewards,
                next_obs=self.next_obs[slots],
                terminated=term,
                truncated=trunc,
                indices=idx,
                mask=window_mask(m, self.n_step),
                gamma=self.gamma,
            )
        last = slots.gather(1, (m - 1)[:, None]).squeeze(1)
        return Transitions(
            obs=self.obs[idx],
            actions=self.actions[idx],
            rewards=ret,
            next_obs=self.next_obs[last],
            terminated=self.terminated[last],
            truncated=self.truncated[last],
            horizon=m.float(),
            indices=idx,
        )

    FIELDS = ("obs", "next_obs", "actions", "rewards", "terminated", "truncated", "env")

    def arrays(self) -> dict[str, np.ndarray]:
        """The filled part of the buffer as numpy arrays (saved as .npy files in a checkpoint)."""
        n = self.size
        return {f"replay_{name}": getattr(self, name)[:n].cpu().numpy() for name in self.FIELDS}

    def position(self) -> dict[str, int]:
        return {"pos": self.pos, "size": self.size}

    def load(self, arrays: dict[str, np.ndarray], position: dict[str, int]) -> None:
        """Restore ``arrays()`` and ``position()``. Older checkpoints: without ``replay_env`` every slot
        reads as env 0 (windows then stop where a step does not follow the one before); with
        ``replay_horizon`` above 1 the replay held n-step sums made when stored, which cannot be
        taken apart again, so it is refused."""
        n = int(position["size"])
        horizon = arrays.get("replay_horizon")
        if horizon is not None and bool((horizon != 1).any()):
            raise RLStudyError(
                "this checkpoint's replay holds n-step sums made when transitions were stored (an older "
                "rlstudy); this version stores 1-step transitions and cannot resume it: start a new run"
            )
        for name in self.FIELDS:
            key = f"replay_{name}"
            if name == "env" and key not in arrays:
                self.env[:n] = 0
                continue
            data = torch.from_numpy(arrays[key])
            if data.shape[0] != n:
                raise RLStudyError(f"replay file {key}.npy holds {data.shape[0]} rows, expected {n}")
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
        if node.size == 0:
            return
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


class PrioritizedReplay:
    """Proportional prioritised replay (Schaul et al. 2016, https://arxiv.org/abs/1511.05952), mixed
    into a replay class: ``PrioritizedReplayBuffer`` here, ``PrioritizedFrameReplay`` in ``frames.py``.

    P(i) = p_i^alpha / sum_k p_k^alpha over stored slots, with p_i = |delta_i| + eps (new transitions
    get the largest priority seen; with n-step returns delta_i is the error of the n-step target
    built from slot i); importance weights w_i = (size * P(i))^-beta, divided by the batch's largest
    (as Dopamine does). ``beta`` is set by the trainer as it anneals towards 1.
    """

    PREFIX = "replay_"
    capacity: int
    size: int
    device: torch.device

    if TYPE_CHECKING:

        def gather(self, idx: Any) -> Transitions: ...
        def _index(self, slots: np.ndarray) -> Any: ...
        def _usable(self, slots: np.ndarray) -> np.ndarray: ...

    def __init__(
        self, *args: Any, alpha: float = 0.6, beta: float = 0.4, eps: float = 1e-6, **kwargs: Any
    ) -> None:
        super().__init__(*args, **kwargs)
        self.alpha, self.beta, self.eps = alpha, beta, eps
        self.tree = SumTree(self.capacity)
        self.max_priority = 1.0

    def add(self, *args: Any, **kwargs: Any) -> Any:
        idx = super().add(*args, **kwargs)  # type: ignore[misc]
        if idx is not None:
            if isinstance(idx, slice):
                slots = np.arange(idx.start, idx.stop)
            else:
                slots = idx.cpu().numpy() if isinstance(idx, torch.Tensor) else np.asarray(idx)
            self.tree.set(slots, np.full(len(slots), self.max_priority**self.alpha))
        return idx

    def sample(self, batch_size: int) -> Transitions:
        # stratified: one draw from each of batch_size equal slices of the total priority mass
        u = torch.rand(batch_size, dtype=torch.float64).numpy()
        mass = (np.arange(batch_size) + u) * (self.tree.total / batch_size)
        slots = np.minimum(self.tree.find(mass), self.size - 1)
        bad = ~self._usable(slots)
        while bad.any():  # frame replay, rare: the frames of the oldest slots were overwritten
            u = torch.rand(int(bad.sum()), dtype=torch.float64).numpy()
            slots[bad] = np.minimum(self.tree.find(u * self.tree.total), self.size - 1)
            bad = ~self._usable(slots)
        probs = self.tree.get(slots) / self.tree.total
        weights = (self.size * probs) ** (-self.beta)
        batch = self.gather(self._index(slots))
        batch.weights = torch.as_tensor(weights / weights.max(), dtype=torch.float32, device=self.device)
        return batch

    def update_priorities(self, indices: torch.Tensor, td_abs: torch.Tensor) -> None:
        p = td_abs.detach().double().cpu().numpy() + self.eps
        self.tree.set(indices.cpu().numpy(), p**self.alpha)
        self.max_priority = max(self.max_priority, float(p.max()))

    def arrays(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = super().arrays()  # type: ignore[misc]
        out[f"{self.PREFIX}priorities"] = self.tree.get(np.arange(self.size))
        return out

    def position(self) -> dict[str, int]:
        return {**super().position(), "max_priority": self.max_priority}  # type: ignore[misc, dict-item]

    def load(self, arrays: dict[str, np.ndarray], position: dict[str, int]) -> None:
        super().load(arrays, position)  # type: ignore[misc]
        self.tree.set(np.arange(self.size), arrays[f"{self.PREFIX}priorities"])
        self.max_priority = float(position["max_priority"])


class PrioritizedReplayBuffer(PrioritizedReplay, ReplayBuffer):
    """The plain ring buffer with proportional prioritised sampling."""
