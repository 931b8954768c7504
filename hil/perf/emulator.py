"""`hil bench emulator`: how much faster than real time the emulated bench runs free.

Stage `device`: the device (plant, the rig's MPU-9250 models, potentiometers, scheduler,
protocol encoding and SIM_TRUTH) runs with no pacing and no transport: device seconds
simulated per wall-clock second, while a sine trajectory's setpoints arrive every
`--setpoint-ms` of device time (each arrival ends a computation block, as host bytes do on a
real link). Stage `sensors`: the device's per-sample work without the protocol (the same
scheduler, blocks, plant, IMU bank and potentiometers), for a rig whose samples the wire
format cannot carry yet or to see what the encoding costs. Every `--rig` is measured in the
same run, repeats interleaved across rigs (so machine load falls on all alike: the first rig
is the ratio reference). Medians over repeats, in wall clock and, beside it, in this process's
own CPU time (which leaves out the time other processes hold the core: a shared machine's
noise, as `hil perf kin` reports it)."""

from __future__ import annotations

import json
import statistics
import time

import argparse

import numpy as np

from hil.commands import _args
from hil.core.disturbance import DISTURBANCES
from hil.devices.emulator import device as emulator
from hil.devices.emulator.base_frames import MovingBase
from hil.devices.emulator.imu_model import ImuBank, ImuModel
from hil.devices.emulator.plant import Plant, truth_geometry
from hil.devices.emulator.pot_model import PotModel
from hil.devices.emulator.timing import SampleScheduler, work_cost_us
from hil.core.rig import resolve_rig
from hil.core.trajectory import sine_trajectory
from hil.errors import HilError


TARGET_SPEEDUP = 50.0
# issue 10: the 6-UPS emulator at 200 Hz
TARGET_SPEEDUP_SPATIAL = 20.0
STAGES = ("device", "sensors")


def _number_list(item):
    """Comma-separated numbers, each checked by the argparse type `item` (worded as
    `hil bench faults --rates`)."""
    def parse(text: str) -> list[float]:
        parts = [p.strip() for p in text.split(",") if p.strip()]
        if not parts:
            raise argparse.ArgumentTypeError(f"must be a comma-separated list, got {text!r}")
        try:
            return [item(p) for p in parts]
        except argparse.ArgumentTypeError as exc:
            raise argparse.ArgumentTypeError(f"{exc} (in {text!r})") from None

    parse.__name__ = "list of numbers"
    return parse


def register(subparsers) -> None:
    p = subparsers.add_parser("emulator", help="emulator speed relative to real time when free-running")
    p.add_argument("--rig", action="append", default=None,
                   help="rig name or file; repeat to measure several in the same run, the first being the "
                        "ratio reference (default planar_3rpr_paper)")
    p.add_argument("--stage", action="append", choices=STAGES, default=None,
                   help="device: everything the device does, encoding included (default); sensors: the "
                        "per-sample work without the protocol (plant, IMU bank, potentiometers); repeatable")
    p.add_argument("--rates", type=_number_list(_args.rate_hz), default=[200.0, 1000.0],
                   help="sample rates to measure, Hz (comma-separated)")
    p.add_argument("--seconds", type=_args.wall_s, default=20.0, help="device seconds per run")
    p.add_argument("--setpoint-ms", type=_number_list(_args.number("ms", 0.0, 3.6e6, lo_open=True)),
                   default=[20.0, 320.0],
                   help="device time between setpoints, ms (comma-separated; default 20 as a session sends, "
                        "and 320: long undisturbed blocks)")
    p.add_argument("--repeats", type=_args.count, default=5)
    p.add_argument("--disturbance", action="append", choices=DISTURBANCES, default=None,
                   help="the base: none (still, default) or uav (the rig's [disturbance.uav], with SIM_BASE); "
                        "repeat to measure both in the same run, interleaved")
    p.add_argument("--json", action="store_true", help="print the results as one JSON object")
    p.set_defaults(func=main)


class PerfDisturbanceError(HilError):
    """--disturbance uav for a rig without a [disturbance.uav] table."""


def _uav(rig, disturbance: str):
    return rig.uav if disturbance == "uav" else None


def free_run(rig, rate_hz: float, seconds: float, setpoint_ms: float, disturbance: str = "none") -> dict:
    traj = sine_trajectory(rig, seconds)
    dev = emulator.EmulatedDevice(rig, emulator.EmulatorConfig.for_rig(rig, disturbance=_uav(rig, disturbance)))
    out_bytes = 0
    start, cpu0 = time.perf_counter(), time.process_time()
    for frames in emulator.free_run(dev, traj, rate_hz, seconds, setpoint_ms):
        out_bytes += sum(len(f) for f in frames)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu0
    return {"speedup": seconds / wall, "speedup_cpu": seconds / max(cpu, 1e-9), "samples": dev.counters.samples_sent,
            "wire_bytes": out_bytes, "us_per_sample": wall / max(1, dev.counters.samples_sent) * 1e6}


