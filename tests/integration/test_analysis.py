"""Evaluation, behaviour metrics, videos and plots on real (tiny) runs."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import imageio.v3 as iio
import imageio_ffmpeg
import numpy as np
import pytest
import torch

import rlstudy
from rlstudy.analysis import plots
from rlstudy.analysis.coverage import RoomCoverage, StateCoverage
from rlstudy.analysis.evaluate import action_entropy, run_episodes
from rlstudy.cli import main
from rlstudy.envs.toy import register_toy_envs

EVAL_FIELDS = {
    "mean_return",
    "std_return",
    "min_return",
    "max_return",
    "mean_length",
    "episodes",
    "returns",
    "lengths",
    "action_counts",
    "action_names",
    "action_entropy",
    "distinct_states",
    "rooms_visited",
    "episode_action_counts",
    "episode_envs",
    "global_step",
    "deterministic",
    "seed",
}


def rlstudy_cli(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "rlstudy", *args], capture_output=True, text=True, timeout=120, env=env
    )


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("analysis") / "ppo"
    agent = rlstudy.create(
        "ppo",
        "CartPole-v1",
        run_dir=run,
        quiet=True,
        overrides=["log.tensorboard=false", "train.eval_every=1000", "train.eval_episodes=2"],
    )
    agent.train(2000)
    agent.close()
    return run


@pytest.fixture(scope="module")
def untrained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A saved, untrained agent: its CartPole episodes are short, so videos of it are quick."""
    run = tmp_path_factory.mktemp("analysis") / "fresh"
    agent = rlstudy.create("ppo", "CartPole-v1", run_dir=run, quiet=True, overrides=["log.tensorboard=false"])
    agent.save("final")
    agent.close()
    return run


# --- behaviour metrics ---------------------------------------------------------------------------
def test_action_entropy_hand_values() -> None:
    assert action_entropy(np.array([5, 5])) == pytest.approx(math.log(2))
    assert action_entropy(np.array([4, 0, 0])) == 0.0
    assert action_entropy(np.array([1, 3])) == pytest.approx(-(0.25 * math.log(0.25) + 0.75 * math.log(0.75)))


def test_state_coverage_rounds_to_one_decimal() -> None:
    cov = StateCoverage(decimals=1)
    for obs in ([0.12, -0.04], [0.14, 0.04], [0.16, 0.0]):
        cov.observe(0, np.array(obs, dtype=np.float32))
    assert cov.count == 2  # (0.1, 0.0) twice (-0.0 and 0.0 alike), then (0.2, 0.0)


class Recorder:
    """A Coverage that keeps every (env, observation) it is shown."""

    def __init__(self) -> None:
        self.seen: list[tuple[int, float]] = []

    def observe(self, i: int, obs: np.ndarray) -> None:
        self.seen.append((i, float(obs[0])))

    def summary(self) -> dict[str, int | list[int] | None]:
        return {"distinct_states": len(self.seen), "rooms_visited": None}


def test_coverage_sees_every_observation_of_the_counted_episodes_and_no_other() -> None:
    """Counter env observations are 1000 * episode + t: each counted episode of L steps must show
    t = 0..L in order, and the episodes an env plays after its share must not be shown."""
    register_toy_envs()
    envs = gym.vector.SyncVectorEnv([lambda: gym.make("rlstudy/Counter-v0") for _ in range(2)])
    rec = Recorder()
    turn = {"k": 0}

    def act(obs: torch.Tensor) -> torch.Tensor:
        turn["k"] += 1
        return torch.full((obs.shape[0],), turn["k"] % 2)

    result = run_episodes(envs, act, torch.as_tensor, lambda a: a.numpy(), episodes=5, seed=3, coverage=rec)
    envs.close()
    assert len(result.returns) == 5 and result.returns == [float(n) for n in result.lengths]
    assert sorted(result.episode_envs) == [0, 0, 1, 1, 1]
    for i in (0, 1):
        lengths = [n for n, e in zip(result.lengths, result.episode_envs, strict=True) if e == i]
        expected = [1000.0 * ep + t for ep, n in enumerate(lengths) for t in range(n + 1)]
        assert [o for e, o in rec.seen if e == i] == expected
    for counts, length in zip(result.episode_action_counts, result.lengths, strict=True):
        assert sum(counts.values()) == length
    assert result.action_counts == {a: sum(c[a] for c in result.episode_action_counts) for a in (0, 1)}
    assert result.coverage["distinct_states"] == sum(result.lengths) + 5


