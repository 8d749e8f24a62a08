"""What intrinsic motivation costs: PPO and DQN on ALE/SpaceInvaders-v5 with each IM method against
the same run without IM, in one run (issue 11's target: at most 1.5x slower).

Each (algo, method) trains in a fresh subprocess with the CLI's Atari defaults and the method's Atari
defaults, evaluation off, torch threads fixed (``--threads``, default 1 so the figures hold beside
other work). DQN starts learning after 200 steps (its Atari default waits 100,000) so nearly all
of the timed part is steady-state training, the regime of a long run. The figure is env steps per second of training (``Agent.train_seconds``: collection,
updates and the IM module's reward and training; RND's random-agent warm-up of its observation
normaliser happens before and is reported apart, as setup). Runs of one algo alternate with their
no-IM twin in the order given, so a change in the machine's load hits both.

Usage: python benchmarks/bench_intrinsic.py [--ppo-steps 8192] [--dqn-steps 3000] [--threads 1]
       [--methods rnd curiosity empowerment] [--set KEY=VALUE ...] [--out PATH]
``--set`` applies to the IM runs only (e.g. ``--set intrinsic.update_every=4``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

GAME = "ALE/SpaceInvaders-v5"
OUT = Path(__file__).resolve().parent / "results" / "intrinsic_cost.json"


def quiet_overrides(threads: int) -> list[str]:
    """A timed Atari run: no TensorBoard, no periodic evaluation, no best or replay checkpoints, and
    a fixed number of torch threads."""
    return [
        "log.tensorboard=false",
        "train.eval_every=null",
        "checkpoint.save_best=false",
        "checkpoint.save_replay=false",
        f"train.torch_threads={threads}",
    ]


def run_one(algo: str, method: str, steps: int, threads: int, im_set: list[str]) -> dict[str, Any]:
    import rlstudy

    over = quiet_overrides(threads)
    if algo == "dqn":
        over += ["algo.learning_starts=200", "algo.buffer_size=20000"]
    if method != "none":
        over += im_set
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        agent = rlstudy.create(
            algo,
            GAME,
            run_dir=Path(tmp) / "run",
            quiet=True,
            total_steps=steps,
            overrides=over,
            intrinsic=None if method == "none" else method,
        )
        setup = time.perf_counter() - t0
        agent.train()
        out = {"steps": agent.global_step, "train_s": agent.train_seconds, "setup_s": setup}
        agent.close()
    out["sps"] = out["steps"] / out["train_s"]
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ppo-steps", type=int, default=8192)
    p.add_argument("--dqn-steps", type=int, default=3000)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--algos", nargs="+", default=["ppo", "dqn"])
    p.add_argument("--methods", nargs="+", default=["rnd", "curiosity", "empowerment"])
    p.add_argument("--out", type=Path, default=OUT)
    p.add_argument("--set", dest="im_set", action="append", default=[], help="KEY=VALUE for the IM runs only")
    p.add_argument("--child", nargs=3, metavar=("ALGO", "METHOD", "STEPS"), help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.child:
        algo, method, steps = a.child
        print(json.dumps(run_one(algo, method, int(steps), a.threads, a.im_set)))
        return
    results: dict[str, dict[str, Any]] = {}
    for algo in a.algos:
        steps = a.ppo_steps if algo == "ppo" else a.dqn_steps
        for method in a.methods:
            for m in ("none", method):
                cmd = [sys.executable, __file__, "--threads", str(a.threads), "--child", algo, m, str(steps)]
                cmd += [f"--set={o}" for o in a.im_set]
                res = subprocess.run(cmd, capture_output=True, text=True, check=True)
                r = json.loads(res.stdout.strip().splitlines()[-1])
                results.setdefault(f"{algo}/{m}", {"runs": []})["runs"].append(r)
                print(f"{algo:4s} {m:12s} {r['sps']:8.1f} steps/s (setup {r['setup_s']:.1f} s)", flush=True)
    rows = []
    for algo in a.algos:
        base = results[f"{algo}/none"]["runs"]
        for i, method in enumerate(a.methods):
            none_sps, im_sps = base[i]["sps"], results[f"{algo}/{method}"]["runs"][0]["sps"]
            slow = none_sps / im_sps
            rows.append(
                {"algo": algo, "method": method, "none_sps": none_sps, "im_sps": im_sps, "slowdown": slow}
            )
    print("\n| algo | method | no IM steps/s | with IM steps/s | slowdown | target <= 1.5x |")
    print("|---|---|---:|---:|---:|---|")
    for r in rows:
        verdict = "met" if r["slowdown"] <= 1.5 else "missed"
        print(
            f"| {r['algo'].upper()} | {r['method']} | {r['none_sps']:.1f} | {r['im_sps']:.1f} | "
            f"{r['slowdown']:.2f}x | {verdict} |"
        )
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(
        json.dumps(
            {"game": GAME, "threads": a.threads, "im_set": a.im_set, "rows": rows, "runs": results}, indent=2
        )
    )


if __name__ == "__main__":
    main()
