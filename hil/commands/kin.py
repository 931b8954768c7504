"""`hil kin`: inverse and direct kinematics of a rig, printed as JSON (mm, degrees).

Every kind is reached through the mechanism interface (hil/core/kinematics/interface.py): the
pose takes the kind's coordinates in edge units (planar `x_mm y_mm gamma_deg`, spatial
`x_mm y_mm z_mm roll_deg pitch_deg yaw_deg`), and the output names them the same way.
"""

from __future__ import annotations

import json
import math

import numpy as np

from hil.commands import _args
from hil.errors import HilError
from hil.core.estimation.config import EstimatorConfig
from hil.core.kinematics.interface import (
    DK_SINGULAR,
    DK_UNREACHABLE,
    pose_from_edge,
    pose_names,
    pose_to_edge,
    quaternion_wxyz,
)
from hil.core.rig import length_to_pot, resolve_rig

# A kilometre is far beyond any bench; larger values only test the float range.
LENGTH_MM = _args.number("mm", 0.0, 1e6, lo_open=True)
# one type for every value of a pose (argparse gives all of a nargs option one type)
POSE_VALUE = _args.number("mm or degrees", -1e6, 1e6)
ITERATIONS = _args.integer("", 1, 1000)
# Below this singularity measure (σ_min/σ_max of the dimensionless Jacobian) a pose is reported
# as singular: the actuators no longer fix it to first order.
SINGULAR_BELOW = 1e-6


class KinInputError(HilError):
    """Command-line input the kinematics cannot answer (names the value at fault)."""


def _finite(values, what):
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise KinInputError(f"{what}[{i}] = {v}: not a finite number")


def _describe(rig) -> str:
    return f"rig {rig.rig_id!r} ({rig.mechanism.kind})"


def _check_pose_count(rig, values, option):
    names = pose_names(rig.mechanism)
    if len(values) != len(names):
        raise KinInputError(
            f"{option}: {_describe(rig)} takes {len(names)} pose values {' '.join(names)}, got {len(values)}"
        )


def _check_lengths(rig, lengths, ignore_limits):
    acts = rig.mechanism.actuators
    if len(lengths) != len(acts):
        raise KinInputError(
            f"--lengths: {_describe(rig)} has {len(acts)} actuators "
            f"({' '.join(a.name for a in rig.actuators)}), got {len(lengths)} values"
        )
    rotary = [a.name for a in acts if a.kind != "prismatic"]
    if rotary:
        raise KinInputError(f"--lengths: {_describe(rig)} drives {rotary[0]} by angle, not length")
    lim = rig.length_limits_mm()
    for k, L in enumerate(lengths):
        if not ignore_limits and not lim[k, 0] <= L <= lim[k, 1]:
            raise KinInputError(
                f"length of {rig.actuators[k].name} = {L:g} mm is outside its actuator range "
                f"[{lim[k, 0]:g}, {lim[k, 1]:g}] mm (--ignore-limits to solve the geometry anyway)"
            )
        if L <= 0:
            raise KinInputError(f"length of {rig.actuators[k].name} = {L:g} mm must be positive")


def _platform_index(mech) -> int:
    return next(i for i, b in enumerate(mech.bodies) if b.role == "platform")


def _pose_keys(mech, pose, rotation=None) -> dict:
    """A pose (internal mm, rad) under its edge names; spatial kinds add the platform
    rotation's quaternion."""
    edge = pose_to_edge(mech, pose)
    out = {name: round(float(v), 9) for name, v in zip(pose_names(mech), edge)}
    if not mech.planar and rotation is not None:
        out["quaternion_wxyz"] = [round(float(q), 12) for q in quaternion_wxyz(rotation)]
    return out


def _solution_json(mech, pose, residual):
    rotation = None if mech.planar else mech.inverse(pose).rotations[_platform_index(mech)]
    return {**_pose_keys(mech, pose, rotation), "residual_mm": float(f"{residual:.3e}")}


def _pose_text(mech, values) -> str:
    return ", ".join(f"{v:g}{'°' if c.angular else ' mm'}" for v, c in zip(values, mech.pose_coordinates))


def cmd_ik(args) -> int:
    rig = resolve_rig(args.rig)
    mech = rig.mechanism
    _finite(args.pose, "--pose")
    _check_pose_count(rig, args.pose, "--pose")
    pose = pose_from_edge(mech, args.pose)
    ik = mech.inverse(pose)
    if not bool(ik.reachable):
        raise KinInputError(f"pose ({_pose_text(mech, args.pose)}) is unreachable: the {mech.kind} cannot assemble it")
    values = ik.actuators
    lim = rig.length_limits_mm()
    within = [bool(lim[k, 0] <= values[k] <= lim[k, 1]) for k in range(len(values))]
    if not all(within) and not args.ignore_limits:
        bad = [k for k in range(len(values)) if not within[k]]
        k0 = bad[0]
        raise KinInputError(
            f"pose ({_pose_text(mech, args.pose)}) needs "
            f"{', '.join(f'{rig.actuators[k].name} {values[k]:.3f} mm' for k in bad)}, outside the actuator range "
            f"[{lim[k0, 0]:g}, {lim[k0, 1]:g}] mm (--ignore-limits to print it anyway)"
        )
    joints = ik.platform_joints_mm[..., :2] if mech.planar else ik.platform_joints_mm
    given = dict(zip(pose_names(mech), args.pose))
    if not mech.planar:
        given["quaternion_wxyz"] = [round(float(q), 12) for q in quaternion_wxyz(ik.rotations[_platform_index(mech)])]
    out = {"rig": rig.rig_id, "pose": given}
    rotary = any(a.kind == "rotary" for a in mech.actuators)
    if rotary:
        out["angles_deg"] = [round(math.degrees(float(v)), 9) for v in values]
    else:
        out["lengths_mm"] = [round(float(v), 9) for v in values]
    if mech.planar:
        leg_angles = [i for i, b in enumerate(mech.bodies) if b.role == "leg"]
        out["leg_angles_deg"] = [round(math.degrees(float(mech.body_angles(pose)[i])), 9) for i in leg_angles]
    out["platform_joints_mm"] = [[round(float(c), 9) for c in j] for j in joints]
    out["within_actuator_range"] = within
    if not rotary:
        out["pot_counts"] = length_to_pot(rig, np.clip(values, lim[:, 0], lim[:, 1])).tolist()
    singularity = float(mech.singularity(pose))
    out["singularity"] = float(f"{singularity:.6e}")
    if singularity < SINGULAR_BELOW:
        out["note"] = "singular pose: the actuators do not hold the platform here (direct kinematics is ill-posed)"
    print(json.dumps(out, indent=None if args.compact else 2))
    return 0


