"""The GPU check: one prepared script for one device call (about 8 minutes), results under OUT.

What it does, in order, each part in fresh subprocesses with its own time cap, so that one part
that fails or overruns leaves the others' figures:
1. ``device``: torch's version and the card (name, memory, capability).
2. ``tests``: the unit tests and the resume and determinism integration tests at the default device
   (``auto``, so CUDA there): which pass on the GPU, which fail, with their error lines.
3. ``atari``: ``benchmarks/bench_atari.py --device cuda``: PPO and DQN on Space Invaders, rlstudy
   beside Stable-Baselines3 at identical hyperparameters on the same GPU, and the same work bare.
4. ``thesis``: cells of ``studies/thesis_im_atari.yaml`` (the ``thesis`` preset, Space Invaders, DQN
   and PPO) run k = 1, 4 and 8 at once on the one GPU, as a study's cells share it (Ray's
   fractional GPUs place such processes; plain processes here, Ray is not on the machine): steps/s of
   each and in all, and from them a cell's expected cost at the study's budget.
5. ``sac``: SAC on Ant-v5 at SB3's own settings (batch 256, 256-256, one update per step), rlstudy
   beside Stable-Baselines3 on the same GPU.

On the device machine (no network: the packages a bare CUDA image lacks travel as wheels that
``benchmarks/gpu/wheels.sh`` fetches here into .whl/)::

    python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site .whl/*.whl \\
      && PYTHONPATH=/tmp/site:$PWD/src:$PWD/benchmarks PYTHONUNBUFFERED=1 \\
         python3 benchmarks/gpu/check.py --out $OUT

(device call: ``carry: [".whl"]``, timeout_s 590). Here, without a GPU, ``--device cpu --quick``
runs every part at a few steps, to check the script itself.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
GAME = "ALE/SpaceInvaders-v5"
# Random play's agent steps per game in the thesis preset's env (studies/thesis_im_atari.yaml's cost
# note): the least a 100,000-episode cell costs, as agents that learn live longer.
RANDOM_GAME_STEPS = {"ALE/SpaceInvaders-v5": 549, "ALE/Qbert-v5": 308, "ALE/MontezumaRevenge-v5": 560}
THESIS_EPISODES = 100_000


def _env() -> dict[str, str]:
    env = dict(os.environ)
    paths = [str(ROOT / "src"), str(ROOT / "benchmarks"), env.get("PYTHONPATH", "")]
    env["PYTHONPATH"] = os.pathsep.join(p for p in paths if p)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _run(cmd: list[str], timeout: float, log: Path) -> dict[str, Any]:
    """Run ``cmd``; its output is appended to ``log``; the JSON object its last line prints, if any."""
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=_env(), cwd=ROOT)
        code, out, err = p.returncode, p.stdout, p.stderr
    except subprocess.TimeoutExpired as e:
        code = 124
        out = e.stdout.decode() if isinstance(e.stdout, bytes) else (e.stdout or "")
        err = e.stderr.decode() if isinstance(e.stderr, bytes) else (e.stderr or "")
    wall = time.perf_counter() - t0
    with log.open("a") as f:
        f.write(f"\n$ {' '.join(cmd)}  (exit {code}, {wall:.1f} s)\n{out[-20000:]}\n{err[-20000:]}\n")
    result: dict[str, Any] = {"exit": code, "wall_s": round(wall, 1)}
    lines = [ln for ln in out.strip().splitlines() if ln.startswith("{")]
    if lines:
        with contextlib.suppress(ValueError):
            result.update(json.loads(lines[-1]))
    if code != 0:
        result["error"] = (err.strip().splitlines() or ["(no output)"])[-1][:300]
    return result


# --- workers, one per subprocess --------------------------------------------------------------------
def device_info() -> dict[str, Any]:
    import torch

    info: dict[str, Any] = {"torch": torch.__version__, "cuda": torch.cuda.is_available()}
    if torch.cuda.is_available():
        p = torch.cuda.get_device_properties(0)
        info.update(
            name=p.name,
            memory_gib=round(p.total_memory / 2**30, 1),
            capability=f"{p.major}.{p.minor}",
            multiprocessors=p.multi_processor_count,
        )
    return info


def thesis_cell(algo: str, steps: int, device: str) -> dict[str, Any]:
    """One cell of the thesis study's protocol (its preset, no IM) trained ``steps`` agent steps."""
    import torch

    import rlstudy

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        agent = rlstudy.create(
            algo,
            GAME,
            config="thesis",
            run_dir=Path(tmp) / "run",
            quiet=True,
            total_steps=steps,
            device=device,
            overrides=["log.tensorboard=false", "train.eval_every=null", "checkpoint.save_best=false"],
        )
        agent.train()
        out = {"steps": agent.global_step, "train_s": agent.train_seconds}
        agent.close()
    out["sps"] = out["steps"] / out["train_s"]
    return out


def sac_ant(lib: str, steps: int, device: str) -> dict[str, Any]:
    """SAC on Ant-v5 at SB3's own settings; steps/s of training (bench_continuous's measurement)."""
    import torch

    from bench_continuous import sac_at_sb3_settings

    torch.set_num_threads(1)
    return sac_at_sb3_settings(lib, "Ant-v5", steps, device)


