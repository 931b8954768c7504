"""`hil dyn forces`: the actuator forces (3-RPS, N) or torques (3-RRS, N·m) a trajectory needs,
from the Lagrangian dynamics of dynamics-3rps-3rrs (hil/core/dynamics), written as CSV with a
plot in the style of the paper's Figs. 4-6 beside it."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from hil.commands import _args
from hil.core.dynamics.inverse import DynamicsError, actuator_forces, check_masses, full_motion
from hil.core.dynamics.trajectories import TRAJECTORIES, cone, ellipse
from hil.core.kinematics import MECHANISM_KINDS
from hil.core.kinematics.interface import pose_from_edge, pose_names, pose_to_edge
from hil.core.rig import resolve_rig
from hil.host.outputs import check_output_file
from hil.report.forces_figure import forces_png

DURATION_S = _args.number("seconds", 0.0, 3600.0, lo_open=True)
RATE_HZ = _args.number("Hz", 0.0, 10000.0, lo_open=True)
MASS_KG = _args.number("kg", -1e6, 1e6)
Z_MM = _args.number("mm", -1e5, 1e5)
# Samples a trajectory may have: an hour at 10 kHz would need 3 GB of temporaries.
MAX_SAMPLES = 2_000_000


def _limits(rig):
    limits = getattr(rig.mechanism, "actuator_limits", None)
    return limits(rig) if limits is not None else rig.length_limits_mm()


def _edge(mech, k, v):
    return (math.degrees(v), "°") if mech.actuators[k].kind == "rotary" else (v, " mm")


def _check_reachable(rig, t, pose, values):
    """Refuse the trajectory at its first sample the mechanism cannot assemble or that needs an
    actuator beyond its range (before anything is written)."""
    mech = rig.mechanism
    ik_ok = mech.inverse(pose).reachable & np.all(np.isfinite(pose), axis=-1)
    lim = _limits(rig)
    inside = (values >= lim[:, 0]) & (values <= lim[:, 1])
    bad = ~ik_ok | ~np.all(inside, axis=-1)
    if not bad.any():
        return
    i = int(np.flatnonzero(bad)[0])
    if not ik_ok[i]:
        raise DynamicsError(f"--trajectory: sample {i} (t = {t[i]:.4f} s) is outside the workspace: the {mech.kind} "
                            "cannot assemble it")
    k = int(np.flatnonzero(~inside[i])[0])
    v, unit = _edge(mech, k, values[i, k])
    lo, _ = _edge(mech, k, lim[k, 0])
    hi, _ = _edge(mech, k, lim[k, 1])
    raise DynamicsError(f"--trajectory: sample {i} (t = {t[i]:.4f} s) needs {rig.actuators[k].name} at {v:.3f}{unit}, "
                        f"outside its range [{lo:g}, {hi:g}]{unit}")


def _trajectory(rig, args):
    """(t, s, ṡ, s̈, z_mm or None) of --trajectory on the rig."""
    mech = rig.mechanism
    ws = rig.workspace or {}
    if args.trajectory == "ellipse":
        if args.z_mm is not None:
            raise DynamicsError("--z-mm: only for --trajectory cone (the ellipse fills the rig's [workspace])")
        names = pose_names(mech)
        missing = [n for n in names if n not in ws]
        if missing:
            raise DynamicsError(f"--trajectory ellipse: {rig.source_path} has no [workspace] {missing[0]} to fill")
        idx = list(mech.independent)
        lo = pose_from_edge(mech, [ws[n][0] for n in names])[idx]
        hi = pose_from_edge(mech, [ws[n][1] for n in names])[idx]
        return (*ellipse(mech, args.duration, args.rate, lo, hi), None)
    if getattr(mech, "pose_from_normal", None) is None:
        raise DynamicsError(f"--trajectory cone: the {mech.kind} kind has no platform normal to sweep "
                            "(give --trajectory ellipse)")
    z = args.z_mm
    if z is None:
        if "z_mm" not in ws:
            raise DynamicsError(f"--z-mm: missing, and {rig.source_path} has no [workspace] z_mm to take the centre of")
        z = sum(ws["z_mm"]) / 2
    return (*cone(mech, args.duration, args.rate, z), z)


def cmd_forces(args) -> int:
    rig = resolve_rig(args.rig)
    mech = rig.mechanism
    if "dynamics" not in getattr(mech, "capabilities", ()):
        # a kind may compute its capabilities per rig (a property on the class): not listed then
        having = sorted(k for k, cls in MECHANISM_KINDS.items()
                        if isinstance(caps := getattr(cls, "capabilities", ()), (frozenset, set, tuple)) and "dynamics" in caps)
        # and kinds whose rig file switches the model on (`dynamics_switch`: the keys it needs)
        having += sorted(f"{k} where the rig file gives {', '.join(cls.dynamics_switch)}"
                         for k, cls in MECHANISM_KINDS.items() if getattr(cls, "dynamics_switch", None))
        raise DynamicsError(f"--rig: the {mech.kind} kind has no dynamics model (kinds with one: {', '.join(having)})")
    if args.masses is not None:
        masses = check_masses(args.masses, "--masses")
    elif mech.masses_kg is not None:
        masses = check_masses(mech.masses_kg, f"{rig.source_path}: [mechanism] masses")
    else:
        raise DynamicsError(f"--masses: missing, and {rig.source_path} gives no masses in [mechanism]")
    if args.duration * args.rate > MAX_SAMPLES:
        raise DynamicsError(f"--duration {args.duration:g} s at --rate {args.rate:g} Hz is over {MAX_SAMPLES} samples")
    out = check_output_file(args.out, replace=args.force, hint="give --force to replace it")
    plot = check_output_file(out.with_suffix(".png"), replace=args.force, hint="give --force to replace it")
    if out.suffix.lower() != ".csv":
        raise DynamicsError(f"--out {out}: expected a .csv file (the plot goes beside it as .png)")
    t, s, sd, sdd, z = _trajectory(rig, args)
    pose, _, _ = full_motion(mech, s, sd, sdd)
    values = mech.inverse(pose).actuators
    _check_reachable(rig, t, pose, values)
    forces = actuator_forces(mech, masses, s, sd, sdd, rig.gravity_base)
    what, unit = mech.generalised_force
    limit = mech.actuator_limit
    names = [a.name for a in rig.actuators]
    rotary = [a.kind == "rotary" for a in mech.actuators]
    shown = np.where(rotary, np.degrees(values), values)
    value_unit = "deg" if all(rotary) else "mm"
    edge = pose_to_edge(mech, pose)
    header = (["t_s"] + list(pose_names(mech)) + [f"{n}_{value_unit}" for n in names]
              + [f"{n}_{what}_{'Nm' if unit == 'N·m' else 'N'}" for n in names] + ["saturated"])
    saturated = np.any(np.abs(forces) > limit, axis=1) if limit is not None else np.zeros(len(t), dtype=bool)
    rows = np.column_stack([t, edge, shown, forces])
    lines = [",".join(header)] + [",".join(f"{v:.9g}" for v in row) + f",{int(sat)}" for row, sat in zip(rows, saturated)]
    png = forces_png(t, shown, f"{'knee angle' if all(rotary) else 'leg length'} [{value_unit}]", forces,
                     f"{what} [{unit}]", names, limit,
                     f"{rig.rig_id}: {args.trajectory}, {args.duration:g} s, M {masses[0]:g}, m1 {masses[1]:g}, "
                     f"m2 {masses[2]:g} kg")
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    plot.write_bytes(png)
    peak = np.max(np.abs(forces), axis=0)
    summary = {"rig": rig.rig_id, "trajectory": args.trajectory, "duration_s": args.duration, "samples": len(t),
               "masses_kg": dict(zip(("M", "m1", "m2"), masses)), "z_mm": z,
               f"peak_{what}_{'Nm' if unit == 'N·m' else 'N'}": dict(zip(names, [round(float(v), 6) for v in peak])),
               "limit": limit, "saturated_samples": int(saturated.sum()), "csv": str(out), "plot": str(plot)}
    print(json.dumps(summary, indent=2))
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("dyn", help="dynamics: the actuator forces a trajectory needs (3-RPS, 3-RRS, 3-RPR)")
    sub = p.add_subparsers(dest="dyn_command", metavar="forces")
    sub.required = True
    f = sub.add_parser("forces", help="actuator forces / torques along a trajectory (CSV and a PNG plot beside it)")
    f.add_argument("--rig", required=True,
                   help="rig file or name in rigs/ (e.g. rps3_bench, rrs3_bench, planar_3rpr_paper_dynamics)")
    f.add_argument("--trajectory", required=True, choices=TRAJECTORIES,
                   help="cone: the paper's normal k = (0.5 cos a, 0.5 sin a, √0.75), a from 0 to π; "
                        "ellipse: one lap through the [workspace] box of the free coordinates (any kind)")
    f.add_argument("--duration", required=True, type=DURATION_S, help="seconds for the sweep (paper: 12 and 1.2)")
    f.add_argument("--masses", nargs=3, type=MASS_KG, metavar=("M", "M1", "M2"),
                   help="platform, link 1 and link 2 masses, kg (default: the rig's [mechanism] masses)")
    f.add_argument("--rate", type=RATE_HZ, default=200.0, help="samples per second (default 200)")
    f.add_argument("--z-mm", type=Z_MM, default=None,
                   help="cone: the platform height, mm (default: the workspace centre)")
    f.add_argument("--out", required=True, help="CSV file to write (the plot goes beside it, .png)")
    f.add_argument("--force", action="store_true", help="replace --out and its plot if they exist")
    f.set_defaults(func=cmd_forces)
