"""The trainer: the only training loop, for on- and off-policy algorithms alike.

The story, per iteration:
  on-policy:  collect T steps x N envs -> intrinsic reward, combined rewards, IM update ->
              update (returns inside) -> log
  off-policy: step N envs -> store -> every train_freq steps after warm-up, `gradient_steps` times:
              sample -> intrinsic reward, combined rewards, IM update -> update
then, for both: periodic evaluation, periodic checkpoint, progress display. The intrinsic stage
(``train/intrinsic.py``) is where extrinsic and intrinsic rewards meet; learners only read ``rewards``.

The trainer knows no Agent: it is handed the run's parts (config, learner, envs, normalisers, IM module,
run directory, the run's counters ``Progress``) and two functions of the Agent's, one that evaluates and
one that writes a checkpoint. It advances the counters; after every vector step it tells the learner
how far the run is (``Algorithm.set_progress``, the only place it is told while training runs).
``Callback`` hooks let a caller watch the loop (tests record actions or stop a process after a
checkpoint) without patching the trainer.
"""

from __future__ import annotations

import signal
import threading
import time
import warnings
from collections import deque
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from rlstudy.algos.base import ROLLOUT_FIELDS, Algorithm, OnPolicyAlgorithm
from rlstudy.analysis.evaluate import action_names, eval_seed
from rlstudy.config.schema import OffPolicyConfig, OnPolicyConfig, PrioritizedReplayConfig, remaining
from rlstudy.data.frames import FrameReplay, PrioritizedFrameReplay
from rlstudy.data.normalize import ObsNormalizer, RewardScaler
from rlstudy.data.replay import PrioritizedReplay, PrioritizedReplayBuffer, ReplayBuffer, Transitions
from rlstudy.data.rollout import Rollout
from rlstudy.envs.families import is_atari
from rlstudy.envs.state import capture as capture_envs
from rlstudy.envs.state import restore as restore_envs
from rlstudy.errors import RLStudyError
from rlstudy.intrinsic import IntrinsicReturnNormalizer, IntrinsicReward
from rlstudy.io.checkpoint import decode, encode
from rlstudy.io.logging import RunLogger, truncate_logs
from rlstudy.nets.heads import is_pixel_frames
from rlstudy.runconfig.model import RunConfig
from rlstudy.seeding import set_rng_state
from rlstudy.train.collect import Collector, Step
from rlstudy.train.intrinsic import IntrinsicStage
from rlstudy.train.progress import Progress, ProgressDisplay

Evaluate = Callable[[int, bool, int], dict[str, Any]]
"""``evaluate(episodes, deterministic, seed)``: an evaluation's results (``Agent.evaluate``)."""
Save = Callable[[str], Path]
"""``save(tag)``: write checkpoint ``tag`` of the whole run and return its folder (``Agent.save``)."""


def make_replay(
    algo: OffPolicyConfig,
    obs_space: gym.Space,
    act_space: gym.Space,
    num_envs: int,
    obs_dtype: torch.dtype,
    device: torch.device,
    windows: bool = False,
) -> ReplayBuffer | FrameReplay:
    """The off-policy storage the config asks for: frames stored once for pixels (``algo.replay``),
    else a plain ring buffer; prioritised when the algorithm's config offers it and asks for it
    (``PrioritizedReplayConfig``: DQN). Every kind stores 1-step transitions and builds ``algo.n_step``
    targets when sampled; ``windows`` (the intrinsic stage) makes n-step samples per-step windows."""
    per = algo if isinstance(algo, PrioritizedReplayConfig) and algo.prioritized else None
    obs_shape = tuple(obs_space.shape or ())
    act_shape = tuple(act_space.shape or ())
    act_dtype = torch.long if isinstance(act_space, gym.spaces.Discrete) else torch.float32
    n, gamma = algo.n_step, algo.gamma
    if algo.replay == "frames" or (algo.replay == "auto" and is_pixel_frames(obs_space)):
        n_actions = int(act_space.n) if isinstance(act_space, gym.spaces.Discrete) else 1
        frame_args = (algo.buffer_size, obs_shape, num_envs, device, n_actions, n, gamma, windows)
        box = None if isinstance(act_space, gym.spaces.Discrete) else act_shape  # Box actions: float32
        if per is None:
            return FrameReplay(*frame_args, action_shape=box)
        return PrioritizedFrameReplay(
            *frame_args,
            action_shape=box,
            alpha=per.priority_alpha,
            beta=per.priority_beta,
            eps=per.priority_eps,
        )
    args = (algo.buffer_size, obs_shape, obs_dtype, act_shape, act_dtype, device, num_envs, n, gamma, windows)
    if per is None:
        return ReplayBuffer(*args)
    return PrioritizedReplayBuffer(
        *args, alpha=per.priority_alpha, beta=per.priority_beta, eps=per.priority_eps
    )