def sensors_run(rig, rate_hz: float, seconds: float, setpoint_ms: float, disturbance: str = "none") -> dict:
    """`free_run`'s per-sample work without the protocol: the device's plant, IMU bank and
    potentiometers stepped in the device's blocks (the samples of its scheduler, with its
    jitter and loop cost, up to each setpoint arrival and at most MAX_BLOCK_SAMPLES)."""
    traj = sine_trajectory(rig, seconds)
    # the device's models, built as EmulatedDevice builds them (without its protocol state)
    cfg = emulator.EmulatorConfig()
    seeds = np.random.SeedSequence(cfg.seed).spawn(8)
    truth = truth_geometry(rig, np.random.default_rng(cfg.geometry_seed), cfg.joint_error_mm)
    plant = Plant(rig, truth, np.random.default_rng(seeds[2]), cfg.actuator)
    imu_rngs = [np.random.default_rng(s) for s in seeds[3].spawn(len(rig.imus))]
    bank = ImuBank([ImuModel(rig, i, imu_rngs[i], cfg.imu_noise) for i in range(len(rig.imus))])
    pots = PotModel(rig, np.random.default_rng(seeds[4]), cfg.pot_noise)
    base = MovingBase.of_config(_uav(rig, disturbance), cfg.seed)
    bank.set_base(None if base is None else base.disturbance)
    sched = SampleScheduler(period_us=int(round(1e6 / rate_hz)), cost_us=work_cost_us(emulator.DEFAULT_WORK_MODE,
                            cfg.speedup), jitter_us=cfg.jitter_us, rng=np.random.default_rng(cfg.seed))
    samples, plant_us, t_us = 0, 0.0, 0.0
    start, cpu0 = time.perf_counter(), time.process_time()
    while t_us < seconds * 1e6:
        plant.set_targets(traj.lengths_at(t_us * 1e-6))
        t_us += setpoint_ms * 1000.0
        while sched.peek_us() <= t_us:
            times = []
            while len(times) < emulator.MAX_BLOCK_SAMPLES and sched.peek_us() <= t_us:
                times.append(sched.next_sample()[0])
            dts = np.diff(np.array([plant_us] + times)) * 1e-6
            state = plant.step_many(dts)
            plant_us = times[-1]
            bank.read(state, dts)
            pots.read(state.lengths_mm)
            samples += len(times)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu0
    return {"speedup": seconds / wall, "speedup_cpu": seconds / max(cpu, 1e-9), "samples": samples, "wire_bytes": 0,
            "us_per_sample": wall / max(1, samples) * 1e6, "jams": plant.jams}


def main(args) -> int:
    from rich.console import Console
    from rich.progress import Progress
    from rich.table import Table

    rigs = [resolve_rig(name) for name in (args.rig or ["planar_3rpr_paper"])]
    stages = list(dict.fromkeys(args.stage or ["device"]))
    disturbances = list(dict.fromkeys(args.disturbance or ["none"]))
    lacking = [r.rig_id for r in rigs if r.uav is None]
    if "uav" in disturbances and lacking:
        raise PerfDisturbanceError(f"--disturbance uav: rig {lacking[0]!r} has no [disturbance.uav] table")
    runners = {"device": free_run, "sensors": sensors_run}
    cases = [(stage, i, r) for stage in stages for i in args.setpoint_ms for r in args.rates]
    # each rig under each base, interleaved (the first is the ratio reference)
    rigs = [(rig, d) for rig in rigs for d in disturbances]
    results = []
    with Progress(transient=True, console=Console(stderr=True)) as progress:
        task = progress.add_task("free-running emulator", total=len(cases) * len(rigs) * args.repeats)
        for stage, setpoint_ms, rate in cases:
            runs = [[] for _ in rigs]
            for _ in range(args.repeats):
                for k, (rig, disturbance) in enumerate(rigs):
                    runs[k].append(runners[stage](rig, rate, args.seconds, setpoint_ms, disturbance))
                    progress.advance(task)
            reference = None
            for (rig, disturbance), rig_runs in zip(rigs, runs):
                median = statistics.median(r["speedup"] for r in rig_runs)
                reference = median if reference is None else reference
                results.append({
                    "stage": stage, "rig": rig.rig_id, "kind": rig.mechanism.kind, "disturbance": disturbance,
                    "imus": len(rig.imus), "actuators": len(rig.actuators),
                    "rate_hz": rate, "setpoint_ms": setpoint_ms,
                    "speedup_median": median,
                    "speedup_runs": [round(r["speedup"], 2) for r in rig_runs],
                    "speedup_cpu_median": statistics.median(r["speedup_cpu"] for r in rig_runs),
                    "ratio_to_first_rig": median / reference,
                    "us_per_sample_median": statistics.median(r["us_per_sample"] for r in rig_runs),
                    "samples_per_run": rig_runs[0]["samples"],
                    "target_speedup": TARGET_SPEEDUP if rig.mechanism.planar else TARGET_SPEEDUP_SPATIAL,
                })
    doc = {"benchmark": "emulator", "device_seconds_per_run": args.seconds,
           "repeats": args.repeats, "target_speedup": TARGET_SPEEDUP,
           "target_speedup_spatial_200hz": TARGET_SPEEDUP_SPATIAL, "results": results}
    if args.json:
        print(json.dumps(doc))
        return 0
    table = Table(title=f"emulator free-running, {args.seconds:g} device s per run, median of {args.repeats}")
    for col in ("stage", "rig", "rate", "setpoints every", "speed vs real time", "[process CPU]", "vs first rig",
                "µs per sample", "runs (range)"):
        table.add_column(col, justify="right")
    for r in results:
        table.add_row(r["stage"], r["rig"] + ("" if r["disturbance"] == "none" else f" ({r['disturbance']})"),
                      f"{r['rate_hz']:g} Hz", f"{r['setpoint_ms']:g} ms",
                      f"{r['speedup_median']:.1f}×", f"[{r['speedup_cpu_median']:.1f}×]", f"{r['ratio_to_first_rig']:.2f}",
                      f"{r['us_per_sample_median']:.1f}",
                      f"{min(r['speedup_runs']):g}–{max(r['speedup_runs']):g}")
    Console().print(table)
    return 0
