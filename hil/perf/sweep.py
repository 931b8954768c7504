"""`hil perf sweep`: a sweep's throughput on Dask with 1 and with N local workers, and the
per-task scheduling overhead.

The same points (14 s sessions at the paper's rate, Table 2 row 4, one emulator seed each) run
on a LocalCluster of each size, started and warmed (each worker imports the bench and runs one
point) before the clock starts; points/s is the number of points over the wall time from the
first submit to the last result. The overhead is the round trip of an empty task through the
same scheduler, as a share of a point's median time; `efficiency` is the workers' busy time
(the points' own wall times) over workers × wall time. Cluster sizes alternate within each of
`--repeats` rounds, so load from elsewhere on the machine falls on every size alike; medians."""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from hil.commands import _args
from hil.core.table2 import DEFAULT_WORK_MODE, PAPER_RATE_HZ
from hil.sweep.engine import dask_client, run_tasks, time_noop_tasks, worker_count
from hil.sweep.point import run_point
from hil.sweep.runner import spec_plan
from hil.sweep.spec import load_spec

TARGET_SCALING = 1.8  # issue 16: from 1 to 2 workers on the 2-core machine
TARGET_OVERHEAD = 0.05  # of a point's time
NOOP_TASKS = 200


def _worker_counts(text: str) -> list[int]:
    try:
        counts = [int(p) for p in text.split(",") if p.strip()]
    except ValueError:
        counts = []
    if not counts or any(c < 1 or c > 256 for c in counts):
        raise argparse.ArgumentTypeError(f"must be comma-separated worker counts in [1, 256], got {text!r}")
    return counts


def register(subparsers) -> None:
    p = subparsers.add_parser("sweep", help="hil sweep's points per second on Dask with 1 and 2 workers, and the "
                                            "per-task scheduling overhead")
    p.add_argument("--points", type=_args.integer("", 1, 10_000), default=12, help="points per cluster size (default 12)")
    p.add_argument("--duration", type=_args.trajectory_s, default=14.0, metavar="S", help="session length (default 14 s)")
    p.add_argument("--rate", type=_args.rate_hz, default=PAPER_RATE_HZ[DEFAULT_WORK_MODE], metavar="HZ",
                   help=f"sample rate (default the paper's {PAPER_RATE_HZ[DEFAULT_WORK_MODE]:g} Hz)")
    p.add_argument("--workers", type=_worker_counts, default=[1, 2], help="cluster sizes, comma-separated (default 1,2)")
    p.add_argument("--repeats", type=_args.count, default=3,
                   help="rounds, the cluster sizes alternating within each (machine load falls on all alike; medians)")
    p.add_argument("--json", action="store_true", help="print the results as one JSON object")
    p.set_defaults(func=main)


def _tasks(folder: Path, points: int, duration_s: float, rate_hz: float) -> list[dict]:
    spec_path = folder / "bench.toml"
    spec_path.write_text(f'rig = "planar_3rpr_paper"\nduration_s = {duration_s!r}\nrate_hz = {rate_hz!r}\n'
                         f'keep_recordings = false\nmetrics = ["pose.*.rmse"]\n[vary]\n'
                         f'seed = {list(range(1, points + 2))}\n', encoding="utf-8")
    return spec_plan(load_spec(spec_path), folder / "out").tasks


def measure(n_workers: int, tasks: list[dict], progress=None) -> dict:
    warm, timed = tasks[0], tasks[1:]
    with dask_client(None, n_workers) as client:
        client.wait_for_workers(n_workers)
        # warm-up: one point per worker, so imports and first-call costs stay out of the figure
        client.gather([client.submit(run_point, {**warm, "hash": f"warm{i}"}, pure=False) for i in range(n_workers)])
        results = []
        start = time.perf_counter()
        run_tasks(client, run_point, timed, lambda task, result: results.append(result), progress)
        wall = time.perf_counter() - start
        noop_s = time_noop_tasks(client, NOOP_TASKS)
        workers = worker_count(client)
    failed = [r for r in results if r["status"] != "ok"]
    if failed:
        return {"workers": workers, "failed": len(failed), "error": failed[0]["error"]}
    point_s = statistics.median(r["wall_s"] for r in results)
    return {"workers": workers, "points": len(results), "wall_s": wall, "points_per_s": len(results) / wall,
            "point_median_s": point_s, "noop_task_s": noop_s, "overhead_share": noop_s / point_s,
            "efficiency": sum(r["wall_s"] for r in results) / (workers * wall),
            "distinct_workers": len({r["worker"] for r in results}), "failed": 0}


def _median_of(rounds: list[dict]) -> dict:
    failed = [r for r in rounds if r.get("failed")]
    if failed:
        return failed[0]
    keys = ("wall_s", "points_per_s", "point_median_s", "noop_task_s", "overhead_share", "efficiency")
    out = {**rounds[0], **{k: statistics.median(r[k] for r in rounds) for k in keys}}
    out["points_per_s_rounds"] = [round(r["points_per_s"], 4) for r in rounds]
    return out


def main(args) -> int:
    from rich.console import Console
    from rich.progress import Progress
    from rich.table import Table

    rounds: dict[int, list[dict]] = {n: [] for n in args.workers}
    with tempfile.TemporaryDirectory(prefix="hil-perf-sweep-") as tmp:
        tasks = _tasks(Path(tmp), args.points, args.duration, args.rate)
        with Progress(transient=True, console=Console(stderr=True)) as bar:
            task = bar.add_task("points", total=(len(tasks) - 1) * len(args.workers) * args.repeats)
            for _ in range(args.repeats):
                for n in args.workers:
                    rounds[n].append(measure(n, tasks, lambda result: bar.advance(task)))
    runs = [_median_of(rs) for rs in rounds.values()]
    ref = runs[0].get("points_per_s")
    for r in runs:
        r["scaling_vs_first"] = r["points_per_s"] / ref if ref and "points_per_s" in r else None
    doc = {"benchmark": "sweep", "session_s": args.duration, "rate_hz": args.rate, "points": args.points,
           "repeats": args.repeats,
           "target_scaling_1_to_2": TARGET_SCALING, "target_overhead_share": TARGET_OVERHEAD, "results": runs}
    if args.json:
        print(json.dumps(doc))
        return 0
    table = Table(title=f"hil sweep on a LocalCluster: {args.points} points of {args.duration:g} s sessions at "
                        f"{args.rate:g} Hz per cluster size, median of {args.repeats} alternating rounds")
    for col in ("workers", "points/s", "vs first", "point median", "empty task", "overhead", "efficiency", "rounds"):
        table.add_column(col, justify="right")
    for r in runs:
        if r.get("failed"):
            table.add_row(str(r["workers"]), f"{r['failed']} failed: {r['error']}", "", "", "", "", "", "")
            continue
        table.add_row(str(r["workers"]), f"{r['points_per_s']:.3f}", f"{r['scaling_vs_first']:.2f}×",
                      f"{r['point_median_s']:.2f} s", f"{r['noop_task_s'] * 1e3:.1f} ms",
                      f"{r['overhead_share'] * 100:.2f} %", f"{r['efficiency'] * 100:.0f} %",
                      " ".join(f"{v:.3f}" for v in r["points_per_s_rounds"]))
    Console().print(table)
    return 0