def waits_for_fire(envs: gym.vector.VectorEnv, env_id: str) -> bool:
    """Whether an Atari game's second action is FIRE (the games that wait for it after a lost life)."""
    names = action_names(envs, env_id)
    return names is not None and len(names) > 1 and names[1] == "FIRE"


class Callback:
    """Hooks into a running Trainer, handed to ``Agent.train(callbacks=...)`` (or ``Trainer.run``).

    The trainer calls each method at one point of its loop; the defaults do nothing, so a callback
    overrides what it needs. A hook gets the trainer and may read anything on it (``progress``, the
    ``logger``, the learner); one that changes what the run learns breaks rule 6 (reproducible runs),
    so hooks are for watching, recording and stopping (``trainer.request_stop()``, or ending the
    process)."""

    def on_step(self, trainer: Trainer, step: Step) -> None:
        """After each vector step has been counted (``trainer.progress``, and the learner told) and
        its finished episodes logged (with IM: queued until the intrinsic rewards of their rollout,
        or off-policy of their train_freq block, are known), before any update it leads to; ``step``
        is what the collector returned (its ``episodes`` hold every episode it ended)."""

    def on_checkpoint(self, trainer: Trainer, tag: str, path: Path) -> None:
        """After the trainer wrote a checkpoint while it runs: ``step_N`` (periodic) or ``best``.
        The one ``Agent.train`` writes when the run returns (``final``, or ``step_N`` after a signal)
        comes after the loop and calls no hook."""


