from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import pytest

from rlstudy.errors import ConfigError, RLStudyError
from rlstudy.runconfig.load import build_config, parse_override, presets


def test_defaults_are_zoo_tuned_for_cartpole_ppo() -> None:
    cfg = build_config("ppo", "CartPole-v1")
    assert cfg.algo.n_steps == 32 and cfg.algo.batch_size == 256 and cfg.algo.epochs == 20
    assert cfg.algo.lr == "lin_0.001" and cfg.env.num_envs == 8


def test_unknown_key_suggests_nearest() -> None:
    with pytest.raises(ConfigError, match=r"algo\.gama.*did you mean 'gamma'"):
        build_config("ppo", "CartPole-v1", overrides=["algo.gama=0.9"])
    with pytest.raises(ConfigError, match=r"train\.total_step\b.*'total_steps'"):
        build_config("dqn", "CartPole-v1", overrides=["train.total_step=10"])
    with pytest.raises(ConfigError, match=r"unknown config key trian.*'train'"):
        build_config("ppo", "CartPole-v1", config={"trian": {"seed": 1}})
    # a key valid for another algorithm is unknown for this one
    with pytest.raises(ConfigError, match=r"algo\.epsilon"):
        build_config("ppo", "CartPole-v1", overrides=["algo.epsilon.end=0.1"])


def test_type_and_range_errors_name_the_field() -> None:
    with pytest.raises(ConfigError, match=r"algo\.gamma: .*less than or equal to 1"):
        build_config("ppo", "CartPole-v1", overrides=["algo.gamma=1.5"])
    with pytest.raises(ConfigError, match=r"env\.num_envs: .*integer"):
        build_config("ppo", "CartPole-v1", overrides=["env.num_envs=many"])
    with pytest.raises(ConfigError, match=r"algo\.lr: .*lin_3e-4"):
        build_config("ppo", "CartPole-v1", overrides=["algo.lr=fast"])
    with pytest.raises(ConfigError, match=r"algo\.epsilon\.schedule"):
        build_config("dqn", "CartPole-v1", overrides=["algo.epsilon.schedule=cosine"])


def test_yaml_then_set_merge(tmp_path: Path) -> None:
    f = tmp_path / "run.yaml"
    f.write_text(
        "algo:\n  name: ppo\n  clip: 0.3\n  gamma: 0.9\nenv:\n  id: CartPole-v1\ntrain:\n  seed: 4\n"
    )
    cfg = build_config(config=f, overrides=["algo.gamma=0.95", "algo.net.hidden=[32, 32]"])
    assert cfg.algo.name == "ppo" and cfg.env.id == "CartPole-v1"
    assert cfg.algo.clip == 0.3  # from the file, over the tuned default lin_0.2
    assert cfg.algo.gamma == 0.95  # --set wins over the file
    assert cfg.algo.net.hidden == [32, 32]
    assert cfg.train.seed == 4
    assert cfg.algo.n_steps == 32  # tuned default kept where nothing overrides it
    # explicit flags win over the file
    assert build_config(config=f, seed=9).train.seed == 9