# --- the parts --------------------------------------------------------------------------------------
def part_tests(a: argparse.Namespace, log: Path) -> dict[str, Any]:
    """Verbose pytest, read line by line: a run cut at its cap still says what passed and failed."""
    targets = ["tests/unit", "tests/integration/test_resume.py", "tests/integration/test_determinism.py"]
    cmd = [sys.executable, "-m", "pytest", "-v", "-p", "no:cacheprovider", "--tb=line", *targets]
    if a.quick:
        cmd += ["-k", "returns or checkpoint"]
    before = log.stat().st_size if log.is_file() else 0
    r = _run(cmd, a.tests_s, log)
    text = log.read_text()[before:]
    counts = {k: 0 for k in ("PASSED", "FAILED", "ERROR", "SKIPPED", "XFAIL", "XPASS")}
    failed = []
    for line in text.splitlines():
        if "::" not in line:
            continue
        for k in counts:
            if f" {k}" in line:
                counts[k] += 1
                if k in ("FAILED", "ERROR"):
                    failed.append(line.split(" ")[0])
                break
    r.update({k.lower(): v for k, v in counts.items()}, failing=failed[:40])
    return r


def part_atari(a: argparse.Namespace, log: Path) -> dict[str, Any]:
    out = a.out / "atari.json"
    ppo, dqn = ("1024", "1100") if a.quick else ("8192", "4000")
    cmd = [sys.executable, "benchmarks/bench_atari.py", "--device", a.device, "--threads", "2"]
    cmd += ["--ppo-steps", ppo, "--dqn-steps", dqn, "--out", str(out)]
    r = _run(cmd, a.atari_s, log)
    if out.is_file():
        r["results"] = json.loads(out.read_text())["results"]
    return r


def part_thesis(a: argparse.Namespace, log: Path) -> dict[str, Any]:
    steps = {"dqn": 200 if a.quick else 3000, "ppo": 400 if a.quick else 6000}
    out: dict[str, Any] = {}
    for algo in ("dqn", "ppo"):
        for k in (1, 2) if a.quick else (1, 4, 8):
            cmd = [
                sys.executable,
                __file__,
                "--device",
                a.device,
                "--worker",
                "thesis",
                algo,
                str(steps[algo]),
            ]
            t0 = time.perf_counter()
            procs = [
                subprocess.Popen(
                    cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(), cwd=ROOT
                )
                for _ in range(k)
            ]
            runs = []
            for p in procs:
                try:
                    o, e = p.communicate(timeout=max(5.0, a.thesis_s - (time.perf_counter() - t0)))
                except subprocess.TimeoutExpired:
                    p.kill()
                    o, e = p.communicate()
                with log.open("a") as f:
                    f.write(f"\n$ thesis {algo} x{k} (exit {p.returncode})\n{o[-4000:]}\n{e[-4000:]}\n")
                lines = [ln for ln in o.splitlines() if ln.startswith("{")]
                runs.append(json.loads(lines[-1]) if p.returncode == 0 and lines else None)
            ok = [r["sps"] for r in runs if r]
            entry: dict[str, Any] = {"cells": k, "finished": len(ok), "sps_each": [round(s, 1) for s in ok]}
            if ok:
                each = sum(ok) / len(ok)
                entry.update(sps_mean=round(each, 1), sps_total=round(sum(ok), 1))
                entry["days_per_cell"] = {
                    g: round(THESIS_EPISODES * n / each / 86400, 1) for g, n in RANDOM_GAME_STEPS.items()
                }
            out[f"{algo}/x{k}"] = entry
            print(f"thesis {algo} x{k}: {entry}", file=sys.stderr, flush=True)
    return out


def part_sac(a: argparse.Namespace, log: Path) -> dict[str, Any]:
    steps = "300" if a.quick else "3000"
    out: dict[str, Any] = {}
    for lib in ("rlstudy", "sb3"):
        cmd = [sys.executable, __file__, "--device", a.device, "--worker", "sac", lib, steps]
        out[lib] = _run(cmd, a.sac_s / 2, log)
    if out["rlstudy"].get("sps") and out["sb3"].get("sps"):
        out["ratio"] = round(out["rlstudy"]["sps"] / out["sb3"]["sps"], 2)
    return out


PARTS = {"tests": part_tests, "atari": part_atari, "thesis": part_thesis, "sac": part_sac}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", type=Path, default=Path("gpu_check"))
    p.add_argument("--device", default="cuda", choices=["cuda", "cpu"])
    p.add_argument("--parts", nargs="+", default=list(PARTS), choices=list(PARTS))
    p.add_argument("--quick", action="store_true", help="a few steps of every part: checks the script")
    # caps that keep the whole check inside one 10-minute device call (590 s at worst)
    p.add_argument("--tests-s", type=float, default=170.0)
    p.add_argument("--atari-s", type=float, default=150.0)
    p.add_argument("--thesis-s", type=float, default=35.0, help="cap of each group of k cells")
    p.add_argument("--sac-s", type=float, default=60.0)
    p.add_argument("--worker", nargs=3, metavar=("KIND", "WHAT", "STEPS"), help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.worker:
        kind, what, steps = a.worker
        fn = thesis_cell if kind == "thesis" else sac_ant
        print(json.dumps(fn(what, int(steps), a.device)))
        return 0
    a.out.mkdir(parents=True, exist_ok=True)
    log = a.out / "gpu_check.log"
    report: dict[str, Any] = {"device": _run([sys.executable, "-c", _INFO], 60, log), "started": time.time()}
    print(f"device: {report['device']}", file=sys.stderr, flush=True)
    for name in a.parts:
        t0 = time.perf_counter()
        try:
            report[name] = PARTS[name](a, log)
        except Exception as e:  # one part's failure must not cost the others' figures
            report[name] = {"error": f"{type(e).__name__}: {e}"}
        report[name + "_s"] = round(time.perf_counter() - t0, 1)
        (a.out / "gpu_check.json").write_text(json.dumps(report, indent=2))
        print(
            f"{name} ({report[name + '_s']} s): {json.dumps(report[name])[:1500]}",
            file=sys.stderr,
            flush=True,
        )
    return 0


_INFO = f"import json, sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); import check; print(json.dumps(check.device_info()))"

if __name__ == "__main__":
    sys.exit(main())
