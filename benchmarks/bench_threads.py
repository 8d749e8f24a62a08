"""torch threads on a CPU, idle and with one core busy: why rlstudy picks them as it does.

For the Nature CNN (forward at batch 32, and forward + backward + Adam at batch 32) and a 64-64 MLP
(forward + backward + Adam at batch 64), time each at 1 thread, at every core, and at rlstudy's own
choice (``rlstudy.train.threads.auto_threads``), first on an idle machine, then while another process
spins on one core (as a second run, a study worker or ALE's own threads do). Each measurement runs in
a fresh subprocess so thread pools never carry over.

Usage: python benchmarks/bench_threads.py [--repeats 50]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import subprocess
import sys
import time

WORKER = r"""
import json, sys, time, torch
from rlstudy.nets.cnn import NatureCNN
from rlstudy.nets.mlp import mlp
from rlstudy.train.threads import auto_threads
kind, threads, repeats = sys.argv[1], sys.argv[2], int(sys.argv[3])
image = kind.startswith("cnn")
n = auto_threads(image) if threads == "auto" else int(threads)
torch.set_num_threads(n)
torch.manual_seed(0)
if image:
    net = torch.nn.Sequential(NatureCNN(4), torch.nn.Linear(512, 6))
    x = torch.randint(0, 255, (32, 4, 84, 84), dtype=torch.uint8)
else:
    net = mlp(8, [64, 64], 2, "tanh", True)
    x = torch.randn(64, 8)
opt = torch.optim.Adam(net.parameters(), lr=1e-4)
def once():
    if kind == "cnn_forward":
        with torch.inference_mode():
            net(x)
    else:
        loss = net(x).pow(2).mean()
        opt.zero_grad(); loss.backward(); opt.step()
for _ in range(5):
    once()
t0 = time.perf_counter()
for _ in range(repeats):
    once()
print(json.dumps({"threads": n, "ms": 1000 * (time.perf_counter() - t0) / repeats}))
"""


def spin(stop: mp.Event) -> None:  # type: ignore[valid-type]
    x = 0
    while not stop.is_set():  # type: ignore[attr-defined]
        x = (x * 31 + 7) % 1_000_003


def measure(kind: str, threads: str, repeats: int) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", WORKER, kind, threads, str(repeats)],
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout)


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--repeats", type=int, default=50)
    args = p.parse_args()
    cores = str(os.cpu_count() or 1)
    rows = []
    for busy in (False, True):
        stop = mp.Event()
        spinner = mp.Process(target=spin, args=(stop,)) if busy else None
        if spinner is not None:
            spinner.start()
            time.sleep(65 if os.environ.get("BENCH_WAIT_LOAD") else 2)  # let the load average see it
        for kind in ("cnn_forward", "cnn_update", "mlp_update"):
            for threads in ("1", cores, "auto"):
                r = measure(kind, threads, args.repeats)
                rows.append({"busy_core": busy, "kind": kind, "asked": threads, **r})
                print(json.dumps(rows[-1]), flush=True)
        if spinner is not None:
            stop.set()
            spinner.join()
    print("\n| net, batch | one core busy | 1 thread ms | all cores ms | auto (threads) ms |")
    print("|---|---|---:|---:|---:|")
    for busy in (False, True):
        for kind in ("cnn_forward", "cnn_update", "mlp_update"):
            got = {r["asked"]: r for r in rows if r["busy_core"] == busy and r["kind"] == kind}
            a = got["auto"]
            print(
                f"| {kind} | {'yes' if busy else 'no'} | {got['1']['ms']:.1f} | {got[cores]['ms']:.1f} "
                f"| {a['ms']:.1f} ({a['threads']}) |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
