"""n-step transitions from a stream of 1-step ones, per env (Sutton & Barto ch. 7; Rainbow's multi-step).

Each env keeps its last n (obs, action, reward) in flight. Once it holds n, the oldest leaves as
(s_t, a_t, sum_{k<n} gamma^k r_{t+k}, s_{t+n}, terminated, horizon n). When an episode ends
(terminated or truncated) every pending step leaves with the rewards up to the end and the final
observation, horizon m < n; a termination cuts the bootstrap, a truncation keeps it.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import torch


class NStepAccumulator:
    def __init__(self, n: int, gamma: float, num_envs: int) -> None:
        self.n, self.gamma = n, gamma
        self.pending: list[deque[tuple[torch.Tensor, torch.Tensor, float]]] = [
            deque() for _ in range(num_envs)
        ]

    def _emit(self, env: int, next_obs: torch.Tensor, terminated: bool, truncated: bool, out: list) -> None:
        q = self.pending[env]
        ret = 0.0
        for k, (_, _, r) in enumerate(q):
            ret += self.gamma**k * r
        obs, action, _ = q.popleft()
        out.append((obs, action, ret, next_obs, terminated, truncated, float(len(q) + 1)))

    def add(
        self,
        obs: torch.Tensor,
        actions: torch.Tensor,
        rewards: torch.Tensor,
        next_obs: torch.Tensor,
        terminated: torch.Tensor,
        truncated: torch.Tensor,
        valid: torch.Tensor,
    ) -> dict[str, torch.Tensor] | None:
        """Feed one vector step (N, ...); returns the transitions ready for the replay, batched, or None."""
        out: list[tuple[Any, ...]] = []
        r_list = rewards.tolist()
        term, trunc, ok = terminated.tolist(), truncated.tolist(), valid.tolist()
        for i in range(len(self.pending)):
            if not ok[i]:
                continue
            self.pending[i].append((obs[i], actions[i], float(r_list[i])))
            if term[i] or trunc[i]:
                while self.pending[i]:
                    self._emit(i, next_obs[i], bool(term[i]), bool(trunc[i]), out)
            elif len(self.pending[i]) == self.n:
                self._emit(i, next_obs[i], False, False, out)
        if not out:
            return None
        o, a, r, nxt, te, tr, h = zip(*out, strict=True)
        dev = obs.device
        return {
            "obs": torch.stack(o),
            "actions": torch.stack(a),
            "rewards": torch.tensor(r, dtype=torch.float32, device=dev),
            "next_obs": torch.stack(nxt),
            "terminated": torch.tensor(te, device=dev),
            "truncated": torch.tensor(tr, device=dev),
            "horizon": torch.tensor(h, dtype=torch.float32, device=dev),
        }

    def state_dict(self) -> list[list[tuple[torch.Tensor, torch.Tensor, float]]]:
        return [list(q) for q in self.pending]

    def load_state_dict(self, s: list) -> None:
        self.pending = [deque((o, a, float(r)) for o, a, r in q) for q in s]
