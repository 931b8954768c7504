"""`hil perf loops`: the loop-closure solver warm-started along a trajectory, steps per second.

The workload: the planar 3-RPR of `--rig` written as links, pairs and circuits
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

from hil.commands import _args
from hil.core.loops.examples import rpr3_model
from hil.core.loops.fast import FastLoops
from hil.core.kinematics.interface import check_session_kind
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


def run(args) -> int:
    rig = resolve_rig(args.rig)
    check_session_kind(rig.mechanism, args.rig)
    mech = rig.mechanism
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
    p.add_argument("--rig", default="planar_3rpr_paper", help="a planar 3-RPR rig (its geometry becomes loops)")
    p.add_argument("--steps", type=_args.count, default=20_000, help="trajectory samples per run")
    p.add_argument("--repeat", type=_args.count, default=5)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)
