"""The ``rlstudy`` command line: a thin layer over the Python API.

User errors (bad config, unknown env, missing run) print one line and exit with code 2.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import warnings
from pathlib import Path
from typing import Any

import rlstudy
from rlstudy.algos import ALGORITHMS
from rlstudy.analysis.evaluate import eval_paths, eval_seed
from rlstudy.analysis.video import require_display, watch
from rlstudy.errors import RLStudyError
from rlstudy.intrinsic import INTRINSIC
from rlstudy.runconfig.load import presets
from rlstudy.study.runner import status_table
from rlstudy.tuning.search import status_table as tune_status_table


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
    t.add_argument(
        "--episodes", type=int, help="episodes to train (with --steps, whichever budget is reached first)"
    )
    t.add_argument("--seed", type=int)
    t.add_argument("--num-envs", type=int)
    t.add_argument("--device", choices=["auto", "cpu", "cuda"])
    t.add_argument("--run-dir", help="where to write the run (default runs/<algo>-<env>-s<seed>-<time>)")
    t.add_argument("--overwrite", action="store_true", help="replace an existing run directory")
    t.add_argument("--resume", action="store_true", help="continue the run in --run-dir if there is one")
    t.add_argument("--checkpoint-every", type=int, metavar="STEPS", help="autosave every STEPS env steps")
    t.add_argument("--keep-checkpoints", type=int, metavar="K", help="periodic checkpoints kept (default 3)")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.add_argument(
        "--im",
        metavar="NAME",
        help="intrinsic-motivation method (curiosity, empowerment, rnd; see `rlstudy list`)",
    )

    r = sub.add_parser("resume", help="continue a run from its newest complete checkpoint")
    r.add_argument("run_dir")
    r.add_argument(
        "--until",
        type=int,
        metavar="TOTAL_STEPS",
        help="train to this total instead of the planned one (a larger total improves the agent)",
    )
    r.add_argument(
        "--until-episodes",
        type=int,
        metavar="TOTAL_EPISODES",
        help="train until this many episodes in total (as the thesis improves a 20-episode agent to 100)",
    )
    r.add_argument("--quiet", action="store_true", help="no progress bar")

    e = sub.add_parser("evaluate", help="evaluate a run's newest checkpoint on raw scores")
    e.add_argument("run_dir", help="run directory or checkpoint folder")
    e.add_argument("--episodes", type=int, default=10)
    _action_choice(e)
    e.add_argument("--seed", type=int, default=None)
    e.add_argument("--json", action="store_true", help="print one JSON object on standard output")
    e.add_argument(
        "--video",
        action="store_true",
        help="also record one episode (seeded as evaluation env 0) to RUN_DIR/videos/eval_step<N>.mp4",
    )

    v = sub.add_parser("video", help="record episodes of a run's newest checkpoint as an MP4")
    v.add_argument("run_dir", help="run directory or checkpoint folder")
    v.add_argument("--episodes", type=int, default=1)
    v.add_argument("--out", help="the .mp4 file (default RUN_DIR/videos/step<N>.mp4)")
    v.add_argument("--fps", type=float, help="frames per second (default: real time)")
    _action_choice(v)
    v.add_argument("--seed", type=int, default=None)

    w = sub.add_parser("watch", help="play a run's newest checkpoint in a live window")
    w.add_argument("run_dir", help="run directory or checkpoint folder")
    w.add_argument("--episodes", type=int, default=1)
    _action_choice(w)
    w.add_argument("--seed", type=int, default=None)

    pl = sub.add_parser("plot", help="learning-curve, loss, reward and action PNGs from one or more runs")
    pl.add_argument("run_dirs", nargs="+")
    pl.add_argument("--out", help="output folder (default: the first run's plots/)")
    pl.add_argument("--window", type=int, default=20, help="moving-average window in episodes (default 20)")

    sub.add_parser("list", help="algorithms, intrinsic-motivation methods and presets")
    _study_parsers(sub)
    return p


def _study_parsers(sub: Any) -> None:
    s = sub.add_parser(
        "study", help="train every cell of a study file (skips finished cells, resumes the rest)"
    )
    s.add_argument("file", help="study YAML file (see studies/)")
    s.add_argument("--out", help="study folder (default studies/<name>)")
    s.add_argument("--backend", choices=["local", "ray"], default="local")
    s.add_argument(
        "--workers", type=int, help="cells in flight at once (default: one per core this process may use)"
    )
    s.add_argument(
        "--ray-address",
        help="join this Ray cluster: HOST:6379 from one of its nodes, ray://HOST:10001 (Ray Client) "
        "from any other machine (default: start a local Ray instance)",
    )
    s.add_argument(
        "--gpus-per-cell",
        type=float,
        metavar="F",
        help="Ray: GPUs each cell declares when the study's device is cuda (or auto on a cluster with "
        "GPUs); a fraction in (0, 1] lets cells share a GPU (default 1)",
    )
    s.add_argument(
        "--cells-per-worker",
        type=int,
        metavar="N",
        help="local: cells a worker process runs in turn before a fresh process takes its place "
        "(default: no limit; 1: a fresh process per cell)",
    )
    s.add_argument("--scale", type=float, help="multiply every budget (and the evaluation interval) by F")
    s.add_argument("--dry-run", action="store_true", help="print each cell and its budget; write nothing")
    s.add_argument("--retries", type=int, default=2, help="restarts of a failed cell from its checkpoint")
    s.add_argument(
        "--rerun-changed",
        action="store_true",
        help="train again from scratch every started cell the study file now plans otherwise",
    )
    s.add_argument(
        "--grow",
        action="store_true",
        help="continue cells whose budget grew from their checkpoints (schedules re-planned over the new total)",
    )
    s.add_argument(
        "--only",
        action="append",
        metavar="KEY=V[,V]",
        help="train only the cells with these values (KEY: algo, env, intrinsic or seed; repeat for "
        "several keys, e.g. --only env=MiniGrid-DoorKey-8x8-v0 --only intrinsic=none,rnd); the others "
        "are left as they are",
    )

    st = sub.add_parser(
        "study-status", help="a table of a study's cells: state, steps, last evaluation, error"
    )
    st.add_argument("dir", help="study folder")

    rp = sub.add_parser("report", help="report.md, report.html and figures for a study folder")
    rp.add_argument("dir", help="study folder")
    rp.add_argument("--out", help="output folder (default DIR/report)")

    tu = sub.add_parser(
        "tune", help="search a tune file's hyperparameters with Optuna (resumes a killed search)"
    )
    tu.add_argument("file", help="tune YAML file (see studies/tuning/)")
    tu.add_argument("--out", help="tune folder (default tunes/<name>)")
    tu.add_argument("--trials", type=int, help="trials to finish in all (default: the file's `trials`)")
    tu.add_argument(
        "--workers", type=int, help="trials in flight at once (default: one per core this process may use)"
    )
    tu.add_argument("--backend", choices=["local", "ray"], default="local")
    tu.add_argument("--timeout", type=float, metavar="S", help="start no new trial after S seconds")
    tu.add_argument("--ray-address", help="join this Ray cluster (as `rlstudy study --ray-address`)")
    tu.add_argument(
        "--storage", metavar="URL", help="an Optuna storage URL (default sqlite in the tune folder)"
    )
    tu.add_argument("--retries", type=int, default=2, help="re-asks of a trial whose worker died")
    tu.add_argument("--dry-run", action="store_true", help="print the search's plan; write nothing")

    ts = sub.add_parser("tune-status", help="a table of a search's trials: state, value, values, error")
    ts.add_argument("dir", help="tune folder")


def _run(agent: Any, until: int | None, until_episodes: int | None = None) -> int:
    """Train, save, and report how training ended (the last line printed is the run directory)."""
    try:
        agent.train(until=until, until_episodes=until_episodes)
    finally:
        agent.close()
    if agent.stop_signal is not None:
        name = signal.Signals(agent.stop_signal).name
        print(
            f"stopped by {name} at step {agent.global_step}; checkpoint saved. "
            f"Continue with: rlstudy resume {agent.run_dir}",
            file=sys.stderr,
        )
        print(agent.run_dir)
        return 128 + agent.stop_signal
    if agent.reached_target_at is not None:
        print(f"reached train.stop_at_return at step {agent.reached_target_at}", file=sys.stderr)
    print(agent.run_dir)
    return 0


def _train(args: argparse.Namespace) -> int:
    if args.resume and args.run_dir and (Path(args.run_dir) / "config.yaml").exists():
        return _run(rlstudy.load(args.run_dir, quiet=args.quiet or None), None)
    overrides = list(args.overrides)
    if args.checkpoint_every is not None:
        overrides.append(f"checkpoint.every_steps={args.checkpoint_every}")
    if args.keep_checkpoints is not None:
        overrides.append(f"checkpoint.keep={args.keep_checkpoints}")
    if args.episodes is not None:
        overrides.append(f"train.total_episodes={args.episodes}")
    agent = rlstudy.create(
        args.algo,
        args.env_id,
        config=args.config,
        overrides=overrides,
        seed=args.seed,
        device=args.device,
        run_dir=args.run_dir,
        total_steps=args.steps,
        num_envs=args.num_envs,
        quiet=args.quiet,
        overwrite=args.overwrite,
        intrinsic=args.im,
    )
    return _run(agent, None)


def _resume(args: argparse.Namespace) -> int:
    agent = rlstudy.load(args.run_dir, quiet=args.quiet or None)
    if args.until is not None and args.until < agent.global_step:
        agent.close()
        raise RLStudyError(f"--until {args.until} is below the checkpoint's step {agent.global_step}")
    if args.until_episodes is not None and args.until_episodes < agent.episodes:
        agent.close()
        raise RLStudyError(
            f"--until-episodes {args.until_episodes} is below the checkpoint's {agent.episodes} episodes"
        )
    return _run(agent, args.until, args.until_episodes)


def _action_choice(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--stochastic", dest="deterministic", action="store_false", default=None, help="sample actions"
    )
    g.add_argument("--deterministic", dest="deterministic", action="store_true", help="greedy / mean actions")


def _deterministic(args: argparse.Namespace, agent: Any) -> bool:
    """--deterministic / --stochastic, else the run's own train.eval_deterministic (stochastic for
    PPO on Atari, as rl-baselines3-zoo evaluates Atari; greedy elsewhere)."""
    if args.deterministic is not None:
        return bool(args.deterministic)
    return bool(agent.config.train.eval_deterministic)


def _at_least(flag: str, value: float | None, low: float) -> None:
    if value is not None and value < low:
        raise RLStudyError(f"{flag} must be at least {low:g}, got {value:g}")


def _log(line: str) -> None:
    print(line, file=sys.stderr)


def _evaluate(args: argparse.Namespace) -> int:
    _at_least("--episodes", args.episodes, 1)
    agent = rlstudy.load(args.run_dir)
    deterministic = _deterministic(args, agent)
    video = None
    try:
        result = agent.evaluate(
            args.episodes,
            deterministic=deterministic,
            seed=args.seed,
            save=True,
            progress=not args.json,
        )
        if args.video:
            video = agent.record_video(
                agent.run_dir / "videos" / f"eval_step{result['global_step']}.mp4",
                episodes=1,
                deterministic=deterministic,
                seed=result["seed"],
                progress=not args.json,
            )
    finally:
        agent.close()
    json_path, csv_path = eval_paths(agent.run_dir, result["global_step"])
    if args.json:
        print(json.dumps(result))
        return 0
    print(
        f"{agent.config.algo.name} on {agent.config.env.id} at step {result['global_step']}: "
        f"mean return {result['mean_return']:.2f} +- {result['std_return']:.2f} over {result['episodes']} episodes"
        f" (min {result['min_return']:.2f}, max {result['max_return']:.2f}, mean length {result['mean_length']:.1f})"
    )
    behaviour = []
    if result["action_entropy"] is not None:
        behaviour.append(f"action entropy {result['action_entropy']:.3f} nats")
    if result["distinct_states"] is not None:
        behaviour.append(f"{result['distinct_states']} distinct states")
    if result["rooms_visited"] is not None:
        behaviour.append(f"rooms visited {result['rooms_visited']}")
    if behaviour:
        print("; ".join(behaviour))
    print(f"written to {json_path} and {csv_path}")
    if video is not None:
        print(
            f"video (1 episode, return {video['returns'][0]:.2f}, {video['frames']} frames): {video['path']}"
        )
    return 0


def _video(args: argparse.Namespace) -> int:
    _at_least("--episodes", args.episodes, 1)
    _at_least("--fps", args.fps, 1)
    agent = rlstudy.load(args.run_dir)
    try:
        out = agent.record_video(
            args.out,
            episodes=args.episodes,
            deterministic=_deterministic(args, agent),
            seed=args.seed,
            fps=args.fps,
            progress=True,
            log=_log,
        )
    finally:
        agent.close()
    _log(f"{out['frames']} frames at {out['fps']:g} fps")
    print(out["path"])
    return 0


def _watch(args: argparse.Namespace) -> int:
    _at_least("--episodes", args.episodes, 1)
    require_display()
    agent = rlstudy.load(args.run_dir)
    seed = args.seed if args.seed is not None else eval_seed(agent.config.train.seed, 0)
    deterministic = _deterministic(args, agent)
    try:
        watch(
            agent.config.env,
            lambda obs: agent.predict(obs, deterministic=deterministic),
            args.episodes,
            seed,
            _log,
        )
    except KeyboardInterrupt:
        _log("stopped")
        return 130
    finally:
        agent.close()
    return 0


def _plot(args: argparse.Namespace) -> int:
    _at_least("--window", args.window, 1)
    for path in rlstudy.plot(args.run_dirs, args.out, window=args.window):
        print(path)
    return 0


def _list(args: argparse.Namespace) -> int:
    print("algorithms:")
    for name, cls in ALGORITHMS.items():
        kinds = ", ".join(s.__name__ for s in cls.action_spaces)
        print(f"  {name:13s} {'on-policy' if cls.on_policy else 'off-policy'}; actions: {kinds}")
    print("intrinsic methods:")
    for name in INTRINSIC:
        print(f"  {name}")
    print("presets:")
    for name in presets():
        print(f"  {name}")
    return 0


def _study(args: argparse.Namespace) -> int:
    result = rlstudy.run_study(
        args.file,
        out=args.out,
        backend=args.backend,
        workers=args.workers,
        ray_address=args.ray_address,
        scale=args.scale,
        dry_run=args.dry_run,
        retries=args.retries,
        rerun_changed=args.rerun_changed,
        grow=args.grow,
        gpus_per_cell=args.gpus_per_cell,
        only=args.only,
        cells_per_worker=args.cells_per_worker,
    )
    if args.dry_run:
        return 0
    print(result["out"])
    if result["interrupted"]:
        return 130
    # 0 only when every cell is done: a failed cell, one left pending or interrupted, or one another
    # process holds (its status reads running) all leave work for a later run
    remaining: dict[str, list[str]] = {}
    for cell_id, state in result["states"].items():
        if state != "done":
            remaining.setdefault(state, []).append(cell_id)
    if not remaining:
        return 0
    parts = []
    for state, ids in sorted(remaining.items()):
        shown = ", ".join(ids[:3]) + (f" and {len(ids) - 3} more" if len(ids) > 3 else "")
        label = "held by another process" if state == "running" else state
        parts.append(f"{len(ids)} {label} ({shown})")
    print(
        f"rlstudy: {sum(map(len, remaining.values()))} of {len(result['states'])} cells not done: "
        + "; ".join(parts),
        file=sys.stderr,
    )
    return 1


def _study_status(args: argparse.Namespace) -> int:
    print(status_table(args.dir))
    return 0


def _tune(args: argparse.Namespace) -> int:
    result = rlstudy.tune(
        args.file,
        out=args.out,
        trials=args.trials,
        workers=args.workers,
        backend=args.backend,
        timeout=args.timeout,
        ray_address=args.ray_address,
        storage=args.storage,
        retries=args.retries,
        dry_run=args.dry_run,
    )
    if args.dry_run:
        return 0
    print(result["out"])
    if result["interrupted"]:
        return 130
    if result.get("best") is None:
        print("rlstudy: no trial completed; no best config", file=sys.stderr)
        return 1
    holdout = result.get("holdout") or {}
    undone = [f"{name}: {i}" for name, v in holdout.items() for i, s in v["states"].items() if s != "done"]
    if undone:
        print(f"rlstudy: {len(undone)} held-out run(s) not done: {', '.join(undone[:3])}", file=sys.stderr)
        return 1
    return 0


def _tune_status(args: argparse.Namespace) -> int:
    print(tune_status_table(args.dir))
    return 0


def _report(args: argparse.Namespace) -> int:
    paths = rlstudy.report(args.dir, args.out)
    for path in paths:
        print(path)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    warnings.formatwarning = lambda msg, cat, *a, **k: f"rlstudy: warning: {msg}\n"  # one line, no source
    handlers = {
        "train": _train,
        "resume": _resume,
        "evaluate": _evaluate,
        "video": _video,
        "watch": _watch,
        "plot": _plot,
        "list": _list,
        "study": _study,
        "study-status": _study_status,
        "report": _report,
        "tune": _tune,
        "tune-status": _tune_status,
    }
    try:
        return handlers[args.command](args)
    except RLStudyError as e:
        print(f"rlstudy: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a path at the edges (run dir, config, video, plot) that cannot be used
        where = f" {e.filename}" if e.filename else ""
        print(
            f"rlstudy: error: cannot use{where}: {e.strerror or e}; check the path and its permissions",
            file=sys.stderr,
        )
        return 2


if __name__ == "__main__":
    sys.exit(main())
