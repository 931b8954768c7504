"""Dask distributed as the sweep's engine: a LocalCluster with one single-threaded worker process
per core by default, or an existing scheduler (`tcp://HOST:8786`: `dask scheduler` plus
`dask worker`, dask-jobqueue, Kubernetes). Tasks are submitted with their parameters only and
gathered as they complete; each result goes to `on_result` at once (the journal), so Ctrl-C
loses no finished run. A worker that dies is replaced and its task rerun by the scheduler
(`distributed.scheduler.allowed-failures` times); a task that still cannot finish is a failed row.
"""

from __future__ import annotations

import logging
import os
import time
from contextlib import contextmanager
from typing import Callable

from hil.sweep.results import SweepError

CONNECT_TIMEOUT_S = 5.0


def need_dask():
    try:
        import distributed
    except ImportError:
        raise SweepError("hil sweep runs on Dask: pip install 'parallel-hil[sweep]' (dask[distributed], pyarrow)") from None
    return distributed


@contextmanager
def dask_client(scheduler: str | None, workers: int | None):
    """A connected `distributed.Client`; a scheduler that cannot be reached is one SweepError,
    before any work is submitted."""
    distributed = need_dask()
    cluster = None
    if scheduler is None:
        n = workers or os.cpu_count() or 1
        try:
            cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                               dashboard_address=":0", silence_logs=logging.ERROR)
        except Exception as exc:  # noqa: BLE001 - process start-up failures have no common type
            raise SweepError(f"cannot start a local Dask cluster of {n} workers: {exc}") from None
        client = distributed.Client(cluster)
    else:
        try:
            client = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise SweepError(f"--scheduler {scheduler}: cannot reach the Dask scheduler within "
                             f"{CONNECT_TIMEOUT_S:g} s: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def worker_count(client) -> int:
    return len(client.scheduler_info().get("workers", {}))


def run_tasks(client, fn: Callable[[dict], dict], tasks: list[dict], on_result: Callable[[dict, dict], None],
              progress=None) -> None:
    """Submit every task (keyed by its hash) and hand each (task, result) to `on_result` as it
    completes. On KeyboardInterrupt the pending tasks are cancelled and the interrupt re-raised."""
    distributed = need_dask()
    by_key = {}
    futures = []
    for task in tasks:
        future = client.submit(fn, task, key=f"hil-sweep-{task['hash']}", pure=False)
        by_key[future.key] = task
        futures.append(future)
    try:
        for future in distributed.as_completed(futures):
            task = by_key[future.key]
            try:
                result = future.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker, a lost scheduler: a failed row
                result = {"hash": task["hash"], "status": "failed", "worker": "",
                          "error": f"{type(exc).__name__}: {exc}", "metrics": {}, "recording": "", "wall_s": float("nan")}
            on_result(task, result)
            if progress is not None:
                progress(result)
    except KeyboardInterrupt:
        client.cancel(futures)
        raise


def time_noop_tasks(client, n: int) -> float:
    """Seconds per task of `n` empty tasks through the scheduler: the per-task overhead."""
    start = time.perf_counter()
    futures = client.map(_noop, range(n), pure=False)
    client.gather(futures)
    return (time.perf_counter() - start) / n


def _noop(i: int) -> int:
    return i
