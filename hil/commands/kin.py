"""`hil kin`: inverse and direct kinematics of a rig, printed as JSON (mm, degrees).

Every kind is reached through the mechanism interface (hil/core/kinematics/interface.py): the
pose takes the kind's coordinates in edge units (planar `x_mm y_mm gamma_deg`, spatial
`x_mm y_mm z_mm roll_deg pitch_deg yaw_deg`), and the output names them the same way.
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np

from hil.commands import _args, _kin_drive
from hil.errors import HilError
from hil.core.estimation.config import EstimatorConfig
from hil.core.kinematics.interface import (
    DK_NOT_CONVERGED,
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
ANGLE_DEG = _args.number("degrees", -360.0, 360.0)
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


def _actuator_limits(rig):
    """(n_act, 2) actuator ranges in internal units (mm, rad): the kind's where it declares
    them (a servo's travel), else the rig's actuator lengths."""
    limits = getattr(rig.mechanism, "actuator_limits", None)
    return limits(rig) if limits is not None else rig.length_limits_mm()


def _edge_values(mech, values):
    """Actuator values (mm, rad) → edge units (mm, degrees)."""
    return [math.degrees(v) if a.kind == "rotary" else v for v, a in zip(values, mech.actuators)]


def _check_lengths(rig, lengths, ignore_limits, option="--lengths"):
    """`lengths` are the edge values of `option`: mm for --lengths, degrees for --angles."""
    acts = rig.mechanism.actuators
    if len(lengths) != len(acts):
        raise KinInputError(
            f"{option}: {_describe(rig)} has {len(acts)} actuators "
            f"({' '.join(a.name for a in rig.actuators)}), got {len(lengths)} values"
        )
    want = "prismatic" if option == "--lengths" else "rotary"
    other = [r.name for a, r in zip(acts, rig.actuators) if a.kind != want]
    if other:
        if option == "--lengths":
            raise KinInputError(f"--lengths: {_describe(rig)} drives {other[0]} by angle, not length (give --angles, degrees)")
        raise KinInputError(f"--angles: {_describe(rig)} drives {other[0]} by length, not angle (give --lengths, mm)")
    lim = np.array([_edge_values(rig.mechanism, row) for row in _actuator_limits(rig).T]).T
    unit, what = (" mm", "length") if option == "--lengths" else ("°", "angle")
    for k, L in enumerate(lengths):
        if not ignore_limits and not lim[k, 0] <= L <= lim[k, 1]:
            raise KinInputError(
                f"{what} of {rig.actuators[k].name} = {L:g}{unit} is outside its actuator range "
                f"[{lim[k, 0]:g}, {lim[k, 1]:g}]{unit} (--ignore-limits to solve the geometry anyway)"
            )
        if option == "--lengths" and L <= 0:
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


def _independent(mech):
    return [c for c in mech.pose_coordinates if c.independent]


def _constrained_pose(rig, values):
    """The full pose (internal units) from the independent coordinates' edge values, for
    kinds whose other coordinates follow from them (`complete_independent`)."""
    mech = rig.mechanism
    free = _independent(mech)
    if len(free) == len(mech.pose_coordinates):
        raise KinInputError(f"--constrained: {_describe(rig)} has no coupled pose coordinates; give the full --pose")
    if len(values) != len(free):
        raise KinInputError(f"--pose --constrained: {_describe(rig)} takes its {len(free)} independent coordinates "
                            f"{' '.join(c.edge_name for c in free)}, got {len(values)}")
    internal = [math.radians(v) if c.angular else v for v, c in zip(values, free)]
    pose = mech.complete_independent(np.array(internal))
    if not np.all(np.isfinite(pose)):
        raise KinInputError(f"pose ({', '.join(f'{c.edge_name} {v:g}' for c, v in zip(free, values))}) is unreachable: "
                            f"the {mech.kind} cannot assemble it")
    return pose


def _normal_pose(rig, values, normal):
    """The full pose from the platform height (`--pose Z_MM`) and its normal (`--normal`, eq. 6:
    k = (x, y, z), any length), for kinds that solve it (`pose_from_normal`)."""
    mech = rig.mechanism
    from_normal = getattr(mech, "pose_from_normal", None)
    if from_normal is None:
        raise KinInputError(f"--normal: {_describe(rig)} takes no platform normal; give the full --pose")
    if len(values) != 1:
        raise KinInputError(f"--pose --normal: give only the platform height Z_MM, got {len(values)} values")
    _finite(normal, "--normal")
    length = math.sqrt(sum(v * v for v in normal))
    if not length > 1e-9 or normal[2] <= 0:
        raise KinInputError(f"--normal {' '.join(f'{v:g}' for v in normal)}: the platform normal must point up "
                            "(z > 0) and not be the zero vector")
    pose = from_normal(values[0], np.array(normal, dtype=float))
    if not np.all(np.isfinite(pose)):
        raise KinInputError(f"--normal {' '.join(f'{v:g}' for v in normal)} at z_mm {values[0]:g}: the {mech.kind} "
                            "cannot assemble it")
    return pose


def _coupled_hint(mech) -> str:
    coupled = [c.edge_name for c in mech.pose_coordinates if not c.independent]
    if not coupled:
        return ""
    free = " ".join(c.edge_name for c in _independent(mech))
    return f" ({', '.join(coupled)} follow from the others: give {free} with --constrained)"


def cmd_ik(args) -> int:
    rig = resolve_rig(args.rig)
    mech = rig.mechanism
    _finite(args.pose, "--pose")
    if args.normal is not None:
        pose = _normal_pose(rig, args.pose, args.normal)
        edge_pose = [round(float(v), 9) + 0.0 for v in pose_to_edge(mech, pose)]
    elif args.constrained:
        pose = _constrained_pose(rig, args.pose)
        # rounded to the printed precision (+ 0.0 drops a rounded -0)
        edge_pose = [round(float(v), 9) + 0.0 for v in pose_to_edge(mech, pose)]
    else:
        _check_pose_count(rig, args.pose, "--pose")
        pose, edge_pose = pose_from_edge(mech, args.pose), list(args.pose)
    ik = mech.inverse(pose)
    if not bool(ik.reachable):
        raise KinInputError(f"pose ({_pose_text(mech, edge_pose)}) is unreachable: the {mech.kind} cannot assemble it"
                            + ("" if args.constrained or args.normal is not None else _coupled_hint(mech)))
    values = ik.actuators
    lim = _actuator_limits(rig)
    within = [bool(lim[k, 0] <= values[k] <= lim[k, 1]) for k in range(len(values))]
    if not all(within) and not args.ignore_limits:
        bad = [k for k in range(len(values)) if not within[k]]
        k0 = bad[0]
        unit = "°" if mech.actuators[k0].kind == "rotary" else " mm"
        edge, elim = _edge_values(mech, values), _edge_values(mech, lim[k0])
        raise KinInputError(
            f"pose ({_pose_text(mech, edge_pose)}) needs "
            f"{', '.join(f'{rig.actuators[k].name} {edge[k]:.3f}{unit}' for k in bad)}, outside the actuator range "
            f"[{elim[0]:g}, {elim[1]:g}]{unit} (--ignore-limits to print it anyway)"
        )
    joints = ik.platform_joints_mm[..., :2] if mech.planar else ik.platform_joints_mm
    given = {name: round(v, 9) for name, v in zip(pose_names(mech), edge_pose)}
    if not mech.planar:
        given["quaternion_wxyz"] = [round(float(q), 12) for q in quaternion_wxyz(ik.rotations[_platform_index(mech)])]
    out = {"rig": rig.rig_id, "pose": given}
    rotary = any(a.kind == "rotary" for a in mech.actuators)
    if rotary:
        out["angles_deg"] = [round(math.degrees(float(v)), 9) for v in values]
        lengths = getattr(mech, "leg_lengths", None)
        if lengths is not None:
            out["equivalent_lengths_mm"] = [round(float(v), 9) for v in lengths(pose)]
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
    if args.lengths is None:
        return KinInputError(f"angles {list(args.angles)}°: no real assembly mode (the legs cannot close)")
    return KinInputError(f"lengths {list(args.lengths)} mm: no real assembly mode (the legs cannot close)")


def cmd_fk(args) -> int:
    rig = resolve_rig(args.rig)
    mech = rig.mechanism
    if (args.lengths is None) == (args.angles is None):
        raise KinInputError("give --lengths (mm, prismatic actuators) or --angles (degrees, rotary actuators), not both")
    option = "--lengths" if args.lengths is not None else "--angles"
    given = args.lengths if args.lengths is not None else args.angles
    _finite(given, option)
    _check_lengths(rig, given, args.ignore_limits, option)
    lengths = np.array(given, dtype=float) if option == "--lengths" else np.radians(np.array(given, dtype=float))
    can_enumerate = "forward_all" in mech.capabilities
    key = "lengths_mm" if option == "--lengths" else "angles_deg"
    out = {"rig": rig.rig_id, key: list(given), "method": args.method}
    if args.method == "all":
        if not can_enumerate:
            raise KinInputError(
                f"--method all: the {mech.kind} kind cannot enumerate its assembly modes; "
                f"use --method nr --guess {' '.join(n.upper() for n in pose_names(mech))}"
            )
        modes = mech.forward_all(lengths)
        # A solver that accounts for where its paths end (`paths`: the 6-UPS homotopy) prints
        # them and its warnings. With no real mode every kind prints the empty list and exits 1:
        # an answer (the legs cannot close), not a bad input.
        paths = getattr(modes, "paths", None)
        warnings = list(getattr(modes, "warnings", ()))
        out["solutions"] = [_solution_json(mech, p, r) | ({"singular": True} if int(s) & DK_SINGULAR else {})
                            for p, r, s in zip(modes.pose, modes.residual, modes.status)]
        if paths is not None:
            out["paths"] = paths
        if warnings:
            out["warnings"] = warnings
        code = 0
        if len(modes.pose) == 0:
            out["note"] = "no real assembly mode: the legs cannot close"
            print(json.dumps(out, indent=None if args.compact else 2))
            for w in warnings:
                print(f"hil: warning: {w}", file=sys.stderr)
            detail = (f": of {paths['tracked']} homotopy paths, {paths['complex']} end on complex solutions, "
                      f"{paths['at_infinity']} at infinity") if paths is not None else ""
            print(f"hil: {_no_mode(args)}{detail}", file=sys.stderr)
            return 1
        for w in warnings:
            print(f"hil: warning: {w}", file=sys.stderr)
    else:
        home = getattr(mech, "home_pose", None)  # a loop file's assembly: the start without --guess
        if args.guess is None and home is None:
            raise KinInputError(f"--method nr needs --guess {' '.join(n.upper() for n in pose_names(mech))}")
        if args.guess is None:
            args.guess = [round(float(v), 9) + 0.0 for v in pose_to_edge(mech, home)]
        _finite(args.guess, "--guess")
        _check_pose_count(rig, args.guess, "--guess")
        result = mech.forward_nr(lengths, pose_from_edge(mech, args.guess), args.iterations)
        converged = bool(result.ok)
        flagged = int(result.status) & (DK_SINGULAR | DK_NOT_CONVERGED)
        if flagged and not np.all(np.isfinite(result.pose)) and not can_enumerate:
            # a kind that reports no last iterate (a loop file): the flag, the iterations and
            # the residual are the answer
            singular = bool(flagged & DK_SINGULAR)
            out.update(guess=dict(zip(pose_names(mech), args.guess)), solutions=[], converged=False, singular=singular,
                       iterations=int(result.iterations), residual_mm=float(f"{float(result.residual):.3e}"),
                       note="singular configuration: the actuators do not fix the pose here (rank-deficient "
                            "closure); no pose is reported" if singular else
                            f"not converged in {int(result.iterations)} iterations: these values may not assemble; "
                            "more --iterations or a closer --guess")
            print(json.dumps(out, indent=None if args.compact else 2))
            return 1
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
    sub = p.add_subparsers(dest="kin_command", metavar="ik|fk|drive|config")
    sub.required = True

    ik = sub.add_parser("ik", help="actuator values for a platform pose (the kind's pose coordinates)")
    ik.add_argument("--rig", required=True, help="rig file or name in rigs/ (e.g. planar_3rpr_paper)")
    ik.add_argument("--pose", required=True, nargs="+", type=POSE_VALUE, metavar="V",
                    help="the kind's pose: X_MM Y_MM GAMMA_DEG (planar) or X_MM Y_MM Z_MM ROLL_DEG PITCH_DEG YAW_DEG")
    ik.add_argument("--constrained", action="store_true",
                    help="--pose gives only the independent coordinates (3-RPS, 3-RRS: Z_MM ROLL_DEG PITCH_DEG); "
                         "the coupled ones are computed")
    ik.add_argument("--normal", nargs=3, type=POSE_VALUE, metavar=("KX", "KY", "KZ"),
                    help="the platform normal (eq. 6; any length, KZ > 0) with --pose Z_MM only (3-RPS, 3-RRS)")
    ik.add_argument("--ignore-limits", action="store_true", help="print poses outside the actuator range too")
    ik.add_argument("--compact", action="store_true", help="one-line JSON")
    ik.set_defaults(func=cmd_ik)

    fk = sub.add_parser("fk", help="platform pose(s) from leg lengths: all assembly modes or Newton-Raphson")
    fk.add_argument("--rig", required=True, help="rig file or name in rigs/")
    fk.add_argument("--lengths", nargs="+", type=LENGTH_MM, metavar="L",
                    help="one length per actuator, mm (prismatic actuators)")
    fk.add_argument("--angles", nargs="+", type=ANGLE_DEG, metavar="A",
                    help="one angle per actuator, degrees (rotary actuators: a 3-RRS's knee servos)")
    fk.add_argument("--method", choices=("all", "nr"), default="all",
                    help="all assembly modes (kinds that can enumerate them) or Newton-Raphson")
    fk.add_argument("--guess", nargs="+", type=POSE_VALUE, metavar="V",
                    help="NR start pose (the kind's coordinates; a loop file's home assembly when omitted)")
    fk.add_argument("--iterations", type=ITERATIONS, default=3, help="NR iterations (default 3, as in the paper)")
    fk.add_argument("--ignore-limits", action="store_true", help="solve lengths outside the actuator range too")
    fk.add_argument("--compact", action="store_true", help="one-line JSON")
    fk.set_defaults(func=cmd_fk)

    _kin_drive.add_parser(sub)

    cfg = sub.add_parser("config", help="print the default estimator configuration (TOML), or check a file")
    cfg.add_argument("--check", metavar="FILE", help="validate an estimator configuration file")
    cfg.set_defaults(func=cmd_config)
