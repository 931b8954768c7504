"""`hil bench calibration`: `hil calibrate` on emulated sessions of the paper's bench, against
the emulator's true geometry (issue 15, item 7).

For each seed: a session along the calibration trajectory (`--trajectory calibration`,
`--duration` at `--rate`) and a held-out session in the paper's workspace (14 s random
trajectory at 57.85 Hz, the demo's), both of the one emulated bench (the rig's geometry seed);
the calibration of the first with every parameter free (or `--fix`), timed; then each joint's
distance to the emulator's true joint (`EmulatedDevice.truth`), the zeros against the true ones
(`EmulatedDevice.pots`), and NR's median errors on the held-out session with the nominal and
the calibrated rig. Sessions the machine's load breaks (a command timeout) are counted and left
out, never retried silently.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import numpy as np

from hil.commands import _args
from hil.commands.calibrate import nr_errors, nr_summary, pot_lengths, truth_poses
from hil.core.calibrated_rig import calibrated_rig_text
from hil.core.calibration import CalibrationError, calibrate, check_fixed, joint_fields, parameter_names
from hil.core.kinematics.interface import pose_names
from hil.core.rig import loads_rig, resolve_rig
from hil.core.trajectory import trajectory_from_spec
from hil.devices.emulator.device import EmulatedDevice, EmulatorConfig
from hil.devices.urls.devices import local_device_url
from hil.errors import HilError
from hil.host.replay import replay_session
from hil.host.session import SessionConfig, SessionRunner

HELD_S, HELD_RATE_HZ = 14.0, 57.85
HELD_SEED_OFFSET = 100  # the held-out session's seed: another trajectory, another noise
SPEED = 6.0  # emulated time over wall time: at 200 Hz the host keeps up (at 12 the device ran ahead of it)


def _record(rig, path: Path, spec: str, duration_s: float, rate_hz: float, seed: int) -> Path:
    SessionRunner(SessionConfig(rig=rig, trajectory=trajectory_from_spec(rig, spec, duration_s, seed), out=path,
                                rate_hz=rate_hz, trajectory_spec=spec,
                                port=local_device_url(rig, EmulatorConfig.for_rig(rig, seed=seed), speed=SPEED)),
                  progress=False).run()
    return path


def _one(rig, seed: int, work: Path, duration_s: float, rate_hz: float, fixed) -> dict:
    cal_path = _record(rig, work / f"cal{seed}.mcap", "calibration", duration_s, rate_hz, seed)
    held_path = _record(rig, work / f"held{seed}.mcap", "random", HELD_S, HELD_RATE_HZ, seed + HELD_SEED_OFFSET)
    replayed = replay_session(cal_path, truth="simulation", label="calibration")
    measured, poses = pot_lengths(rig, replayed, cal_path), truth_poses(rig, replayed, cal_path)
    start = time.perf_counter()
    cal = calibrate(rig.mechanism, poses, measured, [a.min_length_mm for a in rig.actuators], fixed=fixed)
    fit_s = time.perf_counter() - start
    calibrated = loads_rig(calibrated_rig_text(rig, cal, note="hil bench calibration"), "<calibrated>")
    device = EmulatedDevice(rig, EmulatorConfig.for_rig(rig, seed=seed))
    joints = {f: np.linalg.norm(np.asarray(getattr(cal.geometry, f)) - np.asarray(getattr(device.truth, f)),
                                axis=-1).ravel().tolist() for f in joint_fields(rig.mechanism)}
    held = replay_session(held_path, truth="simulation", label="held-out")
    names = pose_names(rig.mechanism)
    for p in (cal_path, held_path):
        p.unlink()
    return {"seed": seed, "samples": cal.samples, "readings_fitted": cal.readings_fitted, "condition": cal.condition,
            "fit_s": fit_s, "joint_error_mm": joints,
            "max_joint_error_mm": max(max(v) for v in joints.values()),
            "offset_mm": cal.offset_mm.tolist(), "true_offset_mm": device.pots.offset_mm.tolist(),
            "gain": cal.gain.tolist(), "true_gain": device.pots.gain_error.tolist(),
            "backlash_mm": cal.backlash_mm.tolist(), "rms_after_mm": cal.rms_after_mm.tolist(),
            "max_std_joint_mm": float(max(s for p, s in zip(cal.parameters, cal.std) if p.unit == "mm"
                                          and not p.name.startswith(("offset", "backlash")))),
            "held_nominal": nr_summary(nr_errors(rig, held), names),
            "held_calibrated": nr_summary(nr_errors(calibrated, held), names)}


def run(args) -> int:
    from rich.console import Console
    from rich.progress import Progress

    console = Console(stderr=True)
    rig = resolve_rig(args.rig)
    check_fixed(parameter_names(rig.mechanism, len(rig.actuators)), args.fix or ())  # before minutes of sessions
    results, failed, seeds = [], [], list(range(1, args.seeds + 1))
    with tempfile.TemporaryDirectory(prefix="hil-bench-calibration-") as tmp, Progress(console=console) as progress:
        task = progress.add_task(f"{len(seeds)} calibration and held-out sessions", total=len(seeds))
        for seed in seeds:
            try:
                results.append(_one(rig, seed, Path(tmp), args.duration, args.rate, tuple(args.fix or ())))
            except CalibrationError as exc:
                failed.append({"seed": seed, "error": f"calibration refused: {exc}"})
            except HilError as exc:
                failed.append({"seed": seed, "error": str(exc)})
            progress.advance(task)
    doc = {"rig": rig.source_path, "duration_s": args.duration, "rate_hz": args.rate, "fixed": args.fix or [],
           "seeds": results, "failed": failed}
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    names = pose_names(rig.mechanism)
    print(f"| seed | readings fitted | condition | fit, s | joints: distance to the true ones, mm (max) | "
          f"zeros − true, mm | NR held-out median {' / '.join(names)}, nominal → calibrated |")
    print("|---|---|---|---|---|---|---|")
    for r in results:
        joints = " / ".join(" ".join(f"{v:.3f}" for v in vals) for vals in r["joint_error_mm"].values())
        zeros = " ".join(f"{a - b:+.3f}" for a, b in zip(r["offset_mm"], r["true_offset_mm"]))
        nominal = " / ".join(f"{r['held_nominal'][n]['median']:+.2f}" for n in names)
        after = " / ".join(f"{r['held_calibrated'][n]['median']:+.2f}" for n in names)
        print(f"| {r['seed']} | {r['readings_fitted']} of {r['samples'] * len(rig.actuators)} | {r['condition']:.0f} | "
              f"{r['fit_s']:.1f} | {joints} ({r['max_joint_error_mm']:.3f}) | {zeros} | {nominal} → {after} |")
    if results:
        worst = max(r["max_joint_error_mm"] for r in results)
        print(f"\nworst joint over {len(results)} seeds: {worst:.3f} mm; median fit {np.median([r['fit_s'] for r in results]):.1f} s")
    for f in failed:
        print(f"seed {f['seed']} left out: {f['error']}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("calibration", help="hil calibrate on emulated sessions against the emulator's true "
                                                  "geometry, over seeds")
    p.add_argument("--rig", default="planar_3rpr_paper", help="rig file or name (default planar_3rpr_paper)")
    p.add_argument("--seeds", type=_args.integer("", 1, 100), default=4, help="sessions, seeds 1..N (default 4)")
    p.add_argument("--duration", type=_args.number("s", 2.0, 3600.0), default=240.0,
                   help="the calibration session's length (default 240 s)")
    p.add_argument("--rate", type=_args.number("Hz", 1.0, 1000.0), default=200.0,
                   help="the calibration session's sample rate (default 200 Hz)")
    p.add_argument("--fix", action="append", metavar="PARAM", help="hold a parameter or group, as hil calibrate --fix")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.set_defaults(func=run)
