"""Dict and image observations as the ecosystem gives them: MiniGrid's Dict (a 7x7x3 image, a
direction, a mission sentence), MinAtar's boolean 10x10xC grids, and ``env.wrappers``; packed into one
Box whose parts the encoders read by kind, with intrinsic motivation, replay and exact resume on them."""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch

import rlstudy
from rlstudy.cli import main
from rlstudy.config.schema import NetConfig
from rlstudy.data.replay import ReplayBuffer
from rlstudy.envs.families import env_family
from rlstudy.envs.spaces import ImageObservation, PackedBox, PackedObservation, adapt_observations
from rlstudy.io.logging import read_csv
from rlstudy.nets.cnn import GridCNN, NatureCNN
from rlstudy.nets.heads import PackedEncoder, is_pixel_frames, make_encoder
from rlstudy.runconfig import build_config

QUIET = ["log.tensorboard=false", "train.eval_every=null"]
DICT = "env.wrappers=[]"  # the MiniGrid family default flattens the Dict (FlatObsWrapper): keep it
MINATAR = "MinAtar/Breakout-v1"
MINATAR_IMPORT = "env.imports=[minatar.gym:register_envs]"
DOORKEY = "minigrid:MiniGrid-DoorKey-5x5-v0"
EMPTY = "minigrid:MiniGrid-Empty-5x5-v0"  # 100 steps at most an episode

pytest.importorskip("minigrid")
pytest.importorskip("minatar")

MODULE = textwrap.dedent(
    """
    import gymnasium as gym
    import numpy as np
    from gymnasium import spaces


    class GridDictEnv(gym.Env):
        '''A bool channel-last image, a Discrete, a Box and a text part; the image shows the step count.'''

        action_space = spaces.Discrete(2)
        observation_space = spaces.Dict(
            grid=spaces.Box(0, 1, (6, 6, 2), bool),
            inner=spaces.Dict(turn=spaces.Discrete(3), pos=spaces.Box(-1.0, 1.0, (2,), np.float32)),
            mission=spaces.Text(20),
        )

        def __init__(self, render_mode=None):
            self.render_mode = render_mode
            self.t = 0

        def _obs(self):
            grid = np.zeros((6, 6, 2), bool)
            grid[self.t % 6, 0, 0] = True
            grid[0, self.t % 6, 1] = True
            pos = np.array([self.t / 10.0, -self.t / 10.0], np.float32)
            return {"grid": grid, "inner": {"turn": self.t % 3, "pos": pos}, "mission": "getthere"}

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self.t = 0
            return self._obs(), {}

        def step(self, action):
            self.t += 1
            return self._obs(), float(action), self.t >= 5, False, {}


    if "GridDict-v0" not in gym.registry:
        gym.register("GridDict-v0", entry_point=GridDictEnv)
    """
)


@pytest.fixture
def grid_dict(env_module: Any) -> str:
    env_module("griddict_envs", MODULE)
    return "griddict_envs:GridDict-v0"


def test_bool_channel_last_images_become_channel_first_uint8() -> None:
    raw = gym.spaces.Box(0, 1, (10, 10, 4), bool)
    env = gym.make("CartPole-v1")
    env.observation_space = raw  # only the space matters to the wrapper's maths
    wrapped = ImageObservation(env)
    assert wrapped.observation_space == gym.spaces.Box(0, 255, (4, 10, 10), np.uint8)
    x = np.zeros((10, 10, 4), bool)
    x[2, 7, 3] = True
    out = wrapped.observation(x)
    assert out.dtype == np.uint8 and out.shape == (4, 10, 10)
    assert out[3, 2, 7] == 255 and out.sum() == 255
    # channel-first already (first axis strictly the smallest): left as it is
    stacked = gym.make("CartPole-v1")
    stacked.observation_space = gym.spaces.Box(0, 255, (4, 84, 84), np.uint8)
    assert adapt_observations(stacked, "x") is stacked
    # a tie (10x10x10, as MinAtar's Seaquest) is Gymnasium's channel-last
    cube = gym.make("CartPole-v1")
    cube.observation_space = gym.spaces.Box(0, 255, (10, 10, 10), np.uint8)
    assert isinstance(adapt_observations(cube, "x"), ImageObservation)


