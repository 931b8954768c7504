"""What the batch and streaming forms of the estimation chain share (hil.core.estimation.pipeline
and hil.core.estimation.streaming): the per-sample status bits, the estimators' names, the rig's
observation layout (which IMU gives which angles of which body) and the warm-started NR step.

Per-sample ``status`` bits (a flagged sample never carries a silently wrong pose:
poses that could not be computed are NaN):
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass

import numpy as np

from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.lls import STATUS_LLS_RANK
from hil.core.estimation.observe import ObservationError, ujoint_frame
from hil.core.kinematics.interface import DK_AMBIGUOUS, DK_INCONSISTENT, DK_INVALID_INPUT, DK_OK, DK_SINGULAR
from hil.core.rig import Rig, RigFileError

STATUS_LLS_RANK = STATUS_LLS_RANK  # 1: leg set rank-deficient / ill-conditioned / NaN angles (per track)
STATUS_NR_NOT_CONVERGED = 2  # NR did not reach tol within the iterations: its pose NaN, flagged
STATUS_ACCEL_INVALID = 4  # an IMU's (in-plane, for a planar body) specific force below accel_min_g: angles NaN, filters hold
STATUS_NAN_INPUT = 8  # non-finite input value
STATUS_DT_GAP = 16  # time step ≤ 0 or > max_dt_s (integration step clipped)
STATUS_LENGTH_RANGE = 32  # lengths outside the actuator range (from an orientation pose, or pot counts)
STATUS_IMU_DEAD = 64  # an IMU's registers frozen for dead_imu_hold_s: its angles NaN, poses without it
STATUS_UNOBSERVABLE = 128  # gravity cannot give an angle here (an axis along gravity): NaN, filters hold
STATUS_INCONSISTENT = 256  # the orientation pose misses a leg line by more than the kind's limit (pose kept)
STATUS_AMBIGUOUS = 512  # two orientation poses fit the angles: the one nearest the track's last yaw is kept
STATUS_NAMES = {
    STATUS_LLS_RANK: "lls_rank_deficient",
    STATUS_NR_NOT_CONVERGED: "nr_not_converged",
    STATUS_ACCEL_INVALID: "accel_invalid",
    STATUS_NAN_INPUT: "nan_input",
    STATUS_DT_GAP: "dt_gap",
    STATUS_LENGTH_RANGE: "length_out_of_range",
    STATUS_IMU_DEAD: "imu_dead",
    STATUS_UNOBSERVABLE: "angle_unobservable",
    STATUS_INCONSISTENT: "orientation_inconsistent",
    STATUS_AMBIGUOUS: "orientation_ambiguous",
}
__doc__ += "\n".join(f"    {bit:3d}  {name}" for bit, name in STATUS_NAMES.items()) + "\n"
__doc__ += """
Dead IMU: a real MPU-9250 always has noise, so six registers bit-identical to the previous
sample's mean nothing new was read (a frozen sensor, or a dead one whose registers the device
zeroes). Once a body's IMU has read nothing new for ``dead_imu_hold_s`` (device time since its
last changed sample), its accelerometer angles, rates and filtered angles are NaN and flagged
``imu_dead``; its filters restart from the accelerometer angles when the IMU comes back. A
leg set that uses a dead leg is solved with its remaining live legs (still flagged) when at
least two remain, else its pose is NaN; a dead platform IMU leaves no orientation pose at all.
"""


def status_names(status: int) -> list[str]:
    return [name for bit, name in STATUS_NAMES.items() if int(status) & bit]


# One name per LLS estimator, in Estimates.lls, /estimate/live, metrics.json and the report: the
# paper's LLS-2 (legs 1 and 3, Fig. 8) and LLS-3 (all three legs, Fig. 10); any other leg set is
# named by its legs. Recordings made before this naming call them lls_13 and lls_123
# (hil.host.replay reads both).
PAPER_LEG_SETS = {(1, 3): "lls2", (1, 2, 3): "lls3"}


def leg_set_name(legs) -> str:
    """`lls2`, `lls3`, or `lls_<legs>` (e.g. `lls_23`, `lls_135`) for a leg set, legs counted from 1."""
    legs = tuple(int(k) for k in legs)
    return PAPER_LEG_SETS.get(tuple(sorted(legs))) or "lls_" + "".join(str(k) for k in legs)


def pose_method_name(legs, filt: str) -> str:
    """metrics.json name of an LLS pose with the leg orientations of one filter: `lls2_kalman`."""
    return f"{leg_set_name(legs)}_{filt}"


# --- the rig's observation layout ---------------------------------------------------------


@dataclass(frozen=True)
class _Body:
    """How one body's IMU is read: `model` "planar", "hinge", "ujoint", "tilt", "mahony" or
    "none" (no IMU on a body the kind does not need: NaN angles);
    `cols` its angle columns; `frames` (U, L) of a U-joint leg, (F,) of a hinged body."""

    index: int
    imu: int
    model: str
    cols: tuple[int, ...]
    frames: tuple | None = None


def _dt_s(t_us, max_dt_s):
    t = np.asarray(t_us, dtype=np.int64)
    dt = np.zeros(t.shape, dtype=float)
    if len(t) > 1:
        dt[1:] = (t[1:] - t[:-1]) / 1e6
    gap = np.zeros(t.shape, dtype=bool)
    gap[1:] = (dt[1:] <= 0.0) | (dt[1:] > max_dt_s)
    return np.minimum(np.maximum(dt, 0.0), max_dt_s), gap


def _layout(rig: Rig, config: EstimatorConfig) -> list[_Body]:
    mech = rig.mechanism
    carried = {imu.body for imu in rig.imus}
    missing = [b.name for b in mech.bodies if b.needed and b.name not in carried]
    if missing:
        raise RigFileError(rig.source_path, "imus", f"the estimation chain needs an IMU on {', '.join(missing)}")
    out, col = [], 0
    for j, body in enumerate(mech.bodies):
        cols = tuple(range(col, col + len(body.angles)))
        col += len(body.angles)
        if body.name not in carried:  # a body the kind's DK does without: its angles stay NaN
            out.append(_Body(j, -1, "none", cols))
            continue
        imu = rig.imu_index(body.name)
        if mech.planar and len(body.angles) == 1:
            out.append(_Body(j, imu, "planar", cols))
        elif body.angles == ("u1", "u2"):
            out.append(_Body(j, imu, "ujoint", cols, ujoint_frame(mech, body.leg)))
        elif len(body.angles) == 1 and getattr(mech, "hinge_frame", None) is not None:
            out.append(_Body(j, imu, "hinge", cols, (mech.hinge_frame(j),)))
        elif body.angles == ("roll", "pitch"):
            out.append(_Body(j, imu, "mahony" if config.attitude == "mahony" else "tilt", cols))
        else:
            raise ObservationError(f"rig {rig.rig_id!r}: no IMU observation model for body {body.name!r} "
                                   f"with angles {', '.join(body.angles)}")
    return out


def _angle_names(mech) -> tuple[str, ...]:
    return tuple(b.name if len(b.angles) == 1 else f"{b.name}.{a}" for b in mech.bodies for a in b.angles)


def _hold_us(config) -> int:
    return int(round(config.dead_imu_hold_s * 1e6))


def imu_dead_batch(t_us, raw, hold_us: int) -> np.ndarray:
    """(N,) bool: this IMU's six registers (N, 6) have not changed for ``hold_us`` of device time."""
    n = raw.shape[0]
    if hold_us <= 0 or n == 0:
        return np.zeros(n, dtype=bool)
    fresh = np.ones(n, dtype=bool)
    fresh[1:] = np.any(raw[1:] != raw[:-1], axis=1)
    last_fresh = np.maximum.accumulate(np.where(fresh, np.arange(n), 0))
    t = np.asarray(t_us, dtype=np.int64)
    return (t - t[last_fresh]) >= hold_us


