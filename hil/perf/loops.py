"""`hil perf loops`: the loop-closure solver warm-started along a trajectory, steps per second.

With a loop file for `--rig` (rigs/tripod_gimbal.toml): direct kinematics along a drive
motion through its [workspace] (every coordinate a sine), the actuators from the kind's inverse
kinematics; rows for the Python reference, the C fast form, the kind's whole step
(`solve_direct`: the C form, the conditioning check and the pose) and the kind's warm-started
inverse kinematics. Otherwise the workload is the planar 3-RPR of `--rig` written as links, pairs and circuits
(`hil.core.loops.examples`), direct kinematics at every sample of a smooth drive motion, each
step warm-started from the previous one (the tripod paper's scheme), to 1e-10 mm. Reported for
the Python reference (`hil.core.loops.closure`) and the C fast form (`hil.core.loops.fast`,
firmware_proto/loops), medians of `--repeat` runs, with the mean iterations per step and the
largest pose error against the dedicated kind's inverse kinematics (the check that both solved).
"""

from __future__ import annotations

import json
import os
import statistics
import time

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from hil.commands import _args
from hil.core.loops.examples import rpr3_model
from hil.core.loops.fast import FastLoops
from hil.core.kinematics.interface import DK_OK, check_session_kind, pose_from_edge, pose_to_edge
from hil.core.loops.motion import pose_of_transform
from hil.core.rig import resolve_rig
from hil.errors import HilError

TARGET_STEPS_PER_S = 20_000  # issue 13: loop solver warm-started along a trajectory, on the host


def _trajectory(rig, n: int) -> np.ndarray:
    ws = rig.workspace
    t = np.linspace(0.0, 2.0 * np.pi, n)
    mid = [sum(ws[k]) / 2 for k in ("x_mm", "y_mm", "gamma_deg")]
    half = [(ws[k][1] - ws[k][0]) / 2 * 0.8 for k in ("x_mm", "y_mm", "gamma_deg")]
    return np.column_stack([mid[0] + half[0] * np.sin(t), mid[1] + half[1] * np.sin(2 * t),
                            np.radians(mid[2] + half[2] * np.cos(t))])


def _run(solver, lengths, q0, model) -> tuple[float, float, np.ndarray]:
    q = q0
    iterations = 0
    platforms = np.empty((len(lengths), 3))
    start = time.perf_counter()
    for i, rho in enumerate(lengths):
        result = solver.direct(rho, q)
        q = result.q
        iterations += result.iterations
        t = model.platform_transform(q) if i % 97 == 0 else None
        if t is not None:
            platforms[i] = (t[0, 3], t[1, 3], np.arctan2(t[1, 0], t[0, 0]))
        else:
            platforms[i] = np.nan
    elapsed = time.perf_counter() - start
    return len(lengths) / elapsed, iterations / len(lengths), platforms


def _drive_motion(rig, n: int) -> np.ndarray:
    """A smooth drive motion through a spatial or planar [workspace]: every coordinate a sine
    over 0.8 of its half-range about the centre, at 1, 2, 3, ... cycles (internal units)."""
    mech = rig.mechanism
    t = np.linspace(0.0, 2.0 * np.pi, n)
    edge = np.empty((n, len(mech.pose_coordinates)))
    for k, c in enumerate(mech.pose_coordinates):
        lo, hi = rig.workspace[c.edge_name]
        edge[:, k] = (lo + hi) / 2 + 0.8 * (hi - lo) / 2 * np.sin((k + 1) * t + 0.3 * k)
    return pose_from_edge(mech, edge)


def _loop_file_rows(mech, acts, q0, n_ref: int, poses) -> dict:
    """Per form: (steps/s, iterations per step, largest pose error mm) of direct kinematics along
    `acts`, each step warm-started from the previous; angles count times the length scale."""
    model = mech.loops.model
    scale = np.where([c.angular for c in mech.pose_coordinates], model.length_scale, 1.0)
    fast = FastLoops(model)
    out = {}
    forms = (("reference", lambda a, q: model.direct(a, q), n_ref),
             ("fast", lambda a, q: fast.direct(a, q), len(acts)),
             ("kind", lambda a, q: mech.solve_direct(a, q), len(acts)))
    for name, step, n in forms:
        q, iterations = q0, 0
        qs = []
        start = time.perf_counter()
        for a in acts[:n]:
            result = step(a, q)
            q = result.q
            iterations += result.iterations
            qs.append(q)
        rate = n / (time.perf_counter() - start)
        got = np.array([pose_of_transform(model.platform_transform(q), mech.loops.pose_form) for q in qs[::97]])
        err = float(np.max(np.abs(got - poses[:n][::97]) * scale))
        out[name] = (rate, iterations / n, err)
    q, prev = q0, poses[0]
    start = time.perf_counter()
    for pose in poses[:n_ref * 4]:
        q = mech.solve_inverse(pose, q, prev).q
        prev = pose
    out["inverse"] = (min(n_ref * 4, len(poses)) / (time.perf_counter() - start), float("nan"), float("nan"))
    return out