def test_a_dict_is_packed_by_part_and_its_text_dropped(grid_dict: str) -> None:
    env = adapt_observations(gym.make(grid_dict), grid_dict)
    assert isinstance(env, PackedObservation)
    space = env.observation_space
    assert isinstance(space, PackedBox)
    assert [(p.key, p.kind, p.shape) for p in space.parts] == [
        ("grid", "image", (2, 6, 6)),
        ("inner.turn", "vector", (3,)),
        ("inner.pos", "vector", (2,)),
    ]
    assert space.shape == (72 + 3 + 2,)
    env.reset(seed=0)
    obs, *_ = env.step(1)
    obs, *_ = env.step(1)  # t = 2
    grid = obs[:72].reshape(2, 6, 6)
    assert grid[0, 2, 0] == 255 and grid[1, 0, 2] == 255 and grid.sum() == 2 * 255
    assert obs[72:75].tolist() == [0.0, 0.0, 1.0]  # turn 2, one-hot
    assert obs[75:].tolist() == pytest.approx([0.2, -0.2])
    assert space.image_mask().sum() == 72


def test_encoders_follow_the_kind_of_each_part(grid_dict: str) -> None:
    torch.manual_seed(0)
    env = adapt_observations(gym.make(grid_dict), grid_dict)
    space = env.observation_space
    enc = make_encoder(space, NetConfig())
    assert isinstance(enc, PackedEncoder) and isinstance(enc.images[0], GridCNN)
    assert enc.out_dim == 128 + 3 + 2
    x = torch.zeros(1, space.shape[0])
    x[0, 72:] = torch.tensor([0.0, 1.0, 0.0, 0.5, -0.5])
    base = enc(x)
    assert base[0, -5:].tolist() == [0.0, 1.0, 0.0, 0.5, -0.5]  # vector parts pass as they are
    y = x.clone()
    y[0, 10] = 255.0  # one image element: only the CNN's features move
    moved = enc(y)
    assert not torch.equal(moved[0, :128], base[0, :128]) and torch.equal(moved[0, 128:], base[0, 128:])
    # sizes: the Atari CNNs from 36 pixels a side, the grid CNN below
    assert isinstance(make_encoder(gym.spaces.Box(0, 255, (4, 84, 84), np.uint8), NetConfig()), NatureCNN)
    assert isinstance(make_encoder(gym.spaces.Box(0, 255, (4, 10, 10), np.uint8), NetConfig()), GridCNN)
    assert is_pixel_frames(gym.spaces.Box(0, 255, (4, 84, 84), np.uint8))
    assert not is_pixel_frames(gym.spaces.Box(0, 255, (4, 10, 10), np.uint8))


def test_cli_trains_minigrid_by_module_prefix_and_minatar_by_env_imports(tmp_path: Path) -> None:
    assert (
        main(["train", "ppo", DOORKEY, "--steps", "512", "--run-dir", str(tmp_path / "mg"), "--quiet"]) == 0
    )
    assert main(["evaluate", str(tmp_path / "mg"), "--episodes", "1"]) == 0  # loads the run back
    code = main(
        [
            "train", "dqn", "MinAtar/SpaceInvaders-v1", "--steps", "300", "--set", MINATAR_IMPORT,
            "--set", "algo.learning_starts=100", "--run-dir", str(tmp_path / "ma"), "--quiet",
        ]
    )  # fmt: skip
    assert code == 0 and read_csv(tmp_path / "ma" / "episodes.csv")