def _segments(mask):
    """(start, stop) of each run of True in a bool array."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return list(zip(edges[0::2].tolist(), edges[1::2].tolist()))


def _usable_legs(legs, dead_legs, platform_dead):
    """The legs (0-based) of a leg set whose IMU is alive; none when the platform's is dead."""
    return () if platform_dead else tuple(k for k, d in zip(legs, dead_legs) if not d)


def orientation_leg_sets(mech, config) -> tuple[tuple[int, ...], ...]:
    """The configured leg sets the chain solves by the kind's orientation-based DK: none for a
    kind without it (a loop file: its poses come from the length-based DK alone, and the
    session says so, `skipped_estimators`)."""
    return tuple(config.lls_leg_sets) if "forward_orientation" in mech.capabilities else ()


def skipped_estimators(mech) -> tuple[str, ...]:
    """What the chain leaves out for this kind, in words for the session's log and metadata."""
    if "forward_orientation" in mech.capabilities:
        return ()
    return (f"orientation-based poses (lls): the {mech.kind} kind has no orientation-based direct kinematics; "
            "poses from the potentiometer lengths (nr) and the IMUs' filtered angles only",)


def _platform_index(mech) -> int:
    return next(j for j, b in enumerate(mech.bodies) if b.role == "platform")


def _leg_body_index(mech) -> dict[int, int]:
    return {b.leg: j for j, b in enumerate(mech.bodies) if b.role == "leg"}


