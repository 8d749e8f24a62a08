"""The Algorithm contract every learner follows, and the little they share.

``act(obs, deterministic) -> (actions, extras)`` acts on a batch of (already normalised) observations;
``extras`` carries what the storage needs besides the action (an on-policy learner names its entries
in ``stored_extras``, ``OnPolicyAlgorithm``). ``update(batch) -> dict[str, float]`` takes a Rollout
(on-policy) or a batch of Transitions (off-policy), steps the optimizers and returns named loss terms.
``set_progress`` is the one way a learner hears how far the run is (its step and episode counts and the
planned budget) to move its schedules (learning rate, epsilon, target syncs); the trainer calls it
after every vector step (ARCHITECTURE.md, Where state lives).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from contextlib import AbstractContextManager, nullcontext
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch

from rlstudy.config.schema import AlgoConfig, remaining, schedule_at
from rlstudy.errors import RLStudyError
from rlstudy.nets.flat import FlatAdam


class NonFiniteError(RLStudyError):
    """A loss term or parameter became NaN or infinite."""


class Algorithm(ABC):
    name: ClassVar[str]
    on_policy: ClassVar[bool]
    config_cls: ClassVar[type[AlgoConfig]]
    action_spaces: ClassVar[tuple[type[gym.Space], ...]] = (gym.spaces.Discrete, gym.spaces.Box)

    def __init__(
        self,
        cfg: AlgoConfig,
        obs_space: gym.Space,
        action_space: gym.Space,
        device: torch.device,
        total_steps: int,
    ) -> None:
        self.check_spaces(obs_space, action_space)
        self.cfg = cfg
        self.obs_space = obs_space
        self.action_space = action_space
        self.device = device
        # The run's step and episode counts and its planned budget, as the schedules last heard them:
        # written by ``set_progress`` only (the run's own counters are train/progress.py's Progress).
        self.total_steps = total_steps
        self.global_step = 0
        self.episodes = 0
        self.discrete = isinstance(action_space, gym.spaces.Discrete)
        if isinstance(action_space, gym.spaces.Box):
            self.act_low = torch.as_tensor(action_space.low, dtype=torch.float32, device=device)
            self.act_high = torch.as_tensor(action_space.high, dtype=torch.float32, device=device)

    @classmethod
    def check_spaces(cls, obs_space: gym.Space, action_space: gym.Space) -> None:
        if not isinstance(action_space, cls.action_spaces):
            kinds = " or ".join(s.__name__ for s in cls.action_spaces)
            raise RLStudyError(
                f"{cls.name} needs {kinds} actions but this env has {type(action_space).__name__} "
                f"{action_space}; pick an algorithm that supports it (rlstudy list)"
            )

    # --- acting --------------------------------------------------------------------------------
    @abstractmethod
    def act(
        self, obs: torch.Tensor, deterministic: bool = False
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Actions for a batch (N, *obs); extras for storage."""

    def outside_training(self) -> AbstractContextManager[Any]:
        """Acting that is not part of training (evaluation, video, ``predict``) runs inside this, so
        it cannot change the training run: a learner whose exploration carries state from one step to
        the next (gSDE's noise matrices) keeps training's state aside meanwhile. Default: none to keep."""
        return nullcontext()

    def evaluating(self, epsilon: float) -> AbstractContextManager[float | None]:
        """Sampled acting for evaluation (``act(obs, deterministic=False)`` in ``evaluate``,
        ``predict``, video and watch) runs inside this, beside ``outside_training``. An epsilon-greedy
        learner acts at the fixed evaluation rate ``epsilon`` (``train.eval_epsilon``) meanwhile,
        not at its training epsilon, and the context yields the rate it acts at; training's own
        schedule is left as it was. Default (not epsilon-greedy): nothing changes, yields None."""
        return nullcontext(None)

    def random_actions(self, n: int) -> torch.Tensor:
        """Uniform actions (off-policy warm-up), drawn from torch's RNG so runs stay seeded."""
        if self.discrete:
            assert isinstance(self.action_space, gym.spaces.Discrete)
            return torch.randint(0, int(self.action_space.n), (n,), device=self.device)
        u = torch.rand((n, *self.act_low.shape), device=self.device)
        return self.act_low + u * (self.act_high - self.act_low)

    def env_actions(self, actions: torch.Tensor) -> np.ndarray:
        """What the env receives: Box actions are clipped to the bounds, the stored action is not."""
        if not self.discrete:
            actions = torch.maximum(torch.minimum(actions, self.act_high), self.act_low)
        return actions.cpu().numpy()

    # --- learning ------------------------------------------------------------------------------
    @abstractmethod
    def update(self, batch: Any) -> dict[str, float]:
        """One update from a Rollout or a batch of Transitions; returns named loss terms."""

    def set_progress(self, global_step: int, episodes: int, total_steps: int | None = None) -> None:
        """How far the run is: its env steps and finished episodes so far and, when given, the planned
        budget ``train.total_steps`` that schedules anneal over (None keeps the budget it has, at first
        the one it was built with). The trainer calls this after every vector step and the Agent once
        after loading a checkpoint; nothing else writes ``global_step``, ``episodes`` or ``total_steps``,
        and they are not part of ``state_dict`` (the run's counters are). A subclass that moves its
        schedules here (DQN's epsilon and target syncs) calls this first."""
        self.global_step = global_step
        self.episodes = episodes
        if total_steps is not None:
            self.total_steps = total_steps

    @property
    def progress_remaining(self) -> float:
        return remaining(self.global_step, self.total_steps)

    def scheduled(self, value: Any) -> float:
        return schedule_at(value, self.progress_remaining)

    @staticmethod
    def set_lr(optimizer: torch.optim.Optimizer, lr: float) -> None:
        for group in optimizer.param_groups:
            group["lr"] = lr

    def finite(self, terms: dict[str, torch.Tensor]) -> dict[str, float]:
        """Loss terms as floats; a non-finite term stops training with a message naming it (rule 7 of
        ARCHITECTURE.md). A parameter that turned non-finite makes the next loss non-finite; before each
        checkpoint ``check_parameters`` makes sure none is saved, so the last good checkpoint stays."""
        values = torch.stack(
            [torch.as_tensor(v).detach().float().reshape(()) for v in terms.values()]
        ).tolist()
        out = dict(zip(terms, values, strict=True))  # one device sync for all terms
        for k, v in out.items():
            if not math.isfinite(v):
                raise NonFiniteError(
                    f"{self.name}: loss term {k} became {v} at step {self.global_step}; training stopped "
                    "(lower algo.lr or enable algo.max_grad_norm); the last checkpoint is kept"
                )
        return out

    def check_parameters(self) -> None:
        """Raise NonFiniteError naming the network whose parameters are NaN or infinite."""
        for name, module in self.modules().items():
            for pname, p in module.named_parameters():
                if not bool(torch.isfinite(p).all()):
                    raise NonFiniteError(
                        f"{self.name}: parameter {name}.{pname} became non-finite at step {self.global_step}; "
                        "training stopped (lower algo.lr); the last good checkpoint is kept"
                    )

    def adam(self, params: Any, cfg: AlgoConfig, lr: Any = None) -> torch.optim.Adam:
        """Adam (fused kernel) over the given parameters, flattened into one buffer (nets/flat.py).
        Each parameter may belong to one such optimizer only. ``lr`` defaults to ``cfg.lr``."""
        return FlatAdam(params, lr=self.scheduled(cfg.lr if lr is None else lr), eps=cfg.adam_eps, fused=True)

    @staticmethod
    def clip_and_step(optimizer: torch.optim.Optimizer, params: Any, max_norm: float | None) -> torch.Tensor:
        """Clip the global gradient norm (when set), step, and return the pre-clip norm (a tensor: no sync)."""
        if isinstance(optimizer, FlatAdam):
            params = [optimizer.flat]  # the same gradient, as one tensor
        limit = max_norm if max_norm is not None else float("inf")  # inf: measure, do not clip
        norm = torch.nn.utils.clip_grad_norm_(params, limit, foreach=True)
        optimizer.step()
        return norm

    # --- state ---------------------------------------------------------------------------------
    @abstractmethod
    def modules(self) -> dict[str, torch.nn.Module]:
        """Every network (online and target) by name."""

    @abstractmethod
    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        """Every optimizer by name."""

    def extra_state(self) -> dict[str, Any]:
        """Schedules and counters of the learner's own (the run's step and episode counts are not)."""
        return {}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        return None

    def state_dict(self) -> dict[str, Any]:
        return {
            "nets": {k: m.state_dict() for k, m in self.modules().items()},
            "optim": {k: o.state_dict() for k, o in self.optimizers().items()},
            "extra": self.extra_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Networks, optimizers and the learner's own schedules. Older checkpoints also hold a copy of
        the run's step and episode counts (``counters``), which is ignored: the loader hands the run's
        own to ``set_progress``."""
        for k, m in self.modules().items():
            m.load_state_dict(state["nets"][k])
        for k, o in self.optimizers().items():
            o.load_state_dict(state["optim"][k])
        self.load_extra_state(state.get("extra", {}))


ROLLOUT_FIELDS: dict[str, str] = {"logp": "logp", "value": "values", "value2": "values2"}
"""The per-step entries an on-policy learner may store, by their name in ``act``'s extras, and the
Rollout field (``data/rollout.py``) each goes to."""


class OnPolicyAlgorithm(Algorithm):
    """A learner that learns from rollouts of its own policy (PPO, A2C, REINFORCE).

    Besides the Algorithm contract: ``act``'s extras hold, for every step, the entries named in
    ``stored_extras``, each (N,) and each stored by the trainer in its Rollout field
    (``ROLLOUT_FIELDS``): ``logp`` the log-probability of the action taken (-> ``logp``) and ``value``
    V(s) (-> ``values``), plus ``value2``, a second value head's V2(s) (-> ``values2``), with two reward
    streams. ``value(obs)`` is V of a batch, (N,) or (N, 2) with two value heads, asked once per rollout
    for the observation after its last step (which bootstraps it); ``update`` takes the Rollout.
    """

    on_policy: ClassVar[bool] = True
    stored_extras: tuple[str, ...] = ("logp", "value")
    """The names of ``act``'s extras the trainer stores per step; keys of ``ROLLOUT_FIELDS``."""

    @abstractmethod
    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """V(s) for a batch (N, *obs): (N,), or (N, 2) with two value heads (one column per stream)."""


def lr_or_default(lr: float | str | None, default: float | str) -> float | str:
    """A network's own learning-rate schedule (``actor_lr``, ``alpha_lr``), else the algorithm's ``lr``."""
    return default if lr is None else lr


def gradient_step(
    optimizer: torch.optim.Optimizer, loss: torch.Tensor, lr: float, max_norm: float | None
) -> torch.Tensor:
    """One step on ``loss`` at learning rate ``lr``: zero the gradients, backpropagate, clip the global
    gradient norm of the optimizer's parameters (when ``max_norm`` is set) and step; returns the
    pre-clip norm."""
    Algorithm.set_lr(optimizer, lr)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    params = [p for group in optimizer.param_groups for p in group["params"]]
    return Algorithm.clip_and_step(optimizer, params, max_norm)


class Temperature:
    """The entropy temperature alpha of SAC, for Box and Discrete actions alike: a fixed value, or, with
    ``alpha = "auto"``, log alpha learned by an Adam of its own (Haarnoja et al. 2018b,
    https://arxiv.org/abs/1812.05905) on the loss its algorithm defines. Checkpoints hold its
    optimizer as ``optim.alpha`` and log alpha as ``extra.log_alpha``."""

    def __init__(self, algo: Algorithm, alpha: float | str, alpha_init: float, alpha_lr: Any) -> None:
        self.learned = alpha == "auto"
        init = alpha_init if alpha == "auto" else float(alpha)
        self.fixed = torch.tensor(init, device=algo.device)
        self.log_alpha = torch.tensor(
            math.log(max(init, 1e-30)), device=algo.device, requires_grad=self.learned
        )
        self.lr = lr_or_default(alpha_lr, algo.cfg.lr)
        """The schedule of log alpha's learning rate (``alpha_lr``, else the algorithm's ``lr``)."""
        self.optimizer = algo.adam([self.log_alpha], algo.cfg, lr=alpha_lr) if self.learned else None

    @property
    def alpha(self) -> torch.Tensor:
        """The current temperature as a constant () tensor (no gradient, no host sync)."""
        return self.log_alpha.detach().exp() if self.learned else self.fixed

    def step(self, loss: torch.Tensor, lr: float) -> None:
        """One Adam step of log alpha on the temperature loss, at learning rate ``lr``."""
        assert self.optimizer is not None, "a fixed temperature does not learn"
        Algorithm.set_lr(self.optimizer, lr)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {} if self.optimizer is None else {"alpha": self.optimizer}

    def state_dict(self) -> dict[str, Any]:
        return {"log_alpha": self.log_alpha.detach().clone()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if "log_alpha" in state:
            with torch.no_grad():
                self.log_alpha.copy_(state["log_alpha"])


def check_temperature(v: float | str) -> float | str:
    """The config check of SAC's ``alpha`` (both action kinds): "auto", or a fixed temperature >= 0."""
    if not isinstance(v, str) and v < 0:
        raise ValueError("the temperature must be >= 0 (or auto)")
    return v
