"""The trainer's intrinsic-motivation stage: every rollout or sampled batch passes through it.

The stage asks the IM module for the intrinsic reward of each transition, combines it with the
extrinsic reward (``intrinsic.normalize.combine_rewards``, the one place rewards are combined), lets
the module learn from the same batch, and hands the batch on: the learner then reads ``rewards`` and
never knows IM exists (ARCHITECTURE.md, Trainer).

  on-policy   after a rollout is collected: r_int (T, N) for every step, the per-env normaliser
              advanced along time over it, rewards = r_ext + coef(t) * r_int / scale (episodic), or
              with ``intrinsic.episodic: false`` two streams, rewards = r_ext and rewards2 =
              coef(t) * r_int / scale (returns not cut at episode ends); one module update on the
              rollout (``reward_and_update``: one pass, rewards from the module before it learns);
              then the learner's update.
  off-policy  the collected vector steps are queued (``defer``) and, at every ``train_freq``
              boundary (before any batch is sampled there), rewarded in one pass of the module
              (``flush``): r_int (T, N) for logging (intrinsic_return) and to advance the same
              normaliser along time. The module is the same for the whole block (it learns only from
              sampled batches, after the flush), so these are the rewards a per-step pass would give,
              at a fraction of the cost (one forward of T*N rows, not T of N). The queue is part of
              the checkpoint, so a resumed run flushes the same blocks. At every sampled batch r_int (B,)
              afresh from the module as it is now (never stale), combined with the scale of that
              moment, then one module update on the batch; then the learner's update. With n-step
              returns the replay samples windows (B, n) of 1-step transitions: r_int of every step
              of each window, combined per step, r_t = r_ext,t + coef(t) * r_int,t / scale, then
              summed with discounts into the n-step batch (``Transitions.fold``); the module learns
              from the sampled transitions (each window's first step), as with 1-step returns.

Intrinsic rewards are computed before the module learns from the batch they belong to.

Per training episode the trainer logs two intrinsic sums: ``intrinsic_return``, the raw unweighted
r_int, and ``intrinsic_paid``, the reward as paid, coef(t) * r_int / scale. On-policy that is what the
rollout's learner gets (coef and scale of the rollout, the normaliser advanced over it). Off-policy a
transition is paid afresh whenever a batch samples it; the logged value is what a batch sampled while
the steps were collected would pay them: coef at the flush and the scale before the flush advances
the normaliser (it moves only at flushes). Both sums are accumulated per env in one transfer per
block, and the sums of the episodes in flight are part of the checkpoint.
"""

from __future__ import annotations

import math
from typing import Any, cast

import numpy as np
import torch

from rlstudy.algos.base import NonFiniteError
from rlstudy.config.schema import schedule_at
from rlstudy.data.replay import Transitions
from rlstudy.data.rollout import Rollout
from rlstudy.intrinsic import (
    IMBatch,
    IntrinsicReturnNormalizer,
    IntrinsicReward,
    combine_rewards,
    scale_intrinsic,
)
from rlstudy.intrinsic.base import IntrinsicMethodConfig
from rlstudy.train.collect import Step

QUEUED = ("obs", "actions", "next_obs", "raw_obs", "raw_next_obs", "valid")
"""The fields of a collected Step the off-policy queue keeps (those of an IMBatch)."""


