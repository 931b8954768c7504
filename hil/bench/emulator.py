"""`hil bench emulator`: how much faster than real time the emulated bench runs free.

The device (plant, four MPU-9250 models, potentiometers, scheduler, protocol encoding and
SIM_TRUTH) runs with no pacing and no transport: device seconds simulated per wall-clock
second, while a sine trajectory's setpoints arrive every `--setpoint-ms` of device time (each
arrival ends a computation block, as host bytes do on a real link). Medians over repeats."""

from __future__ import annotations

import json
import statistics
import time

from hil.commands import _args


TARGET_SPEEDUP = 50.0


def register(subparsers) -> None:
    p = subparsers.add_parser("emulator", help="emulator speed relative to real time when free-running")
    p.add_argument("--rig", default="planar_3rpr_paper")
    p.add_argument("--rates", default="200,1000", help="sample rates to measure, Hz (comma-separated)")
    p.add_argument("--seconds", type=_args.wall_s, default=20.0, help="device seconds per run")
    p.add_argument("--setpoint-ms", default="20,320",
                   help="device time between setpoints, ms (comma-separated; default 20 as a session sends, "
                        "and 320: long undisturbed blocks)")
    p.add_argument("--repeats", type=_args.count, default=5)
    p.add_argument("--json", action="store_true", help="print the results as one JSON object")
    p.set_defaults(func=main)


def free_run(rig, rate_hz: float, seconds: float, setpoint_ms: float) -> dict:
    from hil.emulator import device as emulator
    from hil.trajectory import sine_trajectory

    traj = sine_trajectory(rig, seconds)
    dev = emulator.EmulatedDevice(rig)
    out_bytes = 0
    start = time.perf_counter()
    for frames in emulator.free_run(dev, traj, rate_hz, seconds, setpoint_ms):
        out_bytes += sum(len(f) for f in frames)
    wall = time.perf_counter() - start
    return {"speedup": seconds / wall, "samples": dev.counters.samples_sent, "wire_bytes": out_bytes,
            "us_per_sample": wall / max(1, dev.counters.samples_sent) * 1e6}


def main(args) -> int:
    from rich.console import Console
    from rich.progress import Progress
    from rich.table import Table

    from hil.rig import resolve_rig

    rig = resolve_rig(args.rig)
    rates = [float(r) for r in args.rates.split(",")]
    intervals = [float(v) for v in args.setpoint_ms.split(",")]
    results = []
    with Progress(transient=True, console=Console(stderr=True)) as progress:
        task = progress.add_task("free-running emulator", total=len(rates) * len(intervals) * args.repeats)
        for setpoint_ms, rate in [(i, r) for i in intervals for r in rates]:
            runs = []
            for _ in range(args.repeats):
                runs.append(free_run(rig, rate, args.seconds, setpoint_ms))
                progress.advance(task)
            results.append({
                "rate_hz": rate, "setpoint_ms": setpoint_ms,
                "speedup_median": statistics.median(r["speedup"] for r in runs),
                "speedup_runs": [round(r["speedup"], 2) for r in runs],
                "us_per_sample_median": statistics.median(r["us_per_sample"] for r in runs),
                "samples_per_run": runs[0]["samples"],
            })
    doc = {"benchmark": "emulator", "device_seconds_per_run": args.seconds,
           "repeats": args.repeats, "target_speedup": TARGET_SPEEDUP, "results": results}
    if args.json:
        print(json.dumps(doc))
        return 0
    table = Table(title=f"emulator free-running, {args.seconds:g} device s per run, median of {args.repeats}")
    for col in ("rate", "setpoints every", "speed vs real time", "µs per sample", "runs"):
        table.add_column(col, justify="right")
    for r in results:
        table.add_row(f"{r['rate_hz']:g} Hz", f"{r['setpoint_ms']:g} ms", f"{r['speedup_median']:.1f}×",
                      f"{r['us_per_sample_median']:.1f}",
                      " ".join(f"{v:g}" for v in r["speedup_runs"]))
    Console().print(table)
    return 0