def test_minatar_grids_use_the_grid_cnn_and_a_plain_replay(tmp_path: Path) -> None:
    agent = rlstudy.create(
        "dqn", MINATAR, run_dir=tmp_path / "run", quiet=True, overrides=[*QUIET, MINATAR_IMPORT]
    )
    assert agent.envs.single_observation_space == gym.spaces.Box(0, 255, (4, 10, 10), np.uint8)
    assert isinstance(agent.algo.q.encoder, GridCNN)
    agent.train(400)
    trainer = agent._trainer
    assert trainer is not None and type(trainer.replay) is ReplayBuffer
    agent.close()


@pytest.mark.parametrize(
    ("algo", "env", "method", "extra"),
    [
        ("ppo", EMPTY, "rnd", ["algo.n_steps=32", "env.num_envs=2", DICT]),
        ("ppo", EMPTY, "curiosity", ["algo.n_steps=32", "env.num_envs=2", DICT]),
        ("dqn", EMPTY, "empowerment", ["algo.learning_starts=64", DICT]),
        ("ppo", EMPTY, "rnd", ["algo.n_steps=32", "env.num_envs=2"]),  # the family default's flat view
        ("dqn", MINATAR, "rnd", ["algo.learning_starts=64", MINATAR_IMPORT]),
        ("a2c", MINATAR, "curiosity", [MINATAR_IMPORT]),
    ],
)
def test_intrinsic_motivation_on_packed_and_grid_observations(
    algo: str, env: str, method: str, extra: list[str], tmp_path: Path
) -> None:
    agent = rlstudy.create(
        algo, env, run_dir=tmp_path / "run", quiet=True, intrinsic=method, overrides=[*QUIET, *extra]
    )
    agent.train(320)
    agent.close()
    episodes = read_csv(tmp_path / "run" / "episodes.csv")
    assert episodes and all(np.isfinite(float(e["intrinsic_return"])) for e in episodes)
    assert any(float(e["intrinsic_return"]) != 0.0 for e in episodes)


def test_normalised_observations_leave_image_parts_to_the_network(tmp_path: Path) -> None:
    agent = rlstudy.create(
        "ppo",
        DOORKEY,
        run_dir=tmp_path / "run",
        quiet=True,
        overrides=[*QUIET, DICT, "env.normalize_obs=true"],
    )
    agent.train(256)
    norm = agent.obs_norm
    assert norm is not None and norm.mask is not None
    obs = torch.as_tensor(agent.envs.reset(seed=3)[0])
    z = norm(obs, update=False)
    image = ~norm.mask
    assert torch.equal(z[:, image], obs[:, image].float())  # pixels as they are
    assert not torch.equal(z[:, norm.mask], obs[:, norm.mask].float())  # the direction normalised
    agent.close()
    grids = rlstudy.create(
        "a2c",
        MINATAR,
        run_dir=tmp_path / "grid",
        quiet=True,
        overrides=[*QUIET, MINATAR_IMPORT, "env.normalize_obs=true"],
    )
    assert grids.obs_norm is None  # pure images: nothing to normalise
    grids.close()


@pytest.mark.parametrize(
    ("algo", "env", "extra"),
    [
        ("ppo", DOORKEY, ["env.num_envs=2", "algo.n_steps=64", DICT]),
        ("ppo", DOORKEY, ["env.num_envs=2", "algo.n_steps=64"]),  # the family's FlatObsWrapper
        ("dqn", MINATAR, [MINATAR_IMPORT, "algo.learning_starts=100", "algo.buffer_size=2000"]),
    ],
)
def test_packed_and_grid_runs_resume_bit_for_bit(
    algo: str, env: str, extra: list[str], tmp_path: Path
) -> None:
    kw: dict[str, Any] = {"seed": 2, "quiet": True, "total_steps": 900, "overrides": [*QUIET, *extra]}
    whole = rlstudy.create(algo, env, run_dir=tmp_path / "whole", **kw)
    whole.train()
    whole.close()
    cut = rlstudy.create(algo, env, run_dir=tmp_path / "cut", **kw)
    cut.train(430)
    cut.close()
    resumed = rlstudy.load(tmp_path / "cut", quiet=True)
    resumed.train(until=900)
    resumed.close()

    def params(run: str) -> list[torch.Tensor]:
        agent = rlstudy.load(tmp_path / run, quiet=True)
        out = [p.detach().clone() for m in agent.algo.modules().values() for p in m.parameters()]
        agent.close()
        return out

    def rows(run: str) -> list[tuple[str, ...]]:
        return [
            (r["global_step"], r["return"], r["length"]) for r in read_csv(tmp_path / run / "episodes.csv")
        ]

    assert len(rows("whole")) > 3 and rows("whole") == rows("cut")
    assert all(torch.equal(a, b) for a, b in zip(params("whole"), params("cut"), strict=True))


