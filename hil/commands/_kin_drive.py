"""`hil kin drive`: direct kinematics along a drive motion of a rig's actuators, warm-started
step by step, written as CSV with a plot beside it in the style of the tripod paper's Figs. 2-3
(hil.core.drive, hil.report.drive_figure). Registered by hil/commands/kin.py."""

from __future__ import annotations

import json
import math

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from hil.commands import _args
from hil.core.drive import drive_actuators, home_pose, solve_along
from hil.core.kinematics.interface import DK_NOT_CONVERGED, DK_OK, DK_SINGULAR, pose_names, pose_to_edge
from hil.core.rig import resolve_rig
from hil.errors import HilError
from hil.host.outputs import check_output_file
from hil.report.drive_figure import drive_png

DURATION_S = _args.number("seconds", 0.0, 3600.0, lo_open=True)
RATE_HZ = _args.number("Hz", 0.0, 10000.0, lo_open=True)
AMPLITUDE = _args.number("", 0.0, 0.5, lo_open=True)  # a fraction of each stroke
ITERATIONS = _args.integer("", 1, 1000)
MAX_SAMPLES = 1_000_000


class DriveError(HilError):
    """A drive motion that cannot be run (names the option and the problem)."""


def _limits(rig):
    limits = getattr(rig.mechanism, "actuator_limits", None)
    return limits(rig) if limits is not None else rig.length_limits_mm()