def test_montezuma_rooms_come_from_ram_address_3() -> None:
    import ale_py

    gym.register_envs(ale_py)
    envs = gym.vector.SyncVectorEnv([lambda: gym.make("ALE/MontezumaRevenge-v5")])
    obs, _ = envs.reset(seed=0)
    rooms = RoomCoverage(envs)
    rooms.observe(0, obs[0])
    ale = envs.envs[0].unwrapped.ale  # type: ignore[attr-defined]
    ale.setRAM(3, 4)
    rooms.observe(0, obs[0])
    envs.close()
    assert rooms.summary() == {"distinct_states": None, "rooms_visited": [1, 4]}  # the game starts in room 1


# --- evaluate ------------------------------------------------------------------------------------
def test_evaluate_json_and_files(trained: Path) -> None:
    p = rlstudy_cli("evaluate", str(trained), "--episodes", "4", "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)  # exactly one JSON object on stdout
    assert set(out) == EVAL_FIELDS
    assert out["episodes"] == 4 and len(out["returns"]) == len(out["lengths"]) == 4
    assert out["returns"] == [float(n) for n in out["lengths"]]  # CartPole pays 1 per step
    assert out["action_names"] == ["push left", "push right"]
    assert set(out["action_counts"]) == {"0", "1"}
    assert sum(out["action_counts"].values()) == sum(out["lengths"])
    assert [sum(c.values()) for c in out["episode_action_counts"]] == out["lengths"]
    counts = np.array([out["action_counts"]["0"], out["action_counts"]["1"]])
    assert out["action_entropy"] == pytest.approx(action_entropy(counts))
    assert 1 <= out["distinct_states"] <= sum(out["lengths"]) + 4 and out["rooms_visited"] is None
    assert out["deterministic"] is True and out["global_step"] == 2048

    step = out["global_step"]
    assert json.loads((trained / "eval" / f"eval_step{step}.json").read_text()) == out
    with (trained / "eval" / f"eval_step{step}.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["episode", "env", "return", "length", "action_0", "action_1"]
    assert [float(r["return"]) for r in rows] == out["returns"]
    assert [int(r["length"]) for r in rows] == out["lengths"]
    assert [int(r["env"]) for r in rows] == out["episode_envs"]
    for r in rows:
        assert int(r["action_0"]) + int(r["action_1"]) == int(r["length"])


def test_evaluate_a_checkpoint_folder_in_words(trained: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", str(trained / "checkpoints" / "final"), "--episodes", "2", "--stochastic"]) == 0
    text = capsys.readouterr().out
    assert "mean return" in text and "action entropy" in text and "distinct states" in text
    assert f"written to {trained / 'eval' / 'eval_step2048.json'}" in text
    result = json.loads((trained / "eval" / "eval_step2048.json").read_text())
    assert result["deterministic"] is False and result["episodes"] == 2


def test_periodic_evaluation_still_logs(trained: Path) -> None:
    with (trained / "evals.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["global_step"]) for r in rows] == [1024, 2048] and all(r["episodes"] == "2" for r in rows)


# --- video ---------------------------------------------------------------------------------------
def test_video_is_decodable_with_one_frame_per_step_and_reset(untrained: Path, tmp_path: Path) -> None:
    agent = rlstudy.load(untrained)
    out = agent.record_video(tmp_path / "clip.mp4", episodes=2, deterministic=False, seed=5)
    agent.close()
    frames_played = sum(out["lengths"]) + 2
    assert out["frames"] == frames_played and out["fps"] == 50.0  # CartPole's render_fps
    assert imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "clip.mp4"))[0] == frames_played
    video = iio.imread(tmp_path / "clip.mp4", plugin="FFMPEG")
    assert video.shape == (frames_played, 400, 600, 3)
    env = gym.make("CartPole-v1", render_mode="rgb_array")
    env.reset(seed=5)
    first = env.render()
    env.close()
    assert np.abs(video[0].astype(int) - first.astype(int)).mean() < 3  # the episode's first state
    assert np.abs(video[-1].astype(int) - first.astype(int)).mean() > 0.5  # and it moves
    assert not list(tmp_path.glob(".*partial"))


def test_video_cli_logs_returns_and_prints_the_path(untrained: Path, tmp_path: Path) -> None:
    p = rlstudy_cli(
        "video", str(untrained), "--episodes", "1", "--out", str(tmp_path / "v.mp4"), "--fps", "25"
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1] == str(tmp_path / "v.mp4")
    assert "episode 1/1: return" in p.stderr and "at 25 fps" in p.stderr
    n, secs = imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "v.mp4"))
    assert f"{n} frames" in p.stderr and secs == pytest.approx(n / 25, abs=0.05)