def _orientation_options(rig, config) -> tuple[dict, bool]:
    """The options the kind's forward_orientation declares that the configuration or the rig
    sets (the actuators' range tells a kind's two branches apart where only one is reachable),
    and whether it takes a yaw warm start."""
    params = inspect.signature(rig.mechanism.forward_orientation).parameters
    opts = {"cond_limit": config.lls_cond_limit} if "cond_limit" in params else {}
    if "length_limits_mm" in params:
        opts["length_limits_mm"] = rig.length_limits_mm()
    return opts, "yaw_guess" in params


def _yaw_index(mech) -> int | None:
    names = [c.name for c in mech.pose_coordinates]
    return names.index("yaw") if "yaw" in names else None


def _lls_status(dk_status):
    """The kind's DK_* bits as pipeline bits: no pose (singular, NaN angles) → STATUS_LLS_RANK;
    a pose that misses its leg lines → STATUS_INCONSISTENT; two poses that fit →
    STATUS_AMBIGUOUS."""
    dk = np.asarray(dk_status)
    st = np.where(dk & (DK_SINGULAR | DK_INVALID_INPUT), STATUS_LLS_RANK, 0)
    st = st | np.where(dk & DK_AMBIGUOUS, STATUS_AMBIGUOUS, 0)
    return (st | np.where(dk & DK_INCONSISTENT, STATUS_INCONSISTENT, 0)).astype(np.uint32)


def _nr_track_step(mech, config, guess, lengths, first, lengths_valid=True):
    """One warm-started NR sample shared by both forms; returns (pose, converged, steps, next
    guess, residual_mm). `residual_mm`: the kind's max over actuators of |L(pose) - l| (mm) at the
    iterate NR stopped at, which its last evaluation already computed (NaN for lengths that are
    not valid: no iteration ran).

    A sample that does not reach ``nr_tol_mm`` within its iterations is an invalid estimate like
    any other (issue 15, item 8): its pose is NaN and the caller flags it
    ``nr_not_converged``; the statistics then exclude it and metrics.json counts it.

    The next guess is the converged pose, or an unconverged iterate that nearly closes the loops
    (length error below ``nr_reuse_limit_mm``: a slowly converging stretch near a singularity
    still keeps up with the motion), else the previous guess (the last such pose), so one
    corrupt sample (an impossible pot count, a diverging step) cannot drag the track into another
    assembly mode. A NaN iterate (a singular step) is never below the limit: NaN never becomes
    the next guess.
    """
    if not lengths_valid:
        return (math.nan,) * len(guess), False, 0, guess, math.nan
    iterations = config.nr_initial_iterations if first else config.nr_iterations
    to_actuators = getattr(mech, "actuators_from_lengths", None)
    if to_actuators is not None:  # a kind whose actuator values are not the recorded lengths (a 3-RRS's knees)
        lengths = tuple(float(v) for v in to_actuators(np.asarray(lengths, dtype=float)))
    pose, residual, status, steps = mech.forward_nr_float(lengths, guess, iterations, config.nr_tol_mm)
    if status == DK_OK:
        return pose, True, steps, pose, residual
    return (math.nan,) * len(pose), False, steps, (pose if residual < config.nr_reuse_limit_mm else guess), residual
