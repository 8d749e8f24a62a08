"""Stand-ins shared by tests (importable because pytest puts tests/ on the path for its conftest)."""

from __future__ import annotations

import torch

from rlstudy.intrinsic import IMBatch, IntrinsicReward


class ObsReward(IntrinsicReward):
    """A stand-in IM module: a transition's intrinsic reward is its next observation's value, and an
    update reports how many transitions it saw and the sum of their observations."""

    def modules(self) -> dict[str, torch.nn.Module]:
        return {}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {}

    def _reward(self, batch: IMBatch) -> torch.Tensor:
        return batch.next_obs.reshape(-1).float()

    def _update(self, batch: IMBatch) -> dict[str, torch.Tensor | float]:
        return {"loss_seen": float(batch.obs.shape[0]), "obs_sum": float(batch.obs.sum())}