def _run_loop_file(rig, args) -> int:
    mech = rig.mechanism
    if not rig.workspace:
        raise HilError(f"--rig {args.rig}: the rig has no [workspace]: the benchmark's drive motion spans it")
    poses = _drive_motion(rig, args.steps)
    # the actuators of the motion by the kind's inverse kinematics, warm-started along it
    acts = np.empty((len(poses), len(mech.actuators)))
    q, prev = mech.home_q, mech.home_pose
    for i, pose in enumerate(poses):
        step = mech.solve_inverse(pose, q, prev)
        if step.status != DK_OK:
            raise HilError(f"--rig {args.rig}: the drive motion leaves the mechanism's reach at sample {i} "
                           f"({', '.join(f'{v:g}' for v in pose_to_edge(mech, pose))}); narrow the [workspace]")
        acts[i], q, prev = step.actuators, step.q, pose
    q0 = mech.solve_inverse(poses[0]).q
    n_ref = max(50, args.steps // 20)
    rows: dict[str, list] = {}
    with Progress(TextColumn("[bold]loops"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  transient=True, console=Console(stderr=True)) as progress:
        task = progress.add_task("runs", total=args.repeat)
        for _ in range(args.repeat):
            for name, row in _loop_file_rows(mech, acts, q0, n_ref, poses).items():
                rows.setdefault(name, []).append(row)
            progress.advance(task)
    med = {name: statistics.median(r[0] for r in runs) for name, runs in rows.items()}
    model = mech.loops.model
    report = {
        "benchmark": "loops", "rig": rig.rig_id, "steps": args.steps, "repeat": args.repeat,
        "load_average": os.getloadavg()[0], "variables": len(model.variable_names), "circuits": len(model.circuits),
        "reference_steps_per_s": med["reference"], "fast_steps_per_s": med["fast"],
        "kind_steps_per_s": med["kind"], "inverse_steps_per_s": med["inverse"],
        "fast_over_reference": med["fast"] / med["reference"],
        "iterations_per_step": {k: rows[k][-1][1] for k in ("reference", "fast", "kind")},
        "max_pose_error_mm": {k: max(r[2] for r in rows[k]) for k in ("reference", "fast", "kind")},
        "target_steps_per_s": TARGET_STEPS_PER_S,
    }
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"hil perf loops ({rig.rig_id}: {report['variables']} pair variables, {report['circuits']} circuits; "
          f"{args.steps} warm-started steps of a drive motion, median of {args.repeat}, "
          f"load average {report['load_average']:.1f})")
    labels = {"reference": "Python reference (closure.solve)", "fast": "C fast form (FastLoops.direct)",
              "kind": "the kind's step (solve_direct)"}
    for name, label in labels.items():
        print(f"  {label:<34}{med[name]:>10,.0f} steps/s  {report['iterations_per_step'][name]:.2f} iterations/step"
              f"  max pose error {report['max_pose_error_mm'][name]:.1e} mm")
    print(f"  {'inverse kinematics (solve_inverse)':<34}{med['inverse']:>10,.0f} steps/s")
    print(f"  fast / reference {report['fast_over_reference']:.0f}x (target ≥ {TARGET_STEPS_PER_S:,} steps/s)")
    return 0


def run(args) -> int:
    rig = resolve_rig(args.rig)
    mech = rig.mechanism
    if hasattr(mech, "solve_direct") and hasattr(mech, "loops"):
        return _run_loop_file(rig, args)  # a loop file: its own links, pairs and circuits
    check_session_kind(rig.mechanism, args.rig)
    geometry = [np.asarray(getattr(mech, k, ()), dtype=float) for k in ("base_joints_mm", "platform_joints_mm")]
    if not (mech.planar and len(mech.actuators) == 3 and all(g.shape == (3, 2) for g in geometry)):
        raise HilError(f"--rig {args.rig}: the loop benchmark writes a planar three-leg RPR rig as loops; "
                       f"this rig is a {mech.kind}")
    if not rig.workspace:
        raise HilError(f"--rig {args.rig}: the rig has no [workspace]: the benchmark's trajectory spans it")
    poses = _trajectory(rig, args.steps)
    lengths = mech.inverse(poses).actuators
    model = rpr3_model(*geometry, poses[0])
    fast = FastLoops(model)
    rows = {"reference": [], "fast": []}
    iterations, worst = {}, {}
    for _ in range(args.repeat):
        for name, solver in (("reference", model), ("fast", fast)):
            n = max(50, args.steps // 20) if name == "reference" else args.steps
            rate, iters, platforms = _run(solver, lengths[:n], model.initial, model)
            rows[name].append(rate)
            iterations[name] = iters
            seen = ~np.isnan(platforms[:, 0])
            err = np.abs(platforms[seen] - poses[:n][seen])
            worst[name] = float(max(err[:, :2].max(), (err[:, 2] * 60.0).max()))
    report = {
        "benchmark": "loops", "rig": rig.rig_id, "steps": args.steps, "repeat": args.repeat,
        "load_average": os.getloadavg()[0],
        "reference_steps_per_s": statistics.median(rows["reference"]),
        "fast_steps_per_s": statistics.median(rows["fast"]),
        "fast_over_reference": statistics.median(rows["fast"]) / statistics.median(rows["reference"]),
        "iterations_per_step": iterations, "max_pose_error_mm": worst,
        "target_steps_per_s": TARGET_STEPS_PER_S,
    }
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"hil perf loops ({rig.rig_id} as loops, {args.steps} warm-started steps, median of {args.repeat}, "
              f"load average {report['load_average']:.1f})")
        for name in ("reference", "fast"):
            print(f"  {name:<10}{report[name + '_steps_per_s']:>12,.0f} steps/s  {iterations[name]:.2f} iterations/step"
                  f"  max pose error {worst[name]:.1e} mm")
        print(f"  fast / reference {report['fast_over_reference']:.0f}x (target ≥ {TARGET_STEPS_PER_S:,} steps/s)")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("loops", help="loop-closure solver warm-started along a trajectory (steps/s)",
                              description=__doc__.splitlines()[0])
    p.add_argument("--rig", default="planar_3rpr_paper",
                   help="a planar 3-RPR rig (its geometry becomes loops) or a loop file (tripod_gimbal: its drive motion)")
    p.add_argument("--steps", type=_args.count, default=20_000, help="trajectory samples per run")
    p.add_argument("--repeat", type=_args.count, default=5)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)