def test_evaluate_video_writes_videos_eval_step(untrained: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", str(untrained), "--episodes", "1", "--video"]) == 0
    path = untrained / "videos" / "eval_step0.mp4"
    assert f"frames): {path}" in capsys.readouterr().out
    assert imageio_ffmpeg.count_frames_and_secs(str(path))[0] >= 2


def test_watch_without_a_display_is_one_line_exit_2(untrained: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    p = rlstudy_cli("watch", str(untrained), env=env)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "no display" in lines[0] and "rlstudy video" in lines[0]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["evaluate", "{run}", "--episodes", "0"], "--episodes must be at least 1"),
        (["video", "{run}", "--out", "{tmp}/clip.gif"], "must end in .mp4"),
        (["video", "{run}", "--fps", "0"], "--fps must be at least 1"),
        (["plot", "{tmp}"], "no episodes.csv"),
        (["video", "{tmp}/missing"], "no such run directory"),
    ],
)
def test_bad_input_is_one_line_exit_2(
    untrained: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], needle: str
) -> None:
    argv = [a.format(run=untrained, tmp=tmp_path) for a in args]
    assert main(argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], lines


# --- plots of a real run -------------------------------------------------------------------------
def test_plots_of_a_trained_run_equal_its_logs(trained: Path, tmp_path: Path) -> None:
    assert main(["evaluate", str(trained), "--episodes", "2", "--json"]) == 0
    made = {p.path.name: p for p in plots.plot_all([trained], tmp_path)}
    for name in ("learning_curve.png", "loss_policy.png", "rewards.png", "action_distribution.png"):
        assert made[name].path.stat().st_size > 1000
    with (trained / "episodes.csv").open(newline="") as f:
        episodes = list(csv.DictReader(f))
    x, y = made["rewards.png"].series["ppo/extrinsic"]
    np.testing.assert_array_equal(x, [float(r["global_step"]) for r in episodes])
    np.testing.assert_array_equal(y, [float(r["return"]) for r in episodes])
    with (trained / "updates.csv").open(newline="") as f:
        updates = list(csv.DictReader(f))
    np.testing.assert_array_equal(
        made["loss_value.png"].series["ppo/loss_value"][1], [float(r["loss_value"]) for r in updates]
    )
    result = json.loads((trained / "eval" / "eval_step2048.json").read_text())
    shares = made["action_distribution.png"].series["ppo/actions"][1]
    total = sum(result["action_counts"].values())
    np.testing.assert_allclose(shares, [result["action_counts"][k] / total for k in ("0", "1")])


def test_python_evaluate_saves_like_the_cli(untrained: Path) -> None:
    result = rlstudy.evaluate(untrained, episodes=3, save=True)
    assert set(result) == EVAL_FIELDS and result["episodes"] == 3
    assert json.loads((untrained / "eval" / "eval_step0.json").read_text()) == result
