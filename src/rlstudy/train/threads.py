"""How many CPU threads torch gets when ``train.torch_threads`` is not set.

torch takes every core by default, and its parallel kernels wait on their slowest thread: when
another process holds one of the cores, a 2-thread Nature CNN forward ran 4x slower than on one
thread here (86 ms against 20 ms at batch 32). So a run takes more than one thread only for networks
big enough to gain from it (image encoders) and only as many as are free now: cores this process
may use, minus the load other processes put on them (1-minute load average), minus the threads the
env itself runs (ALE's C++ vector env). Small MLPs always get one thread: their kernels are too short
to split (measured in benchmarks/bench_threads.py).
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
    """Threads for torch: 1 for vector observations; for images the free cores (at least 1, at most
    ``MAX_THREADS``). ``load`` defaults to the 1-minute load average of the machine."""
    if not image_obs:
        return 1
    if load is None:
        try:
            load = os.getloadavg()[0]
        except OSError:
            load = 0.0
    free = int(usable_cores() - load - env_threads)
    return max(1, min(free, MAX_THREADS))