def test_missing_file_and_bad_yaml(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="config file not found: .*nope.yaml"):
        build_config("ppo", "CartPole-v1", config=tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("algo: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        build_config("ppo", "CartPole-v1", config=bad)


def test_set_syntax() -> None:
    assert parse_override("a.b=1e-3") == {"a": {"b": "1e-3"}}
    assert parse_override("x=true") == {"x": True}
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        parse_override("algo.lr")


def test_unknown_algorithm_and_env() -> None:
    with pytest.raises(ConfigError, match="unknown algorithm 'ppp'.*'ppo'"):
        build_config("ppp", "CartPole-v1")
    with pytest.raises(RLStudyError, match="unknown environment id 'CartPol-v1'.*'CartPole-v1'"):
        build_config("ppo", "CartPol-v1")


def test_thesis_preset_values() -> None:
    assert "thesis" in presets()
    dqn = build_config("dqn", "ALE/SpaceInvaders-v5", config="thesis")
    assert dqn.algo.tau == 0.001 and dqn.algo.buffer_size == 1000 and dqn.algo.batch_size == 32
    assert dqn.algo.epsilon.schedule == "exponential" and dqn.algo.epsilon.end == 0.1
    assert dqn.algo.epsilon.decay == 0.995 and dqn.env.max_episode_steps == 1000
    assert dqn.algo.lr == 1e-3 and dqn.algo.adam_eps == 1e-3 and dqn.algo.max_grad_norm == 0.5
    assert dqn.algo.net.cnn == "thesis"
    ppo = build_config("ppo", "ALE/SpaceInvaders-v5", config="thesis")
    assert ppo.algo.clip == 0.1 and ppo.algo.n_steps == 10 and ppo.env.num_envs == 4
    assert ppo.algo.n_steps * ppo.env.num_envs // ppo.algo.batch_size == 4  # 4 minibatches
    assert ppo.algo.ent_coef == 0.01 and ppo.algo.vf_coef == 0.5 and ppo.algo.gamma == 0.99


def test_resolved_config_roundtrips_through_yaml(tmp_path: Path) -> None:
    from rlstudy.runconfig.load import dump_config, load_run_config

    cfg = build_config("dqn", "CartPole-v1", overrides=["algo.double=true"])
    f = tmp_path / "config.yaml"
    f.write_text(dump_config(cfg))
    again = load_run_config(f)
    assert again == cfg
    assert again.algo.double is True and again.algo.target_update_interval == 10


def test_partial_net_override_keeps_the_algorithms_own_net_defaults() -> None:
    cfg = build_config("dqn", "Acrobot-v1", overrides=["algo.net.hidden=[128]"])
    assert cfg.algo.net.hidden == [128]
    assert cfg.algo.net.activation == "relu" and cfg.algo.net.ortho_init is False  # DQN's, not NetConfig's


def test_walkers_preset_values() -> None:
    assert "walkers" in presets()
    sac = build_config("sac", "Ant-v5", config="walkers")
    assert sac.algo.net.hidden == [256, 256] and sac.algo.net.activation == "relu"
    assert (sac.algo.train_freq, sac.algo.gradient_steps, sac.algo.learning_starts) == (64, 64, 4096)
    assert sac.algo.batch_size == 128 and sac.algo.alpha == 0.5 and sac.algo.lr == 5e-4
    assert sac.algo.gamma == 0.99 and sac.algo.tau == 0.005
    ddpg = build_config("ddpg", "Pendulum-v1", config="walkers")
    assert ddpg.algo.batch_size == 128 and ddpg.algo.lr == 1e-3 and ddpg.algo.tau == 0.005
    assert ddpg.algo.noise == "gaussian" and ddpg.algo.noise_std == 0.1 and ddpg.algo.train_freq == 64
    assert ddpg.algo.net.hidden == [256, 256]  # the preset's net wins over the Pendulum default 400-300
    assert build_config("reinforce", "CartPole-v1", config="walkers").algo.lr == 3e-4
    a2c = build_config("a2c", "CartPole-v1", config="walkers")
    assert a2c.algo.lr == 3e-4 and a2c.algo.gamma == 0.99 and a2c.algo.net.activation == "relu"


def _leaves(d: dict, prefix: str = "") -> list[tuple[str, object]]:
    out: list[tuple[str, object]] = []
    for k, v in d.items():
        if isinstance(v, dict) and k not in ("kwargs",):
            out += _leaves(v, f"{prefix}{k}.")
        else:
            out.append((f"{prefix}{k}", v))
    return out


FAMILY_ENV = {
    ("classic", True): "CartPole-v1",
    ("classic", False): "Pendulum-v1",
    ("atari", True): "ALE/Pong-v5",
    ("mujoco", False): "HalfCheetah-v5",
    ("minatar", True): "MinAtar/Breakout-v0",
    ("minigrid", True): "MiniGrid-DoorKey-5x5-v0",
}


def test_every_builtin_default_passes_the_strict_schema_and_takes_effect() -> None:
    """A misspelt key in envs/families.py fails here, in CI, not on a user's first run: every
    (algo, family) and (algo, env) entry is built through the strict schema and each of its values
    is found in the resolved config; so is each value of a ``by_intrinsic`` section, with its method."""
    from rlstudy.algos import ALGORITHMS
    from rlstudy.envs.families import ENV_DEFAULTS, FAMILY_DEFAULTS

    cases = []
    for (algo, family), layer in FAMILY_DEFAULTS.items():
        discrete = gym.spaces.Discrete in ALGORITHMS[algo].action_spaces
        env = FAMILY_ENV.get((family, discrete)) or FAMILY_ENV[(family, not discrete)]
        cases.append((algo, env, layer))
    cases += [(algo, env, layer) for (algo, env), layer in ENV_DEFAULTS.items()]
    assert len(cases) == len(FAMILY_DEFAULTS) + len(ENV_DEFAULTS)
    for (algo, env, layer), method in [
        *((c, None) for c in cases),
        # a default's by_intrinsic section, for each method it names, resolved with that method
        *(((a, e, sec), m) for a, e, lay in cases for m, sec in (lay.get("by_intrinsic") or {}).items()),
    ]:
        cfg = build_config(algo, env, None, None, quiet=True, intrinsic=method).model_dump(mode="json")
        for key, value in _leaves({k: v for k, v in layer.items() if k != "by_intrinsic"}):
            node: object = cfg
            for part in key.split("."):
                assert isinstance(node, dict) and part in node, f"{algo}/{env}: {key} is not a config key"
                node = node[part]
            if (algo, env) in ENV_DEFAULTS and layer is not ENV_DEFAULTS[(algo, env)]:
                continue  # a family value the env's own entry overrides
            assert node == value, f"{algo}/{env}: {key} resolved to {node!r}, the default says {value!r}"


def test_montezuma_extrinsic_gamma_for_the_actor_critics() -> None:
    """PPO and A2C on Montezuma's Revenge discount extrinsic rewards by 0.999 (the RND paper's) on
    both ids; elsewhere on Atari, and for DQN there, their family's 0.99 stays."""
    for algo in ("ppo", "a2c"):
        for game in ("ALE/MontezumaRevenge-v5", "MontezumaRevengeNoFrameskip-v4"):
            assert build_config(algo, game).algo.gamma == 0.999
        assert build_config(algo, "ALE/SpaceInvaders-v5").algo.gamma == 0.99
    assert build_config("dqn", "ALE/MontezumaRevenge-v5").algo.gamma == 0.99


def test_by_family_applies_to_its_family_only() -> None:
    """A file's ``by_family.<family>`` section folds in for envs of that family and no other; by_algo
    may carry one too."""
    wrappers = ["minigrid.wrappers.FullyObsWrapper", "minigrid.wrappers.ImgObsWrapper"]
    data = {
        "algo": {"ent_coef": 0.001},
        "by_family": {"minigrid": {"env": {"wrappers": wrappers}, "algo": {"ent_coef": 0.01}}},
        "by_algo": {"ppo": {"by_family": {"classic": {"algo": {"gae_lambda": 0.9}}}}},
    }
    grid = build_config("ppo", "minigrid:MiniGrid-DoorKey-5x5-v0", config=data)
    assert grid.env.wrappers == wrappers and grid.algo.ent_coef == 0.01
    assert grid.algo.gae_lambda == build_config("ppo", "minigrid:MiniGrid-DoorKey-5x5-v0").algo.gae_lambda
    pole = build_config("ppo", "CartPole-v1", config=data)
    assert pole.env.wrappers == [] and pole.algo.ent_coef == 0.001 and pole.algo.gae_lambda == 0.9


def test_by_family_errors_name_the_fix() -> None:
    with pytest.raises(ConfigError, match=r"unknown env family by_family\.minigird.*did you mean 'minigrid'"):
        build_config("ppo", "CartPole-v1", config={"by_family": {"minigird": {"algo": {"ent_coef": 0.01}}}})
    with pytest.raises(ConfigError, match=r"by_family\.minatar\.env\.imports.*top of the file"):
        build_config(
            "ppo", "CartPole-v1", config={"by_family": {"minatar": {"env": {"imports": ["minatar"]}}}}
        )
    with pytest.raises(ConfigError, match=r"by_family\.classic must be a config section"):
        build_config("ppo", "CartPole-v1", config={"by_family": {"classic": 3}})