def cmd_drive(args) -> int:
    rig = resolve_rig(args.rig)
    mech = rig.mechanism
    n_act = len(mech.actuators)
    if not 1 <= args.alternate <= n_act:
        raise DriveError(f"--alternate {args.alternate}: rig {rig.rig_id!r} has actuators 1..{n_act} "
                         f"({' '.join(a.name for a in rig.actuators)})")
    if args.duration * args.rate > MAX_SAMPLES:
        raise DriveError(f"--duration {args.duration:g} s at --rate {args.rate:g} Hz is over {MAX_SAMPLES} samples")
    if getattr(mech, "home_pose", None) is None and not rig.workspace:
        raise DriveError(f"--rig {args.rig}: the rig has no [workspace]: the drive motion starts at its centre")
    out = check_output_file(args.out, replace=args.force, hint="give --force to replace it")
    if out.suffix.lower() != ".csv":
        raise DriveError(f"--out {out}: expected a .csv file (the plot goes beside it as .png)")
    plot = check_output_file(out.with_suffix(".png"), replace=args.force, hint="give --force to replace it")
    start = home_pose(rig)
    ik = mech.inverse(start)
    if not bool(ik.reachable):
        raise DriveError(f"--rig {args.rig}: the drive motion's start pose does not assemble")
    lim = _limits(rig)
    strokes = lim[:, 1] - lim[:, 0]
    n = max(2, int(round(args.duration * args.rate)) + 1)
    t = np.linspace(0.0, args.duration, n)
    acts = drive_actuators(ik.actuators, strokes, t, args.amplitude, args.alternate - 1)
    over = (acts < lim[:, 0]) | (acts > lim[:, 1])
    if over.any():
        i, k = (int(v[0]) for v in np.nonzero(over))
        rotary = mech.actuators[k].kind == "rotary"
        value, lo, hi = ((math.degrees(v) for v in (acts[i, k], *lim[k])) if rotary else (acts[i, k], *lim[k]))
        unit = "°" if rotary else " mm"
        raise DriveError(f"--amplitude {args.amplitude:g}: {rig.actuators[k].name} reaches {value:.3f}{unit} at "
                         f"t = {t[i]:.3f} s, outside its range [{lo:g}, {hi:g}]{unit} (its home value "
                         f"{(math.degrees(ik.actuators[k]) if rotary else ik.actuators[k]):.3f}{unit}): a smaller "
                         "--amplitude")
    with Progress(TextColumn("[bold]drive"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  transient=True, console=Console(stderr=True)) as progress:
        task = progress.add_task("drive", total=n)
        result = solve_along(mech, acts, start, iterations=args.iterations, tol_mm=args.tol_mm,
                             on_step=lambda i: progress.advance(task) if i % 50 == 49 or i == n - 1 else None)
    edge = pose_to_edge(mech, result.pose)
    names = list(pose_names(mech))
    act_names = [f"{a.name}_{'deg' if m.kind == 'rotary' else 'mm'}" for a, m in zip(rig.actuators, mech.actuators)]
    shown = np.where([m.kind == "rotary" for m in mech.actuators], np.degrees(acts), acts)
    n_joints = result.joints_mm.shape[1]
    header = (["t_s"] + act_names + names + ["iterations", "residual_mm", "status"]
              + [f"B{j + 1}_{c}_mm" for j in range(n_joints) for c in "xyz"])
    lines = [",".join(header)]
    for i in range(n):
        row = [t[i], *shown[i], *edge[i]]
        tail = [int(result.iterations[i]), f"{result.residual_mm[i]:.3e}", int(result.status[i])]
        lines.append(",".join(f"{v:.9g}" for v in row) + "," + ",".join(map(str, tail)) + ","
                     + ",".join(f"{v:.9g}" for v in result.joints_mm[i].ravel()))
    flagged = result.status != DK_OK
    png = drive_png(t, edge, names, result.joints_mm, result.iterations, result.residual_mm, flagged,
                    f"{rig.rig_id}: drive motion, {args.duration:g} s, amplitude {args.amplitude:g} of the strokes, "
                    f"actuator {args.alternate} alternating")
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    plot.write_bytes(png)
    solved = ~flagged
    summary = {
        "rig": rig.rig_id, "samples": n, "duration_s": args.duration, "rate_hz": args.rate,
        "amplitude_of_stroke": args.amplitude, "alternate": rig.actuators[args.alternate - 1].name,
        "converged": int(solved.sum()),
        "singular": int(np.sum((result.status & DK_SINGULAR) != 0)),
        "not_converged": int(np.sum((result.status & DK_NOT_CONVERGED) != 0)),
        "iterations_per_step": {"mean": round(float(result.iterations.mean()), 3), "max": int(result.iterations.max())},
        "max_residual_mm": float(f"{np.nanmax(result.residual_mm[solved]):.3e}") if solved.any() else None,
        "pose_range": {k: [round(float(np.nanmin(edge[:, j])), 6), round(float(np.nanmax(edge[:, j])), 6)]
                       for j, k in enumerate(names)} if solved.any() else None,
        "csv": str(out), "plot": str(plot),
    }
    print(json.dumps(summary, indent=2))
    return 0 if solved.all() else 1


def add_parser(sub) -> None:
    d = sub.add_parser("drive", help="direct kinematics along a drive motion, warm-started per step (CSV + PNG, "
                                     "the tripod paper's Figs. 2-3)")
    d.add_argument("--rig", required=True, help="rig file or name in rigs/ (e.g. tripod_gimbal)")
    d.add_argument("--duration", type=DURATION_S, default=10.0, help="seconds (default 10)")
    d.add_argument("--rate", type=RATE_HZ, default=100.0, help="steps per second (default 100)")
    d.add_argument("--amplitude", type=AMPLITUDE, default=0.02,
                   help="each actuator's excursion as a fraction of its stroke (default 0.02: the tripod gimbal's 10 mm platform tilts about 10 deg)")
    d.add_argument("--alternate", type=_args.integer("", 1, 1000), default=2,
                   help="the actuator (1-based) that swings while the others ramp together (default 2: the "
                        "tripod's second slide, the paper's drive component 4)")
    d.add_argument("--iterations", type=ITERATIONS, default=20, help="iteration limit per step (default 20)")
    d.add_argument("--tol-mm", type=_args.number("mm", 1e-12, 1.0), default=1e-10,
                   help="closure tolerance per step, mm (default 1e-10)")
    d.add_argument("--out", required=True, help="CSV file to write (the plot goes beside it, .png)")
    d.add_argument("--force", action="store_true", help="replace --out and its plot if they exist")
    d.set_defaults(func=cmd_drive)
