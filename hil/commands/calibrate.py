"""`hil calibrate SESSION.mcap --rig R --out calibrated.toml`: kinematic calibration.

From a session with ground truth (simulation truth, the recorded camera frames or --video)
and potentiometer readings, estimate the joint positions and each potentiometer's zero,
slope and play by Levenberg–Marquardt (hil.core.calibration), print them with their
uncertainties and the length residuals before and after, and write a rig file with the
calibrated values (hil.core.calibrated_rig) that every command accepts. `--check HELD.mcap`
evaluates Newton–Raphson with the nominal and the calibrated rig on another session (the
same bench, another trajectory): the honest test of a calibration.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from hil.core.calibrated_rig import calibrated_rig_text
from hil.core.calibration import CalibrationError, calibrate
from hil.core.estimation.config import EstimatorConfig
from hil.core.kinematics.interface import pose_from_edge, pose_names
from hil.core.rig import loads_rig, pot_to_length_mm, resolve_rig
from hil.host.outputs import check_output_file
from hil.host.replay import replay_session
from hil.host.replay_estimators import run_estimators


def pot_lengths(rig, result, path) -> np.ndarray:
    raw = np.asarray(result.samples.pot_raw)
    if raw.ndim != 2 or raw.shape[1] != len(rig.actuators):
        raise CalibrationError(f"{path}: the recording has {raw.shape[-1] if raw.ndim == 2 else 0} potentiometers, "
                               f"rig {rig.rig_id!r} {len(rig.actuators)} actuators")
    if raw.size == 0 or not np.any(raw):
        raise CalibrationError(f"{path}: no potentiometer readings (every count is 0: the session did not read the pots)")
    return pot_to_length_mm(rig, raw)


def truth_poses(rig, result, path) -> np.ndarray:
    pose = pose_from_edge(rig.mechanism, np.asarray(result.session.truth_pose, dtype=float))
    if not np.any(np.all(np.isfinite(pose), axis=1)):
        raise CalibrationError(f"{path}: no sample has ground truth")
    return pose


def nr_errors(rig, result) -> np.ndarray:
    """NR pose errors (N, n_pose, edge units) of a replayed session evaluated with `rig`."""
    run = run_estimators(rig, EstimatorConfig.for_rig(rig), result.samples)
    return run.poses["nr"] - result.session.truth_pose


def nr_summary(errors: np.ndarray, names) -> dict:
    out = {}
    for k, name in enumerate(names):
        e = errors[:, k][np.isfinite(errors[:, k])]
        out[name] = {"median": float(np.median(e)) if e.size else None,
                     "p0_35": float(np.percentile(e, 0.35)) if e.size else None,
                     "p99_65": float(np.percentile(e, 99.65)) if e.size else None, "n": int(e.size)}
    return out


def run(args) -> int:
    from rich.console import Console
    from rich.table import Table

    console = Console(stderr=True)
    start = time.perf_counter()
    rig = resolve_rig(args.rig)
    out = check_output_file(args.out, replace=args.force, hint="give --force to replace it")
    report = check_output_file(args.report, replace=args.force, hint="give --force to replace it") if args.report else None
    if args.check is not None and not Path(args.check).exists():
        raise CalibrationError(f"--check {args.check}: no such file")
    held = None
    if args.check is not None:
        # first: a held-out session that cannot be replayed is refused before the calibration's
        # minutes, not after them. Its own ground truth: --video belongs to SESSION, and a --truth
        # of frames or video must not refuse a check session that has only simulation truth.
        with console.status(f"replaying {args.check}, the held-out session"):
            held = replay_session(args.check, video=None, truth="simulation" if args.truth == "simulation" else "auto",
                                  label="check", console=console)
    with console.status(f"replaying {args.session} for its ground truth"):
        result = replay_session(args.session, video=args.video, truth=args.truth, label="calibration", console=console)
    if result.session.truth_pose.shape[1] != len(rig.mechanism.pose_coordinates):
        raise CalibrationError(f"{args.session}: recorded with a {result.session.truth_pose.shape[1]}-coordinate pose, "
                               f"rig {rig.rig_id!r} is a {rig.mechanism.kind} mechanism")
    measured = pot_lengths(rig, result, args.session)
    poses = truth_poses(rig, result, args.session)
    try:
        cal = calibrate(rig.mechanism, poses, measured, [a.min_length_mm for a in rig.actuators],
                        fixed=tuple(args.fix or ()), backlash=not args.no_backlash)
    except CalibrationError as exc:
        raise CalibrationError(f"{args.session}: {exc}; no file written") from None
    note = (f"Calibrated by `hil calibrate` from {args.session} ({cal.samples} samples, ground truth: "
            f"{result.session.ground_truth_kind}) starting from {rig.source_path}.\n"
            "Joint coordinates and each actuator's potentiometer mapping (min_length_mm, stroke_mm) "
            "are the calibrated ones;\nbacklash (mm, not in the rig format): "
            + ", ".join(f"{a.name} {b:.3f}" for a, b in zip(rig.actuators, cal.backlash_mm)))
    text = calibrated_rig_text(rig, cal, note=note)
    calibrated = loads_rig(text, str(out))

    table = Table(title=f"kinematic calibration: {cal.samples} samples ({cal.readings_fitted} of their "
                        f"{cal.samples * len(rig.actuators)} readings fitted), {len(cal.parameters)} parameters, "
                        f"condition {cal.condition:.3g}, {cal.iterations} evaluations")
    for col in ("parameter", "nominal", "estimate", "± 1σ", "change"):
        table.add_column(col, justify="left" if col == "parameter" else "right")
    for row in cal.table():
        unit = f" {row['unit']}" if row["unit"] else ""
        table.add_row(row["parameter"], f"{row['nominal']:.4f}", f"{row['estimate']:.4f}{unit}", f"{row['std']:.4f}",
                      f"{row['change']:+.4f}")
    console.print(table)
    if cal.fixed:
        console.print(f"held at nominal: {', '.join(cal.fixed)}")
    console.print("length residual rms / mm, nominal → calibrated: " + ", ".join(
        f"{a.name} {b:.3f} → {c:.3f}" for a, b, c in zip(rig.actuators, cal.rms_before_mm, cal.rms_after_mm)))
    doc = {"session": str(args.session), "rig": rig.source_path, "out": str(out), "samples": cal.samples,
           "readings_fitted": cal.readings_fitted,
           "condition": cal.condition, "parameters": cal.table(), "fixed": list(cal.fixed),
           "backlash_mm": cal.backlash_mm.tolist(), "rms_before_mm": cal.rms_before_mm.tolist(),
           "rms_after_mm": cal.rms_after_mm.tolist()}
    if held is not None:
        with console.status(f"evaluating NR on {args.check} with the nominal and the calibrated rig"):
            names = pose_names(rig.mechanism)
            before = nr_summary(nr_errors(rig, held), names)
            after = nr_summary(nr_errors(calibrated, held), names)
        doc["check"] = {"session": str(args.check), "nominal": before, "calibrated": after}
        console.print(f"NR on {args.check} (median, 99.3 % range), nominal → calibrated:")
        for name in names:
            b, a = before[name], after[name]
            console.print(f"  {name}: {b['median']:+.3f} [{b['p0_35']:.2f}, {b['p99_65']:.2f}] → "
                          f"{a['median']:+.3f} [{a['p0_35']:.2f}, {a['p99_65']:.2f}]")
    out.write_text(text, encoding="utf-8")
    if report is not None:
        report.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    console.print(f"calibrated in {time.perf_counter() - start:.1f} s")
    print(f"rig: {out}")
    if report is not None:
        print(f"report: {report}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("calibrate", help="estimate joint positions and potentiometer calibration from a "
                                                "session with ground truth; writes a calibrated rig file")
    p.add_argument("session", type=Path, metavar="SESSION.mcap")
    p.add_argument("--rig", required=True, help="the rig file (or name in rigs/) to start from: the nominal bench")
    p.add_argument("--out", type=Path, required=True, metavar="CALIBRATED.toml", help="the calibrated rig file to write")
    p.add_argument("--truth", choices=("auto", "video", "frames", "simulation"), default="auto",
                   help="ground-truth source; auto = video if given, else recorded frames, else simulation truth")
    p.add_argument("--video", type=Path, metavar="VIDEO", help="camera video of the session (optical ground truth)")
    p.add_argument("--fix", action="append", metavar="PARAM",
                   help="hold a parameter (or a group: base_joints_mm[1], offset, gain, backlash) at its nominal "
                        "value; repeat for several")
    p.add_argument("--no-backlash", action="store_true", help="do not estimate the potentiometers' play")
    p.add_argument("--check", type=Path, metavar="HELD.mcap",
                   help="another session of the same bench: NR errors there with the nominal and the calibrated rig")
    p.add_argument("--report", type=Path, metavar="CAL.json", help="also write the parameters and residuals as JSON")
    p.add_argument("--force", action="store_true", help="replace --out / --report if they exist")
    p.set_defaults(func=run)
