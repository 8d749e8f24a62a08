"""Replay for stacked frames that stores each frame once (Atari).

A transition's observation is a stack of the last k frames, and its next observation shares k - 1 of
them; storing both stacks costs 2k frames per transition, storing each frame once costs about one.
Each env gets its own ring of frames (frames of different envs never mix), and each transition keeps
the position of its newest observation frame and of its episode's first frame. Stacks are rebuilt at
sample time: slots before the episode's first frame repeat that frame (ARCHITECTURE.md rule 5), so no
sampled stack ever mixes two episodes. The next observation's newest frame follows the observation's.
Transitions are stored 1-step; n-step windows are built when sampled (``data/replay.py``, ``follow``):
step k + 1 of a window is the env's next transition when its newest observation frame is step k's
next frame within the same episode, so no per-slot field is stored for them. ``PrioritizedFrameReplay``
adds proportional prioritised sampling over the slots.

Memory: frames take ``1.01 x H x W`` bytes per transition (1% slack for the first frame of each
episode), metadata 25 bytes (action 2, reward 4, the two flags 2, env 1, frame and episode-start
indices 16), so 84x84 frames cost about 7,152 bytes per transition (7,154 measured, BENCHMARKS.md; the
limit asked of this buffer is 1.02 x 84 x 84 = 7,197). Prioritised replay adds its sum tree, 16 bytes per leaf (leaves:
the capacity rounded up to a power of two), so 16 to 32 bytes per transition.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from rlstudy.data.replay import PrioritizedReplay, Transitions, available_memory_bytes, follow, window_mask
from rlstudy.errors import RLStudyError
from rlstudy.returns import nstep

FRAME_SLACK = 1.01
META_BYTES = 2 + 8 + 8 + 1 + 1 + 1  # action (int16), frame position, episode start, flags, env, pad


def frame_replay_bytes(
    capacity: int, frame_shape: tuple[int, ...], num_envs: int, action_shape: tuple[int, ...] | None = None
) -> int:
    per_env = math.ceil(capacity / num_envs * FRAME_SLACK) + 8
    box = 0 if action_shape is None else 4 * int(np.prod(action_shape)) - 2  # float32 instead of int16
    return num_envs * per_env * int(np.prod(frame_shape)) + capacity * (META_BYTES + 4 + box)


class FrameReplay:
    """Uniform replay over (stack, action, reward, next stack, terminated, truncated), frames stored once.

    ``add`` takes one vector step of every env (N, k, H, W) uint8, in time order. Its episode
    bookkeeping follows the env's own episode ends (``env_done``), not the learner's ``terminated``:
    with a lost life reported as terminated the acting stack goes on across it, and so must the
    rebuilt one. A step that is not a transition (``valid`` False) mid-episode, such as the FIRE a
    lost life needs, still moves the env's frames on. ``n_step``, ``gamma`` and ``windows`` as for
    ``ReplayBuffer``. Actions are Discrete indices (int16) unless ``action_shape`` is given: Box
    actions of that shape, stored as float32 (ALE's continuous mode; 12 bytes a transition for its 3).
    """

    def __init__(
        self,
        capacity: int,
        obs_shape: tuple[int, ...],
        num_envs: int,
        device: torch.device,
        n_actions: int,
        n_step: int = 1,
        gamma: float = 0.99,
        windows: bool = False,
        action_shape: tuple[int, ...] | None = None,
    ) -> None:
        self.k = obs_shape[0]
        self.frame_shape = tuple(obs_shape[1:])
        need = frame_replay_bytes(capacity, self.frame_shape, num_envs, action_shape)
        free = available_memory_bytes()
        if free is not None and need > 0.9 * free:
            raise RLStudyError(
                f"frame replay of {capacity:,} transitions needs about {need / 2**30:.2f} GiB but only "
                f"{free / 2**30:.2f} GiB is available; lower algo.buffer_size"
            )
        if action_shape is None and n_actions > 32767:
            raise RLStudyError("frame replay stores actions as int16; this env has too many actions")
        self.capacity, self.num_envs, self.device = capacity, num_envs, device
        self.n_step, self.gamma, self.windows = n_step, gamma, windows
        self.env_capacity = math.ceil(capacity / num_envs * FRAME_SLACK) + 8
        self.frames = np.zeros((num_envs, self.env_capacity, *self.frame_shape), dtype=np.uint8)
        self.written = np.zeros(num_envs, dtype=np.int64)  # frames ever written per env
        self.open = np.zeros(num_envs, dtype=bool)  # env has an episode in progress in the buffer
        self.start = np.zeros(num_envs, dtype=np.int64)  # absolute index of that episode's first frame
        self.action_shape = action_shape
        self.actions = (
            np.zeros(capacity, dtype=np.int16)
            if action_shape is None
            else np.zeros((capacity, *action_shape), dtype=np.float32)
        )
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.terminated = np.zeros(capacity, dtype=np.bool_)
        self.truncated = np.zeros(capacity, dtype=np.bool_)
        self.env = np.zeros(capacity, dtype=np.uint8 if num_envs < 256 else np.int32)
        self.frame = np.zeros(capacity, dtype=np.int64)  # absolute index of obs's newest frame
        self.ep_start = np.zeros(capacity, dtype=np.int64)
        self.pos = 0
        self.size = 0

    def bytes_per_transition(self) -> float:
        total = self.frames.nbytes + sum(
            a.nbytes for a in (self.actions, self.rewards, self.terminated, self.truncated, self.env)
        )
        total += self.frame.nbytes + self.ep_start.nbytes
        return total / self.capacity

    def _push(self, env: int, frame: np.ndarray) -> int:
        idx = int(self.written[env])
        self.frames[env, idx % self.env_capacity] = frame
        self.written[env] += 1
        return idx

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
    ) -> np.ndarray:
        """Add one vector step, row i from env i (``valid`` / ``env_done`` None: every row a transition,
        no episode ends); returns the slots written."""
        o = obs.cpu().numpy()
        nxt = next_obs[:, -1].cpu().numpy()
        a = actions.cpu().numpy()
        r = rewards.cpu().numpy()
        te = terminated.cpu().numpy().astype(bool)
        tr = truncated.cpu().numpy().astype(bool)
        n = o.shape[0]
        ok = np.ones(n, dtype=bool) if valid is None else valid.cpu().numpy().astype(bool)
        done = np.zeros(n, dtype=bool) if env_done is None else env_done.cpu().numpy().astype(bool)
        written = []
        for e in range(n):
            j = e
            if not ok[j]:
                if self.open[e] and done[j]:
                    self.open[e] = False  # the episode ended on a step that is no transition
                elif self.open[e]:
                    self._push(e, nxt[j])  # the game moved on without a transition (FIRE)
                continue
            last = self.frames[e, (self.written[e] - 1) % self.env_capacity]
            if self.open[e] and not np.array_equal(last, o[j, -1]):
                self.open[e] = False  # the env's stream was cut (envs restarted on a resume)
            if not self.open[e]:
                # first transition of an episode: store its first frame (the newest of the reset stack)
                self.start[e] = self._push(e, o[j, -1])
                self.open[e] = True
            f = int(self.written[e]) - 1  # obs's newest frame is the last one stored for this env
            self._push(e, nxt[j])
            i = self.pos
            self.actions[i], self.rewards[i] = a[j], r[j]
            self.terminated[i], self.truncated[i] = te[j], tr[j]
            self.env[i], self.frame[i], self.ep_start[i] = e, f, self.start[e]
            written.append(i)
            self.pos = (self.pos + 1) % self.capacity
            self.size = min(self.size + 1, self.capacity)
            if done[j]:
                self.open[e] = False
        return np.asarray(written, dtype=np.int64)

    def _valid(self, idx: np.ndarray) -> np.ndarray:
        """Transitions whose oldest needed frame is still in their env's ring."""
        e = self.env[idx].astype(np.int64)
        oldest = np.maximum(self.frame[idx] - (self.k - 1), self.ep_start[idx])
        return oldest > self.written[e] - self.env_capacity

    def _stacks(self, idx: np.ndarray, newest: np.ndarray) -> np.ndarray:
        e = self.env[idx].astype(np.int64)
        offsets = np.arange(-(self.k - 1), 1)
        pos = np.maximum(newest[:, None] + offsets[None, :], self.ep_start[idx][:, None])
        return self.frames[e[:, None], pos % self.env_capacity]

    def sample(self, batch_size: int) -> Transitions:
        idx = torch.randint(0, self.size, (batch_size,)).numpy()
        bad = ~self._valid(idx)
        while bad.any():  # rare: the frames of the oldest transitions were overwritten
            idx[bad] = torch.randint(0, self.size, (int(bad.sum()),)).numpy()
            bad = ~self._valid(idx)
        return self.gather(idx)

    def _index(self, slots: np.ndarray) -> np.ndarray:
        return slots

    def _usable(self, slots: np.ndarray) -> np.ndarray:
        return self._valid(slots)

    def windows_of(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """n-step windows from slots ``idx`` (``follow``): a step follows the one before when its
        newest observation frame is that one's next frame, in the same episode."""
        frame, ep_start = torch.from_numpy(self.frame), torch.from_numpy(self.ep_start)

        def follows(prev: torch.Tensor, nxt: torch.Tensor) -> torch.Tensor:
            return (frame[nxt] == frame[prev] + 1) & (ep_start[nxt] == ep_start[prev])

        first = torch.from_numpy(np.asarray(idx, dtype=np.int64))
        ahead = (self.pos - 1 - first) % self.capacity
        slots, available = follow(
            first, self.n_step, torch.from_numpy(self.env), ahead, self.num_envs, follows
        )
        return slots.numpy(), available.numpy()

    def gather(self, idx: np.ndarray) -> Transitions:
        """The transitions at slots ``idx``: 1-step, n-step (built here) or n-step windows."""
        dev = self.device
        if self.n_step == 1:
            return self._batch(idx, idx, self.rewards[idx], None)
        slots, available = self.windows_of(idx)
        rewards = torch.from_numpy(self.rewards[slots])
        term, trunc = torch.from_numpy(self.terminated[slots]), torch.from_numpy(self.truncated[slots])
        ret, m = nstep(rewards.T, term.T, trunc.T, self.gamma, torch.from_numpy(available).T)
        if not self.windows:
            last = slots[np.arange(len(idx)), m.numpy() - 1]
            return self._batch(idx, last, ret.numpy(), m.float())
        b, n = slots.shape
        batch = self._batch(slots.reshape(-1), slots.reshape(-1), self.rewards[slots.reshape(-1)], None)
        return Transitions(
            obs=batch.obs.reshape(b, n, *batch.obs.shape[1:]),
            actions=batch.actions.reshape(b, n, *batch.actions.shape[1:]),
            rewards=batch.rewards.reshape(b, n),
            next_obs=batch.next_obs.reshape(b, n, *batch.next_obs.shape[1:]),
            terminated=batch.terminated.reshape(b, n),
            truncated=batch.truncated.reshape(b, n),
            indices=torch.from_numpy(np.asarray(idx)),
            mask=window_mask(m, n).to(dev),
            gamma=self.gamma,
        )

    def _batch(
        self, first: np.ndarray, last: np.ndarray, rewards: np.ndarray, horizon: torch.Tensor | None
    ) -> Transitions:
        """obs and action of slots ``first``, next obs and flags of slots ``last`` (the same for 1-step)."""
        dev = self.device
        obs = self._stacks(first, self.frame[first])
        nxt = self._stacks(last, self.frame[last] + 1)
        return Transitions(
            obs=torch.from_numpy(obs).to(dev),
            actions=torch.from_numpy(
                self.actions[first].astype(np.int64 if self.action_shape is None else np.float32)
            ).to(dev),
            rewards=torch.from_numpy(rewards).to(dev),
            next_obs=torch.from_numpy(nxt).to(dev),
            terminated=torch.from_numpy(self.terminated[last].astype(np.float32)).to(dev),
            truncated=torch.from_numpy(self.truncated[last].astype(np.float32)).to(dev),
            horizon=None if horizon is None else horizon.to(dev),
            indices=torch.from_numpy(np.asarray(first)),
        )

    # --- checkpoint state ---------------------------------------------------------------------
    META = ("actions", "rewards", "terminated", "truncated", "env", "frame", "ep_start")

    def arrays(self) -> dict[str, np.ndarray]:
        out = {f"frames_{k}": getattr(self, k)[: self.size] for k in self.META}
        out["frames_frames"] = self.frames
        out["frames_written"] = self.written
        out["frames_open"] = self.open
        out["frames_start"] = self.start
        return out

    def position(self) -> dict[str, int]:
        return {"pos": self.pos, "size": self.size}

    def load(self, arrays: dict[str, np.ndarray], position: dict[str, int]) -> None:
        n = int(position["size"])
        for k in self.META:
            getattr(self, k)[:n] = arrays[f"frames_{k}"]
        self.frames[...] = arrays["frames_frames"]
        self.written[...] = arrays["frames_written"]
        self.open[...] = arrays["frames_open"]
        self.start[...] = arrays["frames_start"]
        self.pos, self.size = int(position["pos"]), n


class PrioritizedFrameReplay(PrioritizedReplay, FrameReplay):
    """The frame replay with proportional prioritised sampling over its slots (DQN's
    ``prioritized``); its sum tree is counted in ``bytes_per_transition``."""

    PREFIX = "frames_"

    def bytes_per_transition(self) -> float:
        return super().bytes_per_transition() + self.tree.tree.nbytes / self.capacity