class Trainer:
    def __init__(
        self,
        *,
        config: RunConfig,
        algo: Algorithm,
        envs: gym.vector.VectorEnv,
        device: torch.device,
        run_dir: Path,
        progress: Progress,
        evaluate: Evaluate,
        save: Save,
        obs_norm: ObsNormalizer | None = None,
        reward_scaler: RewardScaler | None = None,
        intrinsic: IntrinsicReward | None = None,
        intrinsic_norm: IntrinsicReturnNormalizer | None = None,
        resume: dict[str, Any] | None = None,
    ) -> None:
        """The run's parts, built and owned by the Agent: the trainer steps ``envs`` with ``algo``,
        advances ``progress``, logs into ``run_dir``, calls ``evaluate`` and ``save`` when they are
        due and passes batches through the IM module (``intrinsic``) when there is one.
        ``resume``: what a checkpoint holds beyond those parts (trainer state, RNG, arrays); the
        trainer then continues that run exactly: logs cut back to the checkpoint, envs restored."""
        cfg = config
        self.cfg = cfg
        self.algo = algo
        self.envs = envs
        self.progress = progress
        self.evaluate = evaluate
        self.save = save
        self.obs_norm, self.reward_scaler = obs_norm, reward_scaler
        atari = is_atari(cfg.env.id)
        self.collector = Collector(
            envs,
            device,
            seed=cfg.train.seed,
            env_actions=algo.env_actions,
            obs_norm=obs_norm,
            reward_scaler=reward_scaler,
            clip_reward=atari and cfg.env.atari.clip_reward,
            life_loss_terminal=atari and cfg.env.atari.terminal_on_life_loss,
            fire_after_life_loss=atari and cfg.env.atari.fire_reset and waits_for_fire(envs, cfg.env.id),
            resuming=resume is not None,
        )
        if resume is not None:
            truncate_logs(run_dir, progress.global_step)
        purge = progress.global_step + 1 if resume is not None else None
        extra: tuple[str, ...] = ("rooms",) if "MontezumaRevenge" in cfg.env.id else ()
        self.im: IntrinsicStage | None = None
        if intrinsic is not None:
            self.im = IntrinsicStage(intrinsic, cfg.intrinsic, intrinsic_norm, envs.num_envs)
            extra = (*extra, "intrinsic_return", "intrinsic_paid", "extrinsic_paid")
        self.pending: list[tuple[int, int, dict[str, Any], bool]] = []
        """With IM: (t, env, row, written) of episodes that ended at row t of the rollout (on-policy) or
        of the intrinsic stage's queue (off-policy), written once those intrinsic rewards (and so
        their intrinsic_return and intrinsic_paid) are known; ``written``: already written when a run
        stopped."""
        self.logger = RunLogger(run_dir, cfg.log.tensorboard, purge_step=purge, episode_extra=extra)
        self.recent: deque[float] = deque(maxlen=cfg.log.return_window)
        space = envs.single_observation_space
        obs_shape = tuple(space.shape or ())
        obs_dtype = self.collector.obs.dtype
        act_space = envs.single_action_space
        act_shape = tuple(act_space.shape or ())
        act_dtype = torch.long if self.algo.discrete else torch.float32
        if self.algo.on_policy:
            assert isinstance(cfg.algo, OnPolicyConfig)
            if not isinstance(algo, OnPolicyAlgorithm):
                raise TypeError(f"{algo.name} is on-policy but does not follow OnPolicyAlgorithm")
            self.on_algo = algo
            self.rollout = Rollout.allocate(
                cfg.algo.n_steps,
                envs.num_envs,
                obs_shape,
                obs_dtype,
                act_shape,
                act_dtype,
                device,
                raw=obs_norm is not None and intrinsic is not None,
                streams=1 if self.im is None else self.im.streams,
                gamma2=cfg.intrinsic.gamma,
            )
            self.stores = self.rollout_stores(algo, self.rollout)
        else:
            assert isinstance(cfg.algo, OffPolicyConfig)
            self.off_cfg = cfg.algo
            self.replay = make_replay(
                cfg.algo, space, act_space, envs.num_envs, obs_dtype, device, self.im is not None
            )
            prio = cfg.algo if isinstance(cfg.algo, PrioritizedReplayConfig) else None
            self.replay_beta0 = 1.0 if prio is None else float(prio.priority_beta)
        # training action counts since the last update row (discrete actions): RUN_DIR/actions.csv
        n_act = int(act_space.n) if isinstance(act_space, gym.spaces.Discrete) else 0
        self.action_counts = torch.zeros(n_act, dtype=torch.long, device=device)
        self.running = False
        self.stop_requested = False
        self.stop_signal: int | None = None
        """The signal (SIGINT / SIGTERM) that stopped the last ``run`` early, else None."""
        self.reached_target_at: int | None = None
        """The step at which an evaluation first reached ``train.stop_at_return``, else None."""
        self.callbacks: Sequence[Callback] = ()
        self._clock = time.perf_counter()
        self._sps_mark = (progress.global_step, self._clock)
        if resume is not None:
            self.load_state_dict(resume)

    @staticmethod
    def rollout_stores(algo: OnPolicyAlgorithm, rollout: Rollout) -> list[tuple[str, torch.Tensor]]:
        """(name in ``act``'s extras, Rollout tensor it is stored in) for every entry the learner names
        in ``stored_extras``; an entry the rollout has no room for is an error here, not mid-run."""
        out = []
        for name in algo.stored_extras:
            field = ROLLOUT_FIELDS.get(name)
            buf = None if field is None else getattr(rollout, field)
            if buf is None:
                raise RLStudyError(
                    f"{algo.name} stores {name!r} per step, which this rollout has no room for"
                )
            out.append((name, buf))
        return out

    # --- state ---------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The episodes in flight: collector, environments (None where they cannot be captured),
        the replay position and the recent returns. Replay contents go to ``arrays()``."""
        return {
            "collector": encode(self.collector.state_dict()),
            "envs": encode(capture_envs(self.envs)),
            "replay": None
            if self.algo.on_policy or not self.cfg.checkpoint.save_replay
            else self.replay.position(),
            "recent": list(self.recent),
            "action_counts": self.action_counts.clone(),
            "intrinsic": None if self.im is None else self.im.state_dict(),
            "pending": [list(p) for p in self.pending],
        }

    def arrays(self) -> dict[str, np.ndarray]:
        if self.algo.on_policy or not self.cfg.checkpoint.save_replay:
            return {}
        return self.replay.arrays()

    def load_state_dict(self, resume: dict[str, Any]) -> None:
        state: dict[str, Any] | None = resume.get("trainer")
        envs_state = None if state is None else decode(state["envs"])
        if state is not None and envs_state is not None:
            restore_envs(self.envs, envs_state)
            self.collector.load_state_dict(decode(state["collector"]))
        else:
            warnings.warn(
                f"{self.cfg.env.id}: the environments' state was not saved, so they restart with new "
                "episodes; this resume is exact for the learner but not for the episodes in flight",
                stacklevel=3,
            )
            self.collector.reset(seed=self.cfg.train.seed + self.progress.global_step)
        if state is not None:
            self.recent.extend(state["recent"])
            if state["replay"] is not None and not self.algo.on_policy:
                self.replay.load(resume["arrays"], state["replay"])
            if state.get("action_counts") is not None:
                self.action_counts.copy_(state["action_counts"])
            if state.get("intrinsic") is not None and self.im is not None:
                self.im.load_state_dict(state["intrinsic"])
            self.pending = [
                (int(t), int(env), dict(row), bool(w)) for t, env, row, w in state.get("pending", [])
            ]
        set_rng_state(resume["rng"])

    # --- the loop ------------------------------------------------------------------------------
    def run(self, until: int, until_episodes: int | None = None, callbacks: Sequence[Callback] = ()) -> None:
        """Train until ``until`` environment steps or ``until_episodes`` episodes (None: no episode
        budget), whichever comes first, or until a signal or ``request_stop`` asks to stop; schedules
        anneal over the plan, ``train.total_steps``. ``callbacks`` are called while this run lasts."""
        p = self.progress
        episodes = until_episodes if until_episodes is not None else float("inf")
        self.stop_requested = False
        self.stop_signal = None
        self.callbacks = tuple(callbacks)
        previous = self._catch_signals()
        self.running = True
        self._clock = self._flushed = time.perf_counter()
        self._sps_mark = (p.global_step, self._clock)
        try:
            with ProgressDisplay(until, p.global_step, enabled=self.cfg.train.progress) as display:
                while p.global_step < until and p.episodes < episodes and not self.stop_requested:
                    if self.algo.on_policy:
                        self.on_policy_iteration()
                    else:
                        self.off_policy_step()
                    self.maybe_evaluate()
                    self.maybe_checkpoint()
                    display.show(p.global_step, self.recent_mean)
                    if time.perf_counter() - self._flushed > 5.0:  # logs readable while training runs
                        self.logger.flush()
                        self._flushed = time.perf_counter()
                display.show(p.global_step, self.recent_mean, force=True)
            self.write_pending_early()  # not after an error: the module may be what failed
        finally:
            self.bank_time()
            self.running = False
            self.callbacks = ()
            self.logger.flush()
            for sig, handler in previous.items():
                signal.signal(sig, handler)

    def request_stop(self) -> None:
        """Stop the loop after the current step or rollout (the Agent then saves a checkpoint)."""
        self.stop_requested = True

    def _catch_signals(self) -> dict[int, Any]:
        """SIGINT / SIGTERM ask the loop to stop after the current step or rollout; the agent then
        saves a checkpoint. A second signal acts as usual (interrupts at once)."""
        if threading.current_thread() is not threading.main_thread():
            return {}
        previous: dict[int, Any] = {}

        def handler(signum: int, frame: Any) -> None:
            self.stop_requested = True
            self.stop_signal = signum
            signal.signal(signum, previous[signum])

        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, handler)
        return previous

    def on_policy_iteration(self) -> None:
        self.collect_rollout()
        self.learn_rollout()

    def collect_rollout(self) -> None:
        """Fill ``rollout`` with T vector steps of the learner's policy (the extras it names in
        ``stored_extras`` included) and bootstrap its end with ``value`` of the next observation."""
        r, algo = self.rollout, self.on_algo
        for t in range(r.T):
            s = self.collector.step(algo.act)
            r.obs[t] = s.obs
            if r.raw_obs is not None:
                assert s.raw_obs is not None
                r.raw_obs[t] = s.raw_obs
            r.actions[t] = s.actions
            for name, buf in self.stores:
                buf[t] = s.extras[name]
            r.extrinsic[t] = s.rewards
            r.terminated[t] = s.terminated
            r.truncated[t] = s.truncated
            r.valid[t] = s.valid
            self.count(s, t=t)
        r.next_obs[-1] = self.collector.obs
        if r.raw_next_obs is not None:
            r.raw_next_obs[-1] = self.collector.raw_obs
        if self.action_counts.numel():
            self.action_counts += torch.bincount(r.actions[r.valid], minlength=self.action_counts.numel())
        last = algo.value(self.collector.obs)
        if last.dim() == 2:  # (N, 2): both value heads bootstrap the rollout end
            r.finish(last[:, 0], last[:, 1])
        else:
            r.finish(last)

    def learn_rollout(self) -> None:
        """The collected rollout through the intrinsic stage (when there is one), then one learner
        update on it, logged."""
        r = self.rollout
        im_terms: dict[str, float] = {}
        if self.im is None:
            r.rewards.copy_(r.extrinsic)
        else:
            im_terms = self.im.rollout(r, self.progress_remaining())
            self.write_pending(r.intrinsic, self.im.last_paid)
        self.log_update({**self.algo.update(r), **im_terms})

    def write_pending(
        self, r_int: torch.Tensor | None, paid: torch.Tensor | None, early: bool = False
    ) -> None:
        """Write the pending episodes' rows with their intrinsic_return from ``r_int`` (T, N), the
        intrinsic rewards of the block they ended in, and their intrinsic_paid from ``paid`` (T, N),
        the same rewards as paid, and clear them (rows written early are skipped). ``early``: the
        block is not complete (``write_pending_early``): the episode sums are only read, and the rows
        stay pending, marked written."""
        if self.im is None or r_int is None:
            return
        assert paid is not None
        ends = [(t, env) for t, env, _, _ in self.pending]
        sums = self.im.episode_sums(r_int, paid, ends, commit=not early)
        for k, ((t, env, row, written), (ret, pay)) in enumerate(zip(self.pending, sums, strict=True)):
            if not written:
                self.logger.episode({**row, "intrinsic_return": ret, "intrinsic_paid": pay})
                self.pending[k] = (t, env, row, True)
        if not early:
            self.pending.clear()

    def write_pending_early(self) -> bool:
        """Off-policy with IM, at a checkpoint or when a run stops between two flushes: write the rows
        of the episodes that ended since the last flush, their intrinsic_return and intrinsic_paid
        read from the queue as it would be flushed now (with the scale and coef the flush pays them
        with); the queue stays, so a resumed run flushes the same blocks as one never stopped (only
        these rows' logged values may differ in the last bits from an uninterrupted run's, which reads
        them from a larger block). Whether any row was written."""
        if self.im is None or self.algo.on_policy or not any(not w for *_, w in self.pending):
            return False
        r_int = self.im.peek()
        paid = None if r_int is None else self.im.paid(r_int, self.flush_progress())
        self.write_pending(r_int, paid, early=True)
        return True

    def flush_progress(self) -> float:
        """Off-policy: ``progress_remaining`` at the vector step that will cross the next train_freq
        boundary, where the queued steps are flushed (and their intrinsic reward weighed)."""
        g, n, every = self.progress.global_step, self.collector.n, self.off_cfg.train_freq
        boundary = (g // every + 1) * every
        return remaining(g + n * -(-(boundary - g) // n), self.cfg.train.total_steps)

    def off_policy_step(self) -> None:
        progress, cfg = self.progress, self.off_cfg
        warm = progress.global_step < cfg.learning_starts
        policy = self.random_policy if warm else self.algo.act
        before = progress.global_step
        s = self.collector.step(policy)
        t = None if self.im is None else self.im.defer(s)
        # the replay stores values before the running normalisers; sampling normalises them with the
        # statistics of the moment (``normalized``), so old entries never carry old statistics
        obs, nxt, rew = s.raw_obs, s.raw_next_obs, s.raw_rewards
        assert obs is not None and nxt is not None and rew is not None and s.env_done is not None
        valid = None if s.all_valid else s.valid
        self.replay.add(obs, s.actions, rew, nxt, s.terminated, s.truncated, valid, s.env_done)
        self.count(s, t=t)
        if self.action_counts.numel():
            acts = s.actions if s.all_valid else s.actions[s.valid]
            self.action_counts += torch.bincount(acts.long(), minlength=self.action_counts.numel())
        # train_freq counts steps over all envs: N envs may cross several boundaries in one vector step
        crossed = progress.global_step // cfg.train_freq - before // cfg.train_freq
        learns = progress.global_step > cfg.learning_starts
        if crossed and self.im is not None:  # the steps since the last boundary, rewarded in one pass
            # before learning starts the rewards are logged only: the normaliser's scale is first
            # advanced by the block whose boundary trains (as an on-policy run's first rollout)
            r_int = self.im.flush(advance_norm=learns, progress_remaining=self.progress_remaining())
            self.write_pending(r_int, self.im.last_paid)
        if crossed and learns:
            n_updates = crossed * cfg.gradient_steps
            sums: dict[str, float] = {}
            counts: dict[str, int] = {}  # the IM module's terms come only from batches it trained on
            per = self.replay if isinstance(self.replay, PrioritizedReplay) else None
            if per is not None:
                frac = min(progress.global_step / max(self.cfg.train.total_steps, 1), 1.0)
                per.beta = self.replay_beta0 + (1.0 - self.replay_beta0) * frac
            # a plain replay gathers the batches of one boundary at once (nothing is stored in between)
            plain = self.replay if type(self.replay) is ReplayBuffer and n_updates > 1 else None
            batches = None if plain is None else iter(plain.sample_many(n_updates, cfg.batch_size))
            for _ in range(n_updates):
                batch = next(batches) if batches is not None else self.replay.sample(cfg.batch_size)
                raw_obs, raw_next = batch.obs, batch.next_obs  # the replay holds raw observations
                batch = self.normalized(batch)
                im_terms: dict[str, float] = {}
                if self.im is not None:
                    keep_raw = self.obs_norm is not None
                    im_terms = self.im.sampled(
                        batch,
                        raw_obs if keep_raw else None,
                        raw_next if keep_raw else None,
                        self.progress_remaining(),
                    )
                for k, x in {**self.algo.update(batch), **im_terms}.items():
                    sums[k] = sums.get(k, 0.0) + x
                    counts[k] = counts.get(k, 0) + 1
                if per is not None and batch.new_priorities is not None and batch.indices is not None:
                    per.update_priorities(batch.indices, batch.new_priorities)
            self.log_update({k: x / counts[k] for k, x in sums.items()})

    def normalized(self, batch: Transitions) -> Transitions:
        """A sampled batch of raw values as the learner sees them: observations and rewards through
        the running normalisers' current statistics (frozen: sampling never updates them)."""
        norm, scaler = self.obs_norm, self.reward_scaler
        if norm is not None:
            batch.obs, batch.next_obs = norm(batch.obs, update=False), norm(batch.next_obs, update=False)
        if scaler is not None:
            batch.rewards = scaler.scale(batch.rewards)
        return batch

    def random_policy(self, obs: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        return self.algo.random_actions(obs.shape[0]), {}

    # --- bookkeeping ---------------------------------------------------------------------------
    def progress_remaining(self) -> float:
        """The fraction of the planned run still ahead, as the learner's schedules see it."""
        return remaining(self.progress.global_step, self.cfg.train.total_steps)

    def wall_time(self) -> float:
        """Training seconds of this run so far, over all sessions, evaluation time excluded."""
        if not self.running:
            return self.progress.train_seconds
        return self.progress.train_seconds + (time.perf_counter() - self._clock)

    def bank_time(self) -> None:
        """Add the training seconds since the last banking to ``progress.train_seconds``."""
        if self.running:
            now = time.perf_counter()
            self.progress.train_seconds += now - self._clock
            self._clock = now

    def checkpoint(self, tag: str) -> None:
        """Write checkpoint ``tag`` through the Agent's ``save`` (time banked first, so it holds the
        training seconds so far), then call the ``on_checkpoint`` hooks. Episodes still waiting for
        their intrinsic rewards are written first (``write_pending_early``), so a resumed run never
        writes a row twice."""
        if self.write_pending_early():
            self.logger.flush()
        self.bank_time()
        path = self.save(tag)
        for cb in self.callbacks:
            cb.on_checkpoint(self, tag, path)

    def count(self, s: Step, t: int | None = None) -> None:
        """Advance the counters over one vector step and log the episodes it ended. With IM (``t``:
        the step's row in the rollout, or in the intrinsic stage's queue) an episode's row waits in
        ``pending`` until the block's intrinsic rewards, and so its intrinsic_return, are known."""
        p = self.progress
        p.global_step += self.collector.n
        for ep in s.episodes:
            p.episodes += 1
            self.recent.append(ep.ret)
            row = {
                "global_step": p.global_step,
                "episode": p.episodes,
                "env": ep.env,
                "wall_time_s": round(self.wall_time(), 4),
                "return": ep.ret,
                "length": ep.length,
                **({"rooms": ep.rooms} if ep.rooms is not None else {}),
            }
            if self.im is not None and t is not None:
                row["extrinsic_paid"] = ep.paid_ret
                self.pending.append((t, ep.env, row, False))
            else:
                self.logger.episode(row)
        self.algo.set_progress(p.global_step, p.episodes, self.cfg.train.total_steps)
        for cb in self.callbacks:
            cb.on_step(self, s)

    def log_update(self, terms: dict[str, float]) -> None:
        p = self.progress
        p.updates += 1
        now = time.perf_counter()
        step0, t0 = self._sps_mark
        sps = (p.global_step - step0) / max(now - t0, 1e-9)
        self._sps_mark = (p.global_step, now)
        row: dict[str, Any] = {
            "global_step": p.global_step,
            "update": p.updates,
            "wall_time_s": round(self.wall_time(), 4),
            "sps": round(sps, 1),
        }
        row.update(terms)
        self.logger.update(row)
        if self.action_counts.numel():
            counts = self.action_counts.tolist()
            self.logger.actions.write(
                {"global_step": p.global_step, **{f"action_{i}": c for i, c in enumerate(counts)}}
            )
            self.action_counts.zero_()

    def recent_mean(self) -> float | None:
        return float(np.mean(self.recent)) if self.recent else None

    def maybe_evaluate(self) -> None:
        every = self.cfg.train.eval_every
        p = self.progress
        if every is None or p.global_step // every <= p.evals_done:
            return
        p.evals_done = p.global_step // every
        t0 = time.perf_counter()
        seed = eval_seed(self.cfg.train.seed, p.evals_done)
        result = self.evaluate(self.cfg.train.eval_episodes, self.cfg.train.eval_deterministic, seed)
        spent = time.perf_counter() - t0
        self._clock += spent  # evaluation time is not training time
        self._sps_mark = (self._sps_mark[0], self._sps_mark[1] + spent)
        row = {"global_step": p.global_step, "wall_time_s": round(self.wall_time(), 4)}
        row.update(
            {k: result[k] for k in ("mean_return", "std_return", "min_return", "max_return", "episodes")}
        )
        self.logger.evaluation(row)
        self.logger.flush()
        improved = p.best_eval is None or result["mean_return"] > p.best_eval
        if improved:
            p.best_eval = result["mean_return"]
            if self.cfg.checkpoint.save_best:
                self.checkpoint("best")
        target = self.cfg.train.stop_at_return
        if target is not None and result["mean_return"] >= target:
            self.stop_requested = True
            self.reached_target_at = p.global_step

    def maybe_checkpoint(self) -> None:
        p, ck = self.progress, self.cfg.checkpoint
        due = False
        if ck.every_steps is not None and p.global_step // ck.every_steps > p.checkpoints_done:
            p.checkpoints_done = p.global_step // ck.every_steps
            due = True
        if ck.every_episodes is not None and p.episodes // ck.every_episodes > p.episode_checkpoints_done:
            p.episode_checkpoints_done = p.episodes // ck.every_episodes
            due = True
        if due:
            self.logger.flush()
            self.checkpoint(f"step_{p.global_step}")

    def close(self) -> None:
        self.logger.close()
