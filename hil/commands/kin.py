"""`hil kin`: inverse and direct kinematics of a rig, printed as JSON (mm, degrees)."""

from __future__ import annotations

import json
import math

import numpy as np

from hil.commands import _args
from hil.errors import HilError

# A kilometre is far beyond any bench; larger values only test the float range.
LENGTH_MM = _args.number("mm", 0.0, 1e6, lo_open=True)
# one type for the three values of a pose (argparse gives all of a nargs=3 option one type)
POSE_VALUE = _args.number("mm or degrees", -1e6, 1e6)
ITERATIONS = _args.integer("", 1, 1000)


class KinInputError(HilError):
    """Command-line input the kinematics cannot answer (names the value at fault)."""


def _finite(values, what):
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise KinInputError(f"{what}[{i}] = {v}: not a finite number")


def _check_lengths(rig, lengths, ignore_limits):
    lim = rig.length_limits_mm()
    for k, L in enumerate(lengths):
        if not ignore_limits and not lim[k, 0] <= L <= lim[k, 1]:
            raise KinInputError(
                f"length of {rig.actuators[k].name} = {L:g} mm is outside its actuator range "
                f"[{lim[k, 0]:g}, {lim[k, 1]:g}] mm (--ignore-limits to solve the geometry anyway)"
            )
        if L <= 0:
            raise KinInputError(f"length of {rig.actuators[k].name} = {L:g} mm must be positive")


def _pose_json(pose, residual):
    return {
        "x_mm": round(float(pose[0]), 9),
        "y_mm": round(float(pose[1]), 9),
        "gamma_deg": round(math.degrees(float(pose[2])), 9),
        "residual_mm": float(f"{residual:.3e}"),
    }


def cmd_ik(args) -> int:
    from hil.kinematics.planar_3rpr import inverse
    from hil.rig import length_to_pot, resolve_rig

    rig = resolve_rig(args.rig)
    _finite(args.pose, "--pose")
    x, y, g = args.pose
    lengths, phi, joints = inverse(rig.mechanism, np.array([x, y, math.radians(g)]))
    lim = rig.length_limits_mm()
    within = [bool(lim[k, 0] <= lengths[k] <= lim[k, 1]) for k in range(3)]
    if not all(within) and not args.ignore_limits:
        bad = [f"{rig.actuators[k].name} {lengths[k]:.3f} mm" for k in range(3) if not within[k]]
        raise KinInputError(
            f"pose ({x:g} mm, {y:g} mm, {g:g}°) needs {', '.join(bad)}, outside the actuator range "
            f"[{lim[0, 0]:g}, {lim[0, 1]:g}] mm (--ignore-limits to print it anyway)"
        )
    out = {
        "rig": rig.rig_id,
        "pose": {"x_mm": x, "y_mm": y, "gamma_deg": g},
        "lengths_mm": [round(float(v), 9) for v in lengths],
        "leg_angles_deg": [round(math.degrees(float(v)), 9) for v in phi],
        "platform_joints_mm": [[round(float(c), 9) for c in j] for j in joints],
        "within_actuator_range": within,
        "pot_counts": length_to_pot(rig, np.clip(lengths, lim[:, 0], lim[:, 1])).tolist(),
    }
    print(json.dumps(out, indent=None if args.compact else 2))
    return 0


def cmd_fk(args) -> int:
    from hil.kinematics.planar_3rpr import forward_all, forward_nr, length_errors
    from hil.rig import resolve_rig

    rig = resolve_rig(args.rig)
    _finite(args.lengths, "--lengths")
    _check_lengths(rig, args.lengths, args.ignore_limits)
    geom = rig.mechanism
    lengths = np.array(args.lengths, dtype=float)
    out = {"rig": rig.rig_id, "lengths_mm": list(args.lengths), "method": args.method}
    if args.method == "all":
        sols = forward_all(geom, lengths)
        if not sols:
            raise KinInputError(f"lengths {list(args.lengths)} mm: no real assembly mode (the legs cannot close)")
        out["solutions"] = [_pose_json(p, r) for p, r in sols]
        code = 0
    else:
        if args.guess is None:
            raise KinInputError("--method nr needs --guess X_MM Y_MM GAMMA_DEG")
        _finite(args.guess, "--guess")
        gx, gy, gg = args.guess
        pose, converged, steps = forward_nr(geom, lengths, np.array([gx, gy, math.radians(gg)]), args.iterations)
        if not converged and not forward_all(geom, lengths):
            raise KinInputError(f"lengths {list(args.lengths)} mm: no real assembly mode (the legs cannot close)")
        if not np.all(np.isfinite(pose)):
            raise KinInputError("Newton-Raphson diverged (singular configuration or a guess far from any mode)")
        residual = float(length_errors(geom, pose, lengths))
        out["guess"] = {"x_mm": gx, "y_mm": gy, "gamma_deg": gg}
        out["solutions"] = [_pose_json(pose, residual)]
        out["converged"] = bool(converged)
        out["iterations"] = int(steps)
        if not converged:
            out["note"] = (
                "not converged: the pose is the last iterate, not a solution "
                "(more --iterations, a closer --guess, or a singular configuration)"
            )
        code = 0 if converged else 1
    print(json.dumps(out, indent=None if args.compact else 2))
    return code


def cmd_config(args) -> int:
    from hil.estimation.config import EstimatorConfig

    if args.check:
        config = EstimatorConfig.load(args.check)  # raises EstimatorConfigError naming file and key
        print(f"{args.check}: valid estimator configuration (filter {config.filter})")
        return 0
    print(EstimatorConfig().to_toml(), end="")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("kin", help="inverse / direct kinematics of a rig (JSON, mm and degrees)")
    sub = p.add_subparsers(dest="kin_command", metavar="ik|fk|config")
    sub.required = True

    ik = sub.add_parser("ik", help="leg lengths and angles for a platform pose (eq. 20)")
    ik.add_argument("--rig", required=True, help="rig file or name in rigs/ (e.g. planar_3rpr_paper)")
    ik.add_argument("--pose", required=True, nargs=3, type=POSE_VALUE, metavar=("X_MM", "Y_MM", "GAMMA_DEG"))
    ik.add_argument("--ignore-limits", action="store_true", help="print poses outside the actuator range too")
    ik.add_argument("--compact", action="store_true", help="one-line JSON")
    ik.set_defaults(func=cmd_ik)

    fk = sub.add_parser("fk", help="platform pose(s) from leg lengths: all assembly modes or Newton-Raphson")
    fk.add_argument("--rig", required=True, help="rig file or name in rigs/")
    fk.add_argument("--lengths", required=True, nargs=3, type=LENGTH_MM, metavar=("L1", "L2", "L3"))
    fk.add_argument("--method", choices=("all", "nr"), default="all")
    fk.add_argument("--guess", nargs=3, type=POSE_VALUE, metavar=("X_MM", "Y_MM", "GAMMA_DEG"), help="NR start pose")
    fk.add_argument("--iterations", type=ITERATIONS, default=3, help="NR iterations (default 3, as in the paper)")
    fk.add_argument("--ignore-limits", action="store_true", help="solve lengths outside the actuator range too")
    fk.add_argument("--compact", action="store_true", help="one-line JSON")
    fk.set_defaults(func=cmd_fk)

    cfg = sub.add_parser("config", help="print the default estimator configuration (TOML), or check a file")
    cfg.add_argument("--check", metavar="FILE", help="validate an estimator configuration file")
    cfg.set_defaults(func=cmd_config)
