"""The ``rlstudy`` command line: a thin layer over the Python API.

User errors (bad config, unknown env, missing run) print one line and exit with code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from rlstudy.errors import RLStudyError


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rlstudy", description="Train, evaluate and compare RL agents.")
    sub = p.add_subparsers(dest="command", required=True)

    t = sub.add_parser("train", help="train an agent (prints the run directory last)")
    t.add_argument("algo", nargs="?", help="algorithm (see `rlstudy list`); or give it in --config")
    t.add_argument("env_id", nargs="?", help="Gymnasium env id, e.g. CartPole-v1 or ALE/SpaceInvaders-v5")
    t.add_argument("--config", help="YAML config file or preset name (e.g. thesis)")
    t.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config value, e.g. --set algo.lr=1e-3 (repeatable)",
    )
    t.add_argument("--steps", type=int, help="environment steps to train, counted over all envs")
    t.add_argument("--seed", type=int)
    t.add_argument("--num-envs", type=int)
    t.add_argument("--device", choices=["auto", "cpu", "cuda"])
    t.add_argument("--run-dir", help="where to write the run (default runs/<algo>-<env>-s<seed>-<time>)")
    t.add_argument("--overwrite", action="store_true", help="replace an existing run directory")
    t.add_argument("--quiet", action="store_true", help="no progress bar")

    e = sub.add_parser("evaluate", help="evaluate a run's newest checkpoint on raw scores")
    e.add_argument("run_dir", help="run directory or checkpoint folder")
    e.add_argument("--episodes", type=int, default=10)
    e.add_argument(
        "--stochastic", action="store_true", help="sample actions instead of the greedy/mean action"
    )
    e.add_argument("--seed", type=int, default=None)
    e.add_argument("--json", action="store_true", help="print one JSON object on standard output")

    pl = sub.add_parser("plot", help="learning-curve and loss PNGs from one or more runs")
    pl.add_argument("run_dirs", nargs="+")
    pl.add_argument("--out", help="output folder (default: the first run's plots/)")

    sub.add_parser("list", help="algorithms, intrinsic-motivation methods and presets")
    return p


def _train(args: argparse.Namespace) -> int:
    import rlstudy

    agent = rlstudy.create(
        args.algo,
        args.env_id,
        config=args.config,
        overrides=args.overrides,
        seed=args.seed,
        device=args.device,
        run_dir=args.run_dir,
        total_steps=args.steps,
        num_envs=args.num_envs,
        quiet=args.quiet,
        overwrite=args.overwrite,
    )
    try:
        agent.train()
        if agent.reached_target_at is not None:
            print(f"reached train.stop_at_return at step {agent.reached_target_at}", file=sys.stderr)
    except KeyboardInterrupt:
        path = agent.save(f"step_{agent.global_step}")
        print(f"interrupted at step {agent.global_step}; checkpoint saved in {path}", file=sys.stderr)
        print(agent.run_dir)
        return 130
    finally:
        agent.close()
    print(agent.run_dir)
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    import rlstudy

    agent = rlstudy.load(args.run_dir)
    try:
        result = agent.evaluate(args.episodes, deterministic=not args.stochastic, seed=args.seed)
    finally:
        agent.close()
    out = agent.run_dir / "eval" / f"eval_step{result['global_step']}.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"{agent.config.algo.name} on {agent.config.env.id} at step {result['global_step']}: "
            f"mean return {result['mean_return']:.2f} +- {result['std_return']:.2f} over {result['episodes']} episodes"
        )
        print(f"written to {out}")
    return 0


def _plot(args: argparse.Namespace) -> int:
    import rlstudy

    for d in args.run_dirs:
        if not (Path(d) / "episodes.csv").exists():
            raise RLStudyError(f"{d} is not a run directory with logs (no episodes.csv)")
    for path in rlstudy.plot(args.run_dirs, args.out):
        print(path)
    return 0


def _list(args: argparse.Namespace) -> int:
    from rlstudy.algos import ALGORITHMS
    from rlstudy.config.load import presets
    from rlstudy.intrinsic import INTRINSIC

    print("algorithms:")
    for name, cls in ALGORITHMS.items():
        kinds = ", ".join(s.__name__ for s in cls.action_spaces)
        print(f"  {name:10s} {'on-policy' if cls.on_policy else 'off-policy'}; actions: {kinds}")
    print("intrinsic methods:")
    for name in INTRINSIC:
        print(f"  {name}")
    print("presets:")
    for name in presets():
        print(f"  {name}")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    handlers = {"train": _train, "evaluate": _evaluate, "plot": _plot, "list": _list}
    try:
        return handlers[args.command](args)
    except RLStudyError as e:
        print(f"rlstudy: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
