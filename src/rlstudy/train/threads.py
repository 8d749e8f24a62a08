"""How many CPU threads torch gets when ``train.torch_threads`` is not set.

torch takes every core by default, and its parallel kernels wait on their slowest thread: when
another process holds one of the cores, a 2-thread Nature CNN forward ran 4x slower than on one
thread here (86 ms against 20 ms at batch 32). So a run takes more than one thread only for networks
big enough to gain from it (image encoders), and only half the cores free now (the cores this
process may use, minus the load other processes put on them as the 1-minute load average, minus the
env's own threads): the other half is the margin for whatever starts later (a second run, a study
worker), which would otherwise make every thread of ours wait. On 2 cores that is always one thread.
Small MLPs always get one thread: their kernels are too short to split (benchmarks/bench_threads.py).
"""

from __future__ import annotations

import os

MAX_THREADS = 8


def usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def auto_threads(image_obs: bool, env_threads: int = 0, load: float | None = None) -> int:
    """Threads for torch: 1 for vector observations; for images half the free cores (at least 1, at
    most ``MAX_THREADS``). ``load`` defaults to the 1-minute load average of the machine."""
    if not image_obs:
        return 1
    if load is None:
        try:
            load = os.getloadavg()[0]
        except OSError:
            load = 0.0
    free = usable_cores() - load - env_threads
    return max(1, min(int(free / 2), MAX_THREADS))
