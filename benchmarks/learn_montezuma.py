"""Exploration benchmark (not in CI): PPO or DQN on ALE/MontezumaRevenge-v5 with no intrinsic
motivation, RND, curiosity (ICM) or empowerment, 2,000,000 frames (500,000 agent steps at frame
skip 4) by default, one run per call so that runs can be spread over sessions.

Each run uses the CLI's defaults for the learner on this game and the method's defaults for the
learner's family: PPO's extrinsic gamma is 0.999 on Montezuma's Revenge whatever the method (the RND
paper's setting, Burda et al. 2018; an env default since session 8, passed by this script before), so
the runs differ only in the bonus; DQN's methods train on every 4th sampled batch, curiosity and
empowerment with the ICM paper's small encoder (DQN's Atari IM defaults). Reported from the run's own logs: training episodes, the best and the mean
training-episode score (raw game score), the step of the first scoring episode, the most rooms one
training episode entered (``episodes.csv`` ``rooms``), then the final agent's evaluation (whole games,
greedy and sampled actions): mean score and the rooms entered over all its games.

Usage: python benchmarks/learn_montezuma.py --algo ppo --method rnd [--frames 2000000] [--seed 0]
           [--games 5] [--threads 1] [--set KEY=VALUE ...]
       python benchmarks/learn_montezuma.py --report      # Markdown table of every stored result
Results: benchmarks/results/montezuma/v2/<algo>_<method>_s<seed>[_<key>-<value> per --set].json (runs
made before issue 23's fixes: benchmarks/results/montezuma/, ``--report --before``)
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import rlstudy
from bench_intrinsic import quiet_overrides
from rlstudy.io.logging import read_csv

GAME = "ALE/MontezumaRevenge-v5"
BEFORE = Path(__file__).resolve().parent / "results" / "montezuma"
"""Runs made before issue 23's fixes (RND's predictor one step per rollout, ...): ``--report --before``."""
RESULTS = BEFORE / "v2"
"""Runs made since issue 23's fixes (RND trained 4 x 4 per rollout as its references, ...)."""
PUBLISHED = (
    "Published, for scale (far larger budgets): RND paper (Burda et al. 2018) PPO + RND 8,152 and PPO "
    "without a bonus 2,497, both at about 2 billion frames; CleanRL's PPO without a bonus 0.08 at 40M "
    "frames (ppo_atari_envpool_xla_jax) and PPO + RND 7,100 at about 2 billion (one seed)."
)


def overrides(threads: int, extra: list[str]) -> list[str]:
    return [*quiet_overrides(threads), *extra]


def summarize_training(run_dir: Path) -> dict[str, Any]:
    rows = read_csv(run_dir / "episodes.csv")
    scores = [float(r["return"]) for r in rows]
    rooms = [int(r["rooms"]) for r in rows if r.get("rooms") not in (None, "")]
    scoring = [int(r["global_step"]) for r in rows if float(r["return"]) > 0]
    return {
        "episodes": len(rows),
        "best_score": max(scores, default=0.0),
        "mean_score": sum(scores) / len(scores) if scores else 0.0,
        "scoring_episodes": len(scoring),
        "key_episodes": sum(s >= 100 for s in scores),  # the first key is worth 100
        "first_score_step": scoring[0] if scoring else None,
        "max_rooms_in_an_episode": max(rooms, default=0),
    }


def run(a: argparse.Namespace) -> dict[str, Any]:
    run_dir = a.run_dir or Path("runs") / f"montezuma-{a.algo}-{a.method}-s{a.seed}"
    agent = rlstudy.create(
        a.algo,
        GAME,
        seed=a.seed,
        run_dir=run_dir,
        total_steps=a.frames // 4,
        quiet=True,
        overwrite=True,
        intrinsic=None if a.method == "none" else a.method,
        overrides=overrides(a.threads, a.set),
    )
    t0 = time.perf_counter()
    agent.train()
    wall = time.perf_counter() - t0
    out: dict[str, Any] = {
        "game": GAME,
        "algo": a.algo,
        "method": a.method,
        "seed": a.seed,
        "overrides": overrides(a.threads, a.set),
        **({"set": a.set} if a.set else {}),
        "gamma": agent.config.algo.gamma,
        "intrinsic": agent.config.intrinsic.model_dump(mode="json"),
        "frames": agent.global_step * 4,
        "train_seconds": agent.train_seconds,
        "wall_seconds": wall,
        **summarize_training(run_dir),
    }
    for name, det in (("greedy", True), ("sampled", False)):
        ev = agent.evaluate(a.games, deterministic=det, seed=7)
        out[f"{name}_mean"] = ev["mean_return"]
        out[f"{name}_returns"] = ev["returns"]
        out[f"{name}_rooms"] = ev["rooms_visited"]
    agent.close()
    return out


def result_name(algo: str, method: str, seed: int, extra: list[str]) -> str:
    """``ppo_rnd_s0.json``; a run with ``--set`` values gets them in its name
    (``--set intrinsic.encoder_loss=inverse`` -> ``..._s0_encoder_loss-inverse.json``), so variants
    of one algo x method x seed are kept side by side."""
    tags = [item.split("=", 1)[0].rsplit(".", 1)[-1] + "-" + item.split("=", 1)[-1] for item in extra]
    return "_".join([f"{algo}_{method}_s{seed}", *tags]) + ".json"


def report(folder: Path = RESULTS) -> str:
    rows = [json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))]
    lines = [
        "| algo | method | seed | frames | training episodes | best score | episodes scoring (key, >= 100) | "
        "first score at step | most rooms in an episode | greedy score / rooms | sampled score / rooms | "
        "hours |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---|---|---:|",
    ]
    for r in rows:
        first = "-" if r["first_score_step"] is None else f"{r['first_score_step']:,}"
        method = r["method"] + (f" ({', '.join(r['set'])})" if r.get("set") else "")
        lines.append(
            f"| {r['algo'].upper()} | {method} | {r['seed']} | {r['frames']:,} | {r['episodes']:,} | "
            f"{r['best_score']:.0f} | {r['scoring_episodes']} ({r.get('key_episodes', '-')}) | {first} | {r['max_rooms_in_an_episode']} | "
            f"{r['greedy_mean']:.0f} / {r['greedy_rooms']} | {r['sampled_mean']:.0f} / {r['sampled_rooms']} | "
            f"{r['train_seconds'] / 3600:.2f} |"
        )
    return "\n".join(lines) + "\n\n" + PUBLISHED


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algo", choices=("ppo", "dqn"), default="ppo")
    ap.add_argument("--method", choices=("none", "rnd", "curiosity", "empowerment"), default="none")
    ap.add_argument("--frames", type=int, default=2_000_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--games", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--set", action="append", default=[], help="config override, KEY=VALUE")
    ap.add_argument("--run-dir", type=Path, default=None)
    ap.add_argument("--report", action="store_true", help="print the table of every stored result")
    ap.add_argument("--before", action="store_true", help="with --report: the runs made before issue 23")
    a = ap.parse_args()
    if a.report:
        print(report(BEFORE if a.before else RESULTS))
        return 0
    result = run(a)
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / result_name(a.algo, a.method, a.seed, a.set)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: v for k, v in result.items() if not k.endswith("returns")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