def test_env_wrappers_apply_in_order_with_their_kwargs(tmp_path: Path) -> None:
    agent = rlstudy.create(
        "ppo",
        DOORKEY,
        run_dir=tmp_path / "run",
        quiet=True,
        overrides=[
            *QUIET,
            "env.wrappers=[minigrid.wrappers.ImgObsWrapper, {gymnasium.wrappers.TimeLimit: {max_episode_steps: 7}}]",
        ],
    )
    assert agent.envs.single_observation_space == gym.spaces.Box(0, 255, (3, 7, 7), np.uint8)
    agent.train(128)
    agent.close()
    lengths = [int(r["length"]) for r in read_csv(tmp_path / "run" / "episodes.csv")]
    assert lengths and max(lengths) <= 7


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ("env.wrappers=[nosuchmodule_xyz.Wrap]", "env.wrappers: cannot import 'nosuchmodule_xyz'"),
        ("env.wrappers=[minigrid.wrappers.ImgObsWraper]", "did you mean 'ImgObsWrapper'"),
        ("env.wrappers=[NoDots]", "env.wrappers: bad entry 'NoDots'"),
        (
            "env.wrappers=[{gymnasium.wrappers.TimeLimit: {steps: 3}}]",
            "gymnasium.wrappers.TimeLimit(steps=3) failed",
        ),
    ],
)
def test_bad_wrappers_get_one_line(
    entry: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "run"
    code = main(["train", "ppo", DOORKEY, "--steps", "64", "--set", entry, "--run-dir", str(run), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "Traceback" not in err and len(err.splitlines()) == 1, err
    assert message in err, err


def test_minatar_and_minigrid_families_and_ids_without_imports(tmp_path: Path) -> None:
    assert env_family("MinAtar/Breakout-v0") == "minatar" and env_family(DOORKEY) == "minigrid"
    assert env_family("MiniGrid-KeyCorridorS3R1-v0") == "minigrid"
    dqn = build_config("dqn", "MinAtar/Seaquest-v0")  # registered by rlstudy itself, no env.imports
    assert (dqn.algo.optimizer, dqn.algo.lr, dqn.algo.train_freq, dqn.algo.learning_starts) == (
        "rmsprop",
        2.5e-4,
        1,
        5_000,
    )
    assert dqn.algo.epsilon.end == 0.1 and dqn.train.total_steps == 5_000_000
    ppo = build_config("ppo", "MiniGrid-DoorKey-5x5-v0")
    assert ppo.env.wrappers == ["minigrid.wrappers.FlatObsWrapper"] and ppo.env.normalize_obs
    assert (ppo.env.num_envs, ppo.algo.n_steps, ppo.algo.batch_size, ppo.train.total_steps) == (
        8,
        128,
        64,
        100_000,
    )
    agent = rlstudy.create(
        "ppo", "MiniGrid-DoorKey-5x5-v0", run_dir=tmp_path / "run", quiet=True, overrides=QUIET
    )
    assert agent.envs.single_observation_space.shape == (2835,)  # the zoo's flat view
    agent.close()
    code = main(
        ["train", "dqn", "MinAtar/Freeway-v1", "--steps", "200", "--run-dir", str(tmp_path / "fw"), "--quiet"]
    )
    assert code == 0
