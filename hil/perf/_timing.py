"""Timing helpers of the core-throughput benchmarks (kin, orientation, rs3, modes).

Each figure is a median over repeats, in wall clock and in this process's own CPU time: on a
shared machine the CPU figure leaves out the time other processes held the core.
"""

from __future__ import annotations

import functools
import os
import statistics
import time


def median_times(fn, repeat: int, progress=None, task=None) -> tuple[float, float]:
    """Median wall-clock and CPU seconds of `fn()` over `repeat` runs, after one warm-up run."""
    fn()
    wall, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        if progress is not None:
            progress.advance(task)
    return statistics.median(wall), statistics.median(cpu)


def median_rate(fn, count: int, repeat: int, progress=None, task=None) -> tuple[float, float]:
    """`count` items per median wall-clock second, and per median CPU second."""
    wall, cpu = median_times(fn, repeat, progress, task)
    return count / wall, count / cpu


def restores_affinity(run):
    """Decorator: a benchmark may pin itself to one core; its caller (e.g. `hil perf all`) gets
    its own cores back however the benchmark ends."""

    @functools.wraps(run)
    def wrapper(*args, **kwargs):
        original = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
        try:
            return run(*args, **kwargs)
        finally:
            if original is not None:
                os.sched_setaffinity(0, original)

    return wrapper