class IntrinsicStage:
    """An IM module, its optional return normaliser and the per-env sums of intrinsic reward over
    the episodes in flight: raw (logged as ``intrinsic_return``, the unweighted sum) and as paid
    (``intrinsic_paid``, weighted by coef and divided by the normaliser's scale)."""

    def __init__(
        self,
        module: IntrinsicReward,
        cfg: IntrinsicMethodConfig,
        norm: IntrinsicReturnNormalizer | None,
        num_envs: int,
    ) -> None:
        self.module, self.cfg, self.norm = module, cfg, norm
        self.episode_sum = np.zeros(num_envs, dtype=np.float64)
        self.episode_paid = np.zeros(num_envs, dtype=np.float64)
        self.last_paid: torch.Tensor | None = None
        """The intrinsic reward as paid, (T, N), of the block last rewarded by ``rollout`` or ``flush``
        (read by the trainer when it writes the episodes that ended in it)."""
        self.batches = 0  # batches passed through, for ``update_every``
        self.queue: list[dict[str, torch.Tensor | None]] = []
        """Off-policy: the collected vector steps not yet rewarded, each the fields QUEUED and its
        episode ends ``done`` (N, ...)."""

    def learns(self) -> bool:
        """Whether the module trains on the batch passing now (every ``update_every``-th, the first
        included); counts the batch."""
        k, self.batches = self.batches, self.batches + 1
        return k % self.cfg.update_every == 0

    def reward_and_maybe_update(self, batch: IMBatch) -> tuple[torch.Tensor, dict[str, float]]:
        """The batch's intrinsic reward from the module as it is, and, on every ``update_every``-th
        batch, one module update on it (its loss terms; none on the other batches)."""
        if self.learns():
            return self.module.reward_and_update(batch)
        return self.module.reward(batch), {}

    def coef(self, progress_remaining: float) -> float:
        return schedule_at(self.cfg.coef, progress_remaining)

    def scale(self) -> float | torch.Tensor:
        return 1.0 if self.norm is None else self.norm.scale()

    def paid(self, r_int: torch.Tensor, progress_remaining: float) -> torch.Tensor:
        """coef * r_int / scale with the coef at ``progress_remaining`` and the normaliser's scale now:
        the intrinsic reward as a learner is paid it at this moment."""
        return scale_intrinsic(r_int, self.coef(progress_remaining), self.scale())

    # --- on-policy -------------------------------------------------------------------------------
    @property
    def streams(self) -> int:
        """Reward streams an on-policy learner gets: 1 (combined) when episodic, else 2."""
        return 1 if self.cfg.episodic else 2

    def rollout(self, r: Rollout, progress_remaining: float) -> dict[str, float]:
        """Fill ``r.intrinsic`` and the learner's rewards, then train the module on the rollout:
        one stream, ``r.rewards`` combined; two (non-episodic), ``r.rewards`` extrinsic and
        ``r.rewards2`` the scaled intrinsic reward."""
        batch = IMBatch(r.obs, r.actions, r.next_obs, r.raw_obs, r.raw_next_obs, r.valid)
        r_int, terms = self.reward_and_maybe_update(batch)
        r.intrinsic.copy_(r_int)
        if self.norm is not None:
            self.norm.update(r_int, r.terminated | r.truncated, r.valid)
        coef, scale = self.coef(progress_remaining), self.scale()
        self.last_paid = scale_intrinsic(r_int, coef, scale)
        if r.rewards2 is None:
            r.rewards.copy_(combine_rewards(r.extrinsic, r_int, coef, scale))
        else:
            r.rewards.copy_(r.extrinsic)
            r.rewards2.copy_(self.last_paid)
        return self._terms(terms, r_int[r.valid], scale)

    def episode_returns(
        self, r_int: torch.Tensor, ends: list[tuple[int, int]], commit: bool = True
    ) -> list[float]:
        """Sums of raw intrinsic reward of the episodes ending at (t, env) in a (T, N) block, in the
        order given; sums of episodes still running carry over to the next block (with ``commit``
        False nothing carries over: the sums are only read)."""
        return _episode_sums(r_int.double().cpu().numpy(), self.episode_sum, ends, commit)

    def episode_sums(
        self, r_int: torch.Tensor, paid: torch.Tensor, ends: list[tuple[int, int]], commit: bool = True
    ) -> list[tuple[float, float]]:
        """(raw, paid) intrinsic sums of the episodes ending at (t, env) in a (T, N) block, as
        ``episode_returns`` does for the raw sums alone; ``paid`` (T, N) is the block's reward as paid.
        One transfer from the device for both."""
        both = torch.stack([r_int.float(), paid.float()]).double().cpu().numpy()
        raw = _episode_sums(both[0], self.episode_sum, ends, commit)
        return list(zip(raw, _episode_sums(both[1], self.episode_paid, ends, commit), strict=True))

    # --- off-policy ------------------------------------------------------------------------------
    def defer(self, s: Step) -> int:
        """Queue one collected vector step for ``flush``; returns its row in the block. The tensors are
        copied: on a CPU an observation may share memory with an env's own buffer, which a vector env
        is free to reuse on a later step."""
        step = {k: getattr(s, k) for k in QUEUED}
        step["done"] = s.terminated | s.truncated
        self.queue.append({k: None if x is None else x.clone() for k, x in step.items()})
        return len(self.queue) - 1

    def _stacked(self) -> dict[str, torch.Tensor | None]:
        """The queued steps, each field stacked to (T, N, ...) (None where the steps have none)."""
        out: dict[str, torch.Tensor | None] = {}
        for k, first in self.queue[0].items():
            out[k] = None if first is None else torch.stack([cast(torch.Tensor, q[k]) for q in self.queue])
        return out

    def _block(self) -> tuple[IMBatch, torch.Tensor]:
        """The queued steps as one (T, N) batch, and their episode ends (T, N)."""
        x = self._stacked()
        return IMBatch(**{k: x[k] for k in QUEUED}), cast(torch.Tensor, x["done"])  # type: ignore[arg-type]

    def flush(self, advance_norm: bool = True, progress_remaining: float = 1.0) -> torch.Tensor | None:
        """Intrinsic reward (T, N) of the queued steps, for logging and the normaliser only (the
        learner gets the reward computed again when a transition is sampled); with ``advance_norm``
        the normaliser is advanced along time over them (the trainer says no before
        ``learning_starts``: an untrained module's rewards, which no batch is paid, would otherwise
        weigh on its count-weighted moments long after learning begins); the queue is emptied. None
        when nothing is queued. ``last_paid`` becomes the block's reward as paid: coef at
        ``progress_remaining``, divided by the scale the steps were collected under (before this
        flush advances the normaliser)."""
        if not self.queue:
            return None
        block, done = self._block()
        r_int = self.module.reward(block)
        self.last_paid = self.paid(r_int, progress_remaining)
        if self.norm is not None and advance_norm:
            assert block.valid is not None
            self.norm.update(r_int, done, block.valid)
        self.queue.clear()
        return r_int

    def peek(self) -> torch.Tensor | None:
        """The rewards ``flush`` would give now, (T, N), with nothing changed (for the episodes a run
        ends with: their rows are written before the queue is flushed)."""
        return self.module.reward(self._block()[0]) if self.queue else None

    def sampled(
        self,
        batch: Transitions,
        raw_obs: torch.Tensor | None,
        raw_next_obs: torch.Tensor | None,
        progress_remaining: float,
    ) -> dict[str, float]:
        """Fill ``batch.intrinsic`` and the combined ``batch.rewards`` from the module as it is now,
        then train the module on the batch. ``raw_*``: observations before the normaliser, or None.
        A window batch (``batch.mask``, n-step returns) is combined per step and then folded into
        the n-step batch the learner takes; the module learns from the windows' first steps (the
        sampled transitions), after the rewards of every step are known."""
        coef, scale = self.coef(progress_remaining), self.scale()
        if batch.mask is None:
            im_batch = IMBatch(batch.obs, batch.actions, batch.next_obs, raw_obs, raw_next_obs)
            r_int, terms = self.reward_and_maybe_update(im_batch)
            batch.intrinsic = r_int
            batch.rewards = combine_rewards(batch.rewards, r_int, coef, scale)
            return self._terms(terms, r_int, scale)

        def part(x: torch.Tensor | None, cols: slice | int) -> torch.Tensor | None:
            return None if x is None else x[:, cols]

        later = slice(1, None)
        rest = IMBatch(
            batch.obs[:, later], batch.actions[:, later], batch.next_obs[:, later],
            part(raw_obs, later), part(raw_next_obs, later), batch.mask[:, later],
        )  # fmt: skip
        r_rest = self.module.reward(rest)  # before the module learns from the first steps
        first = IMBatch(
            batch.obs[:, 0],
            batch.actions[:, 0],
            batch.next_obs[:, 0],
            part(raw_obs, 0),
            part(raw_next_obs, 0),
        )
        r_first, terms = self.reward_and_maybe_update(first)
        r_int = torch.cat([r_first[:, None], r_rest], dim=1)
        seen = r_int[batch.mask]  # every step of the windows (fold drops the mask)
        batch.fold(combine_rewards(batch.rewards, r_int, coef, scale), r_int)
        return self._terms(terms, seen, scale)

    # --- shared ----------------------------------------------------------------------------------
    def _terms(
        self, terms: dict[str, float], r_int: torch.Tensor, scale: float | torch.Tensor
    ) -> dict[str, float]:
        out = {f"im_{k}": v for k, v in terms.items()}
        out["im_reward_mean"] = float(r_int.mean()) if r_int.numel() else 0.0
        out["im_scale"] = float(scale)
        for k, v in out.items():
            if not math.isfinite(v):
                raise NonFiniteError(
                    f"intrinsic {self.cfg.name}: {k} became {v}; training stopped (lower intrinsic.lr "
                    "or set intrinsic.max_grad_norm); the last checkpoint is kept"
                )
        return out

    def state_dict(self) -> dict[str, Any]:
        """The trainer's part (episode sums in flight, raw and paid, the batch count, the queued
        steps); the module and normaliser belong to the Agent."""
        queue = self._stacked() if self.queue else None  # new tensors: later steps do not change it
        return {
            "episode_sum": self.episode_sum.tolist(),
            "episode_paid": self.episode_paid.tolist(),
            "batches": self.batches,
            "queue": queue,
        }

    def load_state_dict(self, s: dict[str, Any]) -> None:
        self.episode_sum = np.asarray(s["episode_sum"], dtype=np.float64).copy()
        paid = s.get("episode_paid")  # checkpoints before intrinsic_paid: the episodes in flight from 0
        self.episode_paid = (
            np.zeros_like(self.episode_sum) if paid is None else np.asarray(paid, dtype=np.float64).copy()
        )
        self.batches = int(s.get("batches", 0))  # checkpoints before update_every trained on every batch
        q = s.get("queue")  # checkpoints before the queue rewarded every step as it came
        self.queue = []
        if q is not None:
            for t in range(q["obs"].shape[0]):
                self.queue.append(
                    {k: None if x is None else x[t].to(self.module.device) for k, x in q.items()}
                )


def _episode_sums(
    values: np.ndarray, running_sums: np.ndarray, ends: list[tuple[int, int]], commit: bool
) -> list[float]:
    """Sums over each episode ending at (t, env) of a (T, N) block of per-step values, in the order
    of ``ends``, added to ``running_sums`` (N,) of the episodes in flight; with ``commit`` the running
    sums are advanced in place (an ended episode's restarts at 0), else only read."""
    by_t: dict[int, list[tuple[int, int]]] = {}
    for k, (t, env) in enumerate(ends):
        by_t.setdefault(t, []).append((k, env))
    out = [0.0] * len(ends)
    running = running_sums if commit else running_sums.copy()
    start = 0
    for t in sorted(by_t):
        running += values[start : t + 1].sum(0)
        start = t + 1
        for k, env in by_t[t]:
            out[k] = float(running[env])
            running[env] = 0.0
    running += values[start:].sum(0)
    return out