def _no_mode(args) -> KinInputError:
    return KinInputError(f"lengths {list(args.lengths)} mm: no real assembly mode (the legs cannot close)")


def cmd_fk(args) -> int:
    rig = resolve_rig(args.rig)
    mech = rig.mechanism
    _finite(args.lengths, "--lengths")
    _check_lengths(rig, args.lengths, args.ignore_limits)
    lengths = np.array(args.lengths, dtype=float)
    can_enumerate = "forward_all" in mech.capabilities
    out = {"rig": rig.rig_id, "lengths_mm": list(args.lengths), "method": args.method}
    if args.method == "all":
        if not can_enumerate:
            raise KinInputError(
                f"--method all: the {mech.kind} kind cannot enumerate its assembly modes; "
                f"use --method nr --guess {' '.join(n.upper() for n in pose_names(mech))}"
            )
        modes = mech.forward_all(lengths)
        if len(modes.pose) == 0:
            raise _no_mode(args)
        out["solutions"] = [_solution_json(mech, p, r) for p, r in zip(modes.pose, modes.residual)]
        code = 0
    else:
        if args.guess is None:
            raise KinInputError(f"--method nr needs --guess {' '.join(n.upper() for n in pose_names(mech))}")
        _finite(args.guess, "--guess")
        _check_pose_count(rig, args.guess, "--guess")
        result = mech.forward_nr(lengths, pose_from_edge(mech, args.guess), args.iterations)
        converged = bool(result.ok)
        if int(result.status) & DK_UNREACHABLE or (not converged and can_enumerate and len(mech.forward_all(lengths).pose) == 0):
            raise _no_mode(args)
        if not np.all(np.isfinite(result.pose)):
            raise KinInputError("Newton-Raphson diverged (singular configuration or a guess far from any mode)")
        out["guess"] = dict(zip(pose_names(mech), args.guess))
        out["solutions"] = [_solution_json(mech, result.pose, float(result.residual))]
        out["converged"] = converged
        out["iterations"] = int(result.iterations)
        if not converged:
            why = ("a singular Jacobian stopped the iteration" if int(result.status) & DK_SINGULAR
                   else "more --iterations, a closer --guess, or a singular configuration")
            out["note"] = f"not converged: the pose is the last iterate, not a solution ({why})"
        code = 0 if converged else 1
    print(json.dumps(out, indent=None if args.compact else 2))
    return code


def cmd_config(args) -> int:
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

    ik = sub.add_parser("ik", help="actuator values for a platform pose (the kind's pose coordinates)")
    ik.add_argument("--rig", required=True, help="rig file or name in rigs/ (e.g. planar_3rpr_paper)")
    ik.add_argument("--pose", required=True, nargs="+", type=POSE_VALUE, metavar="V",
                    help="the kind's pose: X_MM Y_MM GAMMA_DEG (planar) or X_MM Y_MM Z_MM ROLL_DEG PITCH_DEG YAW_DEG")
    ik.add_argument("--ignore-limits", action="store_true", help="print poses outside the actuator range too")
    ik.add_argument("--compact", action="store_true", help="one-line JSON")
    ik.set_defaults(func=cmd_ik)

    fk = sub.add_parser("fk", help="platform pose(s) from leg lengths: all assembly modes or Newton-Raphson")
    fk.add_argument("--rig", required=True, help="rig file or name in rigs/")
    fk.add_argument("--lengths", required=True, nargs="+", type=LENGTH_MM, metavar="L",
                    help="one length per actuator, mm")
    fk.add_argument("--method", choices=("all", "nr"), default="all",
                    help="all assembly modes (kinds that can enumerate them) or Newton-Raphson")
    fk.add_argument("--guess", nargs="+", type=POSE_VALUE, metavar="V", help="NR start pose (the kind's coordinates)")
    fk.add_argument("--iterations", type=ITERATIONS, default=3, help="NR iterations (default 3, as in the paper)")
    fk.add_argument("--ignore-limits", action="store_true", help="solve lengths outside the actuator range too")
    fk.add_argument("--compact", action="store_true", help="one-line JSON")
    fk.set_defaults(func=cmd_fk)

    cfg = sub.add_parser("config", help="print the default estimator configuration (TOML), or check a file")
    cfg.add_argument("--check", metavar="FILE", help="validate an estimator configuration file")
    cfg.set_defaults(func=cmd_config)
