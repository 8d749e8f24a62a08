"""Guards for the defects a line-by-line review of the learners found: each trained without an error
and learned something other than what the config says. Each test fails on the code before its fix."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch

import rlstudy
from rlstudy.algos.dqn import DQN, DQNConfig
from rlstudy.io.logging import read_csv

NO_TB = ["log.tensorboard=false"]


def optimizer_steps(optimizer: torch.optim.Optimizer) -> int:
    state = optimizer.state_dict()["state"]
    return int(state[0]["step"]) if state else 0


@pytest.mark.parametrize("num_envs", [1, 4])
def test_off_policy_updates_scale_with_the_steps_taken(tmp_path: Path, num_envs: int) -> None:
    """Defect 2: one round of gradient_steps ran per vector step however many train_freq boundaries
    it crossed, so 4 envs did a quarter of the updates of 1 env. train_freq counts steps over all envs."""
    agent = rlstudy.create(
        "dqn",
        "CartPole-v1",
        run_dir=tmp_path / "run",
        quiet=True,
        total_steps=400,
        num_envs=num_envs,
        overrides=NO_TB
        + [
            "train.eval_every=null",
            "algo.learning_starts=0",
            "algo.train_freq=1",
            "algo.gradient_steps=1",
            "algo.batch_size=8",
        ],
    )
    agent.train()
    assert agent.global_step == 400
    # every env step crosses one train_freq boundary: 400 updates with 1 env or 4 (was 100 with 4)
    assert optimizer_steps(agent.algo.optimizer) == 400
    agent.close()


def test_dqn_polyak_target_steps_once_per_interval_passed() -> None:
    """Defect 2 (targets): with 4 envs and target_update_interval 1, a vector step passes 4 intervals;
    the target moves 4 Polyak steps, target <- q + (target - q) (1 - tau)^4, not 1."""
    torch.manual_seed(0)
    space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    cfg = DQNConfig(tau=0.5, target_update_interval=1, net={"hidden": [8]})
    algo = DQN(cfg, space, gym.spaces.Discrete(2), torch.device("cpu"), 1000)
    with torch.no_grad():
        for p in algo.q.parameters():
            p.add_(1.0)  # online and target now differ by 1 everywhere
    before = [p.clone() for p in algo.q_target.parameters()]
    algo.set_progress(4, 0)
    for t0, t1, q in zip(before, algo.q_target.parameters(), algo.q.parameters(), strict=True):
        torch.testing.assert_close(t1, q + (t0 - q) * 0.5**4)
    assert algo.target_syncs == 4


def test_noisy_dqn_greedy_actions_use_the_mean_weights() -> None:
    """Defect 5: deterministic acting with noisy nets used the last noise drawn, so the 'greedy'
    evaluation policy changed with every training step. It must be argmax of the mean weights."""
    torch.manual_seed(0)
    space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    cfg = DQNConfig(noisy=True, noisy_sigma=5.0, net={"hidden": [16]})
    algo = DQN(cfg, space, gym.spaces.Discrete(4), torch.device("cpu"), 1000)
    obs = torch.randn(256, 3)
    with torch.no_grad():
        h = algo.q.body(algo.q.encoder(obs))
        head: Any = algo.q.advantage
        mean_greedy = torch.nn.functional.linear(h, head.mu_w, head.mu_b).argmax(-1)
        noisy_greedy = algo.q(obs).argmax(-1)
    assert not torch.equal(mean_greedy, noisy_greedy)  # the noise is large enough to matter here
    for _ in range(3):
        algo.act(obs)  # stochastic acting resamples the noise
        assert torch.equal(algo.act(obs, deterministic=True)[0], mean_greedy)


def test_ppo_target_kl_stops_before_the_step_that_exceeds_it(tmp_path: Path) -> None:
    """Defect 6: the KL test ran after optimizer.step(), one step late (SB3 tests before). The first
    minibatch has KL 0 and steps; the second exceeds 1.5 x 1e-9 and must not step."""
    agent = rlstudy.create(
        "ppo",
        "CartPole-v1",
        run_dir=tmp_path / "run",
        quiet=True,
        total_steps=64,
        num_envs=1,
        overrides=NO_TB
        + [
            "train.eval_every=null",
            "algo.n_steps=64",
            "algo.batch_size=16",
            "algo.target_kl=1e-9",
            "algo.lr=0.001",
        ],
    )
    agent.train()
    assert optimizer_steps(agent.algo.optimizer) == 1
    agent.close()


@pytest.mark.parametrize(
    ("env_id", "extra"),
    [
        ("CartPole-v1", []),
        # gSDE: evaluation must also leave training's noise matrices alone (2 training envs, as many
        # as the evaluation's, so a matrix it left behind would fit and be used)
        ("Pendulum-v1", ["algo.sde=true", "algo.sde_sample_freq=-1", "env.num_envs=2", "algo.n_steps=128"]),
    ],
)
def test_periodic_evaluation_does_not_draw_from_the_training_streams(
    tmp_path: Path, env_id: str, extra: list[str]
) -> None:
    """Defect 8: stochastic periodic evaluation sampled actions from the global torch RNG, so
    changing train.eval_every changed the learning curve. Two runs differing only in eval_every
    must log identical losses."""
    losses = []
    for every in (512, 1024):
        run = tmp_path / f"every{every}"
        agent = rlstudy.create(
            "ppo",
            env_id,
            run_dir=run,
            quiet=True,
            seed=1,
            total_steps=3072,
            overrides=NO_TB
            + [
                f"train.eval_every={every}",
                "train.eval_episodes=2",
                "train.eval_envs=2",
                "train.eval_deterministic=false",
                "checkpoint.save_best=false",
                *extra,
            ],
        )
        agent.train()
        agent.close()
        assert len(read_csv(run / "evals.csv")) == 3072 // every
        losses.append(
            [
                {k: v for k, v in r.items() if k not in ("wall_time_s", "sps")}
                for r in read_csv(run / "updates.csv")
            ]
        )
    assert len(losses[0]) > 5 and losses[0] == losses[1]


def test_off_policy_replay_stores_raw_values_and_normalises_when_sampling(tmp_path: Path) -> None:
    """Defect 4: with normalize_obs / normalize_reward an off-policy replay stored normalised values,
    so old entries carried old statistics. It stores raw values (Pendulum's observations lie on the
    unit circle, and its reward is a formula of them) and normalises a sampled batch with the
    statistics of the moment."""
    agent = rlstudy.create(
        "sac",
        "Pendulum-v1",
        run_dir=tmp_path / "run",
        quiet=True,
        total_steps=300,
        overrides=NO_TB
        + [
            "train.eval_every=null",
            "env.normalize_obs=true",
            "env.normalize_reward=true",
            "algo.learning_starts=100",
            "algo.n_step=1",
        ],
    )
    agent.train()
    trainer: Any = agent.trainer
    rb = trainer.replay
    k = rb.size
    cos, sin, thdot = rb.obs[:k].double().unbind(-1)
    torch.testing.assert_close(cos**2 + sin**2, torch.ones(k, dtype=torch.float64), atol=1e-5, rtol=0)
    u = torch.as_tensor(agent.algo.env_actions(rb.actions[:k]), dtype=torch.float64).reshape(-1)
    r = -(torch.atan2(sin, cos) ** 2 + 0.1 * thdot**2 + 0.001 * u.clamp(-2, 2) ** 2)
    torch.testing.assert_close(rb.rewards[:k].double(), r, atol=1e-4, rtol=1e-4)
    batch = trainer.normalized(rb.gather(torch.arange(k)))
    assert agent.obs_norm is not None and agent.reward_scaler is not None
    torch.testing.assert_close(batch.obs, agent.obs_norm(rb.obs[:k], update=False))
    torch.testing.assert_close(batch.rewards, agent.reward_scaler.scale(rb.rewards[:k]))
    agent.close()


def test_episode_budget_ends_the_run_and_resume_to_more_episodes_is_exact(tmp_path: Path) -> None:
    """Budgets in episodes, as the thesis counts them: training stops at the first step whose count
    of finished episodes reaches the budget; improving a 15-episode agent to 30 ends bit for bit
    where a 30-episode run ends."""
    over = NO_TB + ["train.eval_every=null", "algo.learning_starts=100", "algo.train_freq=4"]
    over += ["algo.gradient_steps=1"]

    def make(name: str) -> Any:
        return rlstudy.create(
            "dqn", "CartPole-v1", run_dir=tmp_path / name, quiet=True, seed=2, overrides=over
        )

    whole = make("whole")
    whole.train(until_episodes=30)
    assert whole.episodes == 30 and whole.global_step < whole.config.train.total_steps
    whole.close()
    part = make("part")
    part.train(episodes=15)
    assert part.episodes == 15
    part.close()
    resumed = rlstudy.load(tmp_path / "part", quiet=True)
    resumed.train(until_episodes=30)
    assert (resumed.episodes, resumed.global_step) == (30, whole.global_step)
    resumed.close()
    a = rlstudy.load(tmp_path / "whole").algo.state_dict()["nets"]["q"]
    b = rlstudy.load(tmp_path / "part").algo.state_dict()["nets"]["q"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    rows = [read_csv(tmp_path / n / "episodes.csv") for n in ("whole", "part")]
    strip = [[{k: v for k, v in r.items() if k != "wall_time_s"} for r in rs] for rs in rows]
    assert len(strip[0]) == 30 and strip[0] == strip[1]


def test_cli_episode_budget_and_unusable_run_dir(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`--episodes N` ends training at N episodes; a run directory that cannot be created ends in one
    line and exit 2, not a traceback."""
    from rlstudy.cli import main

    run = tmp_path / "run"
    code = main(["train", "ppo", "CartPole-v1", "--episodes", "12", "--run-dir", str(run), "--quiet",
                 "--set", "log.tensorboard=false", "--set", "train.eval_every=null"])  # fmt: skip
    assert code == 0
    rows = read_csv(run / "episodes.csv")
    # 8 envs finish episodes together: the run stops in the rollout where the 12th episode ended
    assert len(rows) >= 12 and int(rows[-1]["global_step"]) < 100_000
    capsys.readouterr()
    code = main(["train", "ppo", "CartPole-v1", "--run-dir", "/proc/x/run", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("rlstudy: error:") and "/proc/x" in err[0]
