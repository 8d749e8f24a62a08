"""The toy envs: Gymnasium's own checker, DeepSea's dynamics and reward by hand, the grid's moves, the
controllability toy's two parts, and state capture."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from rlstudy.envs.toy import DEEP_SEA_SIZES, ControllabilityEnv, DeepSeaEnv, GridEnv, register_toy_envs

TOY_IDS = ["rlstudy/DeepSea-v0", *[f"rlstudy/DeepSea{n}-v0" for n in DEEP_SEA_SIZES], "rlstudy/Grid-v0"]
TOY_IDS += ["rlstudy/Controllability-v0", "rlstudy/Counter-v0"]


@pytest.mark.parametrize("env_id", TOY_IDS)
def test_gymnasium_check_env(env_id: str) -> None:
    register_toy_envs()
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_deep_sea_sizes_registered() -> None:
    register_toy_envs()
    assert gym.make("rlstudy/DeepSea-v0").unwrapped.size == 10  # type: ignore[attr-defined]
    assert gym.make("rlstudy/DeepSea-v0", size=7).unwrapped.size == 7  # type: ignore[attr-defined]
    for n in DEEP_SEA_SIZES:
        env = gym.make(f"rlstudy/DeepSea{n}-v0")
        assert env.observation_space.shape == (n, n)
        assert env.unwrapped.size == n  # type: ignore[attr-defined]


def _run(env: DeepSeaEnv, go_right: bool) -> tuple[float, int, list[tuple[int, int]]]:
    total, steps, cells = 0.0, 0, []
    terminated = truncated = False
    while not (terminated or truncated):
        right = int(env.action_right[env.row, env.column])
        _, r, terminated, truncated, _ = env.step(right if go_right else 1 - right)
        total += float(r)
        steps += 1
        cells.append((env.row, env.column))
    assert terminated and not truncated
    return total, steps, cells


@pytest.mark.parametrize("size", [1, 4, 10])
def test_deep_sea_reward_only_at_the_far_corner(size: int) -> None:
    env = DeepSeaEnv(size)
    obs, _ = env.reset(seed=3)
    assert obs[0, 0] == 1.0 and obs.sum() == 1.0
    total, steps, cells = _run(env, go_right=True)
    assert steps == size
    assert cells[-1] == (size, size - 1)
    assert total == pytest.approx(0.99)  # N right moves at 0.01 / N each, then +1
    env.reset()
    total, steps, _ = _run(env, go_right=False)
    assert steps == size and total == 0.0 and env.column == 0


def test_deep_sea_one_wrong_step_misses_the_reward() -> None:
    size = 6
    env = DeepSeaEnv(size)
    env.reset(seed=0)
    total, done = 0.0, False
    for t in range(size):
        right = int(env.action_right[env.row, env.column])
        _, r, done, _, _ = env.step(right if t != 2 else 1 - right)
        total += float(r)
    assert done
    assert total == pytest.approx(-0.01 * (size - 1) / size)


def test_deep_sea_obs_is_one_hot_position_and_empty_at_the_end() -> None:
    env = DeepSeaEnv(5)
    obs, _ = env.reset(seed=1)
    for _ in range(4):
        obs, *_ = env.step(0)
        assert obs.sum() == 1.0 and obs[env.row, env.column] == 1.0
    obs, _, terminated, _, _ = env.step(0)
    assert terminated and obs.sum() == 0.0


def test_deep_sea_action_mapping_follows_the_seed() -> None:
    a, b, c = DeepSeaEnv(20), DeepSeaEnv(20), DeepSeaEnv(20)
    a.reset(seed=5)
    b.reset(seed=5)
    c.reset(seed=6)
    assert (a.action_right == b.action_right).all()
    assert (a.action_right != c.action_right).any()
    assert 0.3 < a.action_right.mean() < 0.7  # both actions mean "right" somewhere
    mapping = a.action_right.copy()
    a.reset()  # no new seed: same mapping for the next episode
    assert (a.action_right == mapping).all()


def test_deep_sea_mapping_seed_shares_one_problem_across_env_seeds() -> None:
    """With ``mapping_seed`` every env of a vector env gets the same mapping whatever its own seed."""
    envs = gym.vector.SyncVectorEnv([lambda: DeepSeaEnv(12, mapping_seed=3) for _ in range(3)])
    envs.reset(seed=100)  # sub-env seeds 100, 101, 102
    maps = [e.unwrapped.action_right for e in envs.envs]
    assert all((m == maps[0]).all() for m in maps)
    other = DeepSeaEnv(12, mapping_seed=4)
    other.reset(seed=100)
    assert (other.action_right != maps[0]).any()
    single = DeepSeaEnv(12, mapping_seed=3)
    single.reset(seed=7)
    single.reset(seed=8)  # a new env seed keeps the mapping
    assert (single.action_right == maps[0]).all()
    check_env(DeepSeaEnv(12, mapping_seed=3), skip_render_check=True)
    envs.close()


def test_run_env_kwargs_give_deep_sea_the_run_seed_as_its_mapping_seed() -> None:
    """An explicit mapping_seed (null included) wins; envs without one keep their kwargs."""
    from rlstudy.envs.toy import run_env_kwargs

    assert run_env_kwargs("rlstudy/DeepSea-v0", {}, 5) == {"mapping_seed": 5}
    assert run_env_kwargs("rlstudy/DeepSea20-v0", {"size": 9}, 2) == {"size": 9, "mapping_seed": 2}
    assert run_env_kwargs("rlstudy/DeepSea-v0", {"mapping_seed": 3}, 5) == {"mapping_seed": 3}
    assert run_env_kwargs("rlstudy/DeepSea-v0", {"mapping_seed": None}, 5) == {"mapping_seed": None}
    for env_id in ("rlstudy/Grid-v0", "rlstudy/Counter-v0", "CartPole-v1"):
        assert run_env_kwargs(env_id, {}, 5) == {}


def _mappings(envs: gym.vector.VectorEnv) -> list[np.ndarray]:
    return [e.unwrapped.action_right.copy() for e in envs.envs]  # type: ignore[attr-defined]


def test_a_run_faces_one_deep_sea_mapping_drawn_from_its_seed(tmp_path, quiet_overrides) -> None:
    """Issue 23 (7): the 4 training envs of a run (env seeds s .. s + 3) share one action mapping, the
    run's evaluation envs (seeded apart) face the same one, another run seed draws another, and an
    explicit env.kwargs.mapping_seed still wins."""
    import rlstudy

    def run(seed: int, *extra: str) -> tuple[list[np.ndarray], list[np.ndarray]]:
        agent = rlstudy.create(
            "a2c",
            "rlstudy/DeepSea-v0",
            seed=seed,
            num_envs=4,
            total_steps=40,
            run_dir=tmp_path / f"s{seed}{len(extra)}",
            quiet=True,
            overrides=[*quiet_overrides, "env.kwargs.size=8", *extra],
        )
        try:
            agent.train()
            agent.evaluate(episodes=2)
            return _mappings(agent.envs), _mappings(agent._eval_envs)  # type: ignore[arg-type]
        finally:
            agent.close()

    train0, eval0 = run(0)
    train1, eval1 = run(1)
    for train, evaluation in ((train0, eval0), (train1, eval1)):
        assert len(train) == 4 and len(evaluation) == 2
        assert all((m == train[0]).all() for m in train + evaluation)
    assert (train0[0] != train1[0]).any()
    explicit, _ = run(1, "env.kwargs.mapping_seed=0")
    assert all((m == train0[0]).all() for m in explicit)


def test_deep_sea_state_round_trip() -> None:
    env = DeepSeaEnv(8)
    env.reset(seed=2)
    env.step(1)
    env.step(0)
    state = env.get_state()
    other = DeepSeaEnv(8)
    other.reset(seed=99)
    other.set_state(state)
    assert (other._obs() == env._obs()).all() and (other.action_right == env.action_right).all()
    for a in [1, 1, 0]:
        assert (env.step(a)[0] == other.step(a)[0]).all()


def test_grid_moves_and_walls() -> None:
    env = GridEnv(5, max_steps=3)
    env.reset(seed=0)
    env.set_state({"pos": [0, 0], "t": 0})
    reached = set()
    for a in range(5):
        env.set_state({"pos": [0, 0], "t": 0})
        obs, r, term, trunc, _ = env.step(a)
        assert r == 0.0 and not term and not trunc
        reached.add(int(np.argmax(obs)))
    assert reached == {0, 1, 5}  # a corner reaches 3 cells: itself, right, down
    reached = set()
    for a in range(5):
        env.set_state({"pos": [2, 2], "t": 0})
        reached.add(int(np.argmax(env.step(a)[0])))
    assert reached == {12, 7, 17, 11, 13}  # stay, up, down, left, right from the centre
    env.set_state({"pos": [2, 2], "t": 0})
    truncs = [env.step(0)[3] for _ in range(3)]
    assert truncs == [False, False, True]


def test_controllability_parts() -> None:
    env = ControllabilityEnv(n_actions=3, n_noise=5)
    env.reset(seed=0)
    noise = []
    for t in range(300):
        obs, *_ = env.step(t % 3)
        assert obs[:3].argmax() == t % 3 and obs[:3].sum() == 1.0 and obs[3:].sum() == 1.0
        noise.append(int(obs[3:].argmax()))
    counts = np.bincount(noise, minlength=5)
    assert counts.min() > 30  # the noise part ignores the action and covers all its symbols
    state = env.get_state()
    other = ControllabilityEnv(3, 5)
    other.reset(seed=1)
    other.set_state(state)
    assert (other._obs() == env._obs()).all()
