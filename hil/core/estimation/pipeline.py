"""The whole estimation chain for any mechanism kind, raw samples → body angles → poses.

    raw accel ─observe─▶ angles_acc ─┐
    raw gyro ──observe─▶ rates ──────┴─ filter per angle (accel | eq.4 | eqs.5–6) ─▶ angles
          angles ─ kind.forward_orientation (the paper's LLS, eqs. 7–22, for the 3-RPR) ─▶ pose ─▶ lengths
    raw pots ──────▶ lengths ──── kind.forward_nr (warm-started, eq. 24 first guess) ─▶ NR pose

Each body's IMU gives the angles the kind declares for it (``Body.angles``), through
hil.core.estimation.observe: a planar body's eq. (3) angle and rate about the plane normal; a U-joint
leg's (u1, u2) and their rates (``ujoint_frame`` adapts the kind's leg frames to observe's
convention); a spatial platform's roll and pitch and their Euler rates, or Mahony's attitude
filter (``[orientation] attitude = "mahony"``, hil.core.estimation.attitude). The angle columns are
in the kind's ``body_angles`` order. Every angle is filtered on its own with its body's tau /
Q / R. Poses come from the kind: ``forward_orientation`` over each configured leg set (for a
kind whose leg sets can have two branches, ``length_limits_mm`` = the rig's actuator range, which
rules out a branch the actuators cannot reach, and ``yaw_guess`` = this track's previous yaw whose
pose they can reach: the streaming warm start keeps the branch; two reachable fits are flagged
``orientation_ambiguous``), and ``forward_nr`` on the potentiometer lengths.

Units: inside, a pose is mm + rad in the kind's ``pose_coordinates`` order (``Estimates.pose``,
``Estimate.pose``); the filters work in degrees (the paper's Q and R are deg²). The public
per-track fields keep their edge units: ``x_mm``, ``y_mm``, ``gamma_deg`` (for a spatial kind
``gamma_deg`` is the yaw, the rotation about the base z axis), ``angle_*_deg``, ``rate_dps``.

Two forms with the same numbers (tested): ``estimate_batch`` over a whole recording
(numpy, vectorised wherever the maths allows) and ``StreamingEstimator.update`` for
one sample at a time (plain floats for the planar chain: per-sample numpy calls would cost more
than the maths). Both call the same equation functions (``accel.eq3_angle_deg``,
``complementary.eq4_input``, ``lls.lls_leg_row``/``lls_sums``, the kind's ``lengths`` /
``lengths_float``, ``forward_orientation`` / ``forward_orientation_float`` and
``forward_nr`` / ``forward_nr_float``), with numpy or math as the arithmetic.

Inputs: ``t_us`` (N,) int64 host-unwrapped device time; ``imu_raw`` (N, n_imu, 6)
counts [ax, ay, az, gx, gy, gz] in the rig's IMU order; ``pot_raw`` (N, n_actuators) counts.

Per-sample ``status`` bits (a flagged sample never carries a silently wrong pose:
poses that could not be computed are NaN):
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass

import numpy as np

from hil.core.estimation.accel import (
    DEG_TO_RAD,
    RAD_TO_DEG,
    accel_angle_deg,
    body_rate_dps,
    eq3_angle_deg,
    imu_coefficients,
)
from hil.core.estimation.attitude import MahonyAttitude, attitude_batch, platform_readings
from hil.core.estimation.complementary import ComplementaryFilter, complementary_batch
from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.kalman import KalmanAngleFilter, kalman_batch_vectorised
from hil.core.estimation.lls import STATUS_LLS_RANK, leg_geometry, lls_float_from_sums, lls_leg_row, lls_sums
from hil.core.estimation.observe import (
    OBS_NO_GRAVITY,
    OBS_UNOBSERVABLE,
    ObservationError,
    platform_rates,
    platform_tilt,
    ujoint_angles,
    ujoint_frame,
    ujoint_rates,
    up_sign,
)
from hil.core.kinematics.interface import (
    DK_AMBIGUOUS,
    DK_INCONSISTENT,
    DK_INVALID_INPUT,
    DK_OK,
    DK_SINGULAR,
    pose_from_edge,
)
from hil.core.rig import Rig, RigFileError, pot_to_length_mm

STATUS_LLS_RANK = STATUS_LLS_RANK  # 1: leg set rank-deficient / ill-conditioned / NaN angles (per track)
STATUS_NR_NOT_CONVERGED = 2  # NR did not reach tol within the iterations (pose kept, flagged)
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


@dataclass
class LlsTrack:
    """One leg set's orientation-based poses. `pose` (N, n_pose) mm + rad in the kind's
    pose_coordinates order; x_mm, y_mm and gamma_deg (the planar platform angle as filtered, or
    a spatial kind's yaw) are its edge-unit views; `residual_mm` the kind's fit residual."""

    legs: tuple[int, ...]  # 1-based
    x_mm: np.ndarray
    y_mm: np.ndarray
    gamma_deg: np.ndarray
    lengths_mm: np.ndarray  # (N, n_actuators), the kind's lengths at the pose
    residual_mm: np.ndarray
    status: np.ndarray
    pose: np.ndarray | None = None


@dataclass
class Estimates:
    """Batch output. Angle columns (N, n_angles) follow the kind's `body_angles` order
    (`angle_names`: the body name for a one-angle body, "body.angle" otherwise; the planar
    3-RPR's are leg1..3, platform). `pose` maps each method (the leg-set names and "nr") to
    (N, n_pose) mm + rad in the kind's pose_coordinates order; the nr_* fields are its
    edge-unit views (nr_gamma_deg: the planar gamma or a spatial kind's yaw)."""

    t_us: np.ndarray
    dt_s: np.ndarray
    angle_acc_deg: np.ndarray  # (N, n_angles) from gravity (eq. 3 for planar bodies)
    rate_dps: np.ndarray  # (N, n_angles) angle rates from the gyro
    angle_deg: np.ndarray  # (N, n_angles) filtered with config.filter (or the attitude filter)
    lls: dict[str, LlsTrack]
    nr_x_mm: np.ndarray | None
    nr_y_mm: np.ndarray | None
    nr_gamma_deg: np.ndarray | None
    nr_converged: np.ndarray | None
    nr_iterations: np.ndarray | None
    pot_lengths_mm: np.ndarray | None
    status: np.ndarray  # (N,) OR of all flags (LLS flags of every track)
    imu_dead: np.ndarray | None = None  # (N, n_bodies) bool per body: IMU dead (angles NaN)
    pose: dict | None = None  # method -> (N, n_pose), mm + rad
    angle_names: tuple = ()
    pose_coordinates: tuple = ()  # the kind's PoseCoordinate list


# --- the rig's observation layout ---------------------------------------------------------


@dataclass(frozen=True)
class _Body:
    """How one body's IMU is read: `model` "planar", "ujoint", "tilt" or "mahony"; `cols` its
    angle columns; `frames` (U, L) of a U-joint leg."""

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
    names = [b.name for b in mech.bodies]
    missing = [b for b in names if not any(imu.body == b for imu in rig.imus)]
    if missing:
        raise RigFileError(rig.source_path, "imus", f"the estimation chain needs an IMU on {', '.join(missing)}")
    out, col = [], 0
    for j, body in enumerate(mech.bodies):
        cols = tuple(range(col, col + len(body.angles)))
        col += len(body.angles)
        imu = rig.imu_index(body.name)
        if mech.planar and len(body.angles) == 1:
            out.append(_Body(j, imu, "planar", cols))
        elif body.angles == ("u1", "u2"):
            out.append(_Body(j, imu, "ujoint", cols, ujoint_frame(mech, body.leg)))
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
    """One warm-started NR sample shared by both forms; returns (pose, converged, steps, next guess).

    The result becomes the next guess when it nearly closes the loops (length error
    below ``nr_reuse_limit_mm``), so one corrupt sample (an impossible pot count, a
    diverging step) cannot drag the track into another assembly mode, while a slowly
    converging stretch near a singularity still keeps up with the motion. A NaN result (a
    singular step) is never below the limit: NaN never becomes the next guess.
    """
    if not lengths_valid:
        return (math.nan,) * len(guess), False, 0, guess
    iterations = config.nr_initial_iterations if first else config.nr_iterations
    pose, residual, status, steps = mech.forward_nr_float(lengths, guess, iterations, config.nr_tol_mm)
    return pose, status == DK_OK, steps, (pose if residual < config.nr_reuse_limit_mm else guess)


# --- batch ------------------------------------------------------------------------------------


def _observe_batch(rig, config, body: _Body, raw, dt):
    """Angles (N, M) deg from gravity, rates (N, M) deg/s, validity flags, and the filtered
    angles where the body's model filters on its own (Mahony), else None."""
    imu = rig.imus[body.imu]
    f = np.asarray(raw[:, 0:3], dtype=float)
    w = np.asarray(raw[:, 3:6], dtype=float) * imu.gyro_lsb_dps
    if body.model == "planar":
        acc, mag_g = accel_angle_deg(rig, body.imu, raw[:, 0:3])
        rate = body_rate_dps(rig, body.imu, raw[:, 3:6])
        return acc[:, None], rate[:, None], mag_g, np.zeros(len(acc), dtype=bool), np.isfinite(acc) & np.isfinite(rate)
    mag_g = np.sqrt(np.sum(f * f, axis=1)) * (imu.accel_lsb_mps2 / 9.80665)
    if body.model == "ujoint":
        U, L = body.frames
        u1, u2, obs = ujoint_angles(f, imu.R_body_sensor, U, rig.gravity_base, L)
        d1, d2, _ = ujoint_rates(w, imu.R_body_sensor, u2, L)
        acc, rate = np.column_stack([u1, u2]), np.column_stack([d1, d2])
    else:
        roll, pitch, obs = platform_tilt(f, imu.R_body_sensor, rig.gravity_base)
        _, rates = platform_rates(w, imu.R_body_sensor, roll, pitch)
        acc, rate = np.column_stack([roll, pitch]), rates[:, :2]
    mag_g = np.where(obs & OBS_NO_GRAVITY, 0.0, mag_g)
    # A reading without a direction or an unobservable angle is NaN by design: only a
    # non-finite register is a NaN input.
    finite = np.all(np.isfinite(f), axis=1) & np.all(np.isfinite(w), axis=1)
    return acc * RAD_TO_DEG, rate, mag_g, (obs & OBS_UNOBSERVABLE) != 0, finite


def _filter_batch(config, body: _Body, rig, a, w, d, raw, lo, hi):
    """One stretch [lo, hi) of a live IMU, filtered (N, M) deg."""
    j = body.index
    if body.model == "mahony":
        imu = rig.imus[body.imu]
        gyro, accel = platform_readings(np.asarray(raw[lo:hi, 3:6], dtype=float) * imu.gyro_lsb_dps * DEG_TO_RAD,
                                        np.asarray(raw[lo:hi, 0:3], dtype=float), imu.R_body_sensor)
        accel = np.where(np.isfinite(a).all(axis=1)[:, None], accel, np.nan)  # invalid: the sample is skipped
        track = attitude_batch(gyro, accel, d, rig.gravity_base, config.mahony_k_p, config.mahony_k_i)
        return np.column_stack([track.roll, track.pitch]) * RAD_TO_DEG
    out = np.empty(a.shape)
    for c in range(a.shape[1]):
        if config.filter == "accel":
            out[:, c] = a[:, c]
        elif config.filter == "complementary":
            out[:, c] = complementary_batch(a[:, c], w[:, c], d, config.tau[j])
        else:
            out[:, c] = kalman_batch_vectorised(a[:, c], w[:, c], d, config.kalman_q[j], config.kalman_r[j],
                                                config.kalman_p0)
    return out


def _ffill_previous(values, start):
    """For each sample, the last finite value strictly before it (`start` before the first)."""
    n = len(values)
    idx = np.where(np.isfinite(values), np.arange(n), -1)
    last = np.maximum.accumulate(idx)
    prev = np.empty(n)
    prev[0] = start
    prev[1:] = np.where(last[:-1] >= 0, values[np.maximum(last[:-1], 0)], start)
    return prev


def _orientation_track_batch(mech, ang_rad, legs0, dead, platform_j, leg_body, opts, yaw_guess):
    """forward_orientation over one leg set with the dead-IMU fallback; (pose, residual, status)."""
    n = ang_rad.shape[0]
    kw = dict(opts)
    if yaw_guess is not None:
        kw["yaw_guess"] = yaw_guess
    res = mech.forward_orientation(ang_rad, legs0, **kw)
    pose, residual, st = res.pose.copy(), res.residual.copy(), _lls_status(res.status)
    cols = [leg_body[k] for k in legs0] + [platform_j]
    hit = dead[:, cols].any(axis=1)
    for pattern in np.unique(dead[hit][:, cols], axis=0):
        rows = hit & np.all(dead[:, cols] == pattern, axis=1)
        alive = _usable_legs(legs0, pattern[:-1], pattern[-1])
        if len(alive) >= 2:
            sub = dict(kw)
            if yaw_guess is not None:
                sub["yaw_guess"] = yaw_guess[rows]
            r = mech.forward_orientation(ang_rad[rows], alive, **sub)
            pose[rows], residual[rows], st[rows] = r.pose, r.residual, _lls_status(r.status)
        else:
            pose[rows], residual[rows], st[rows] = np.nan, np.nan, 0
    st = st | np.where(hit, STATUS_IMU_DEAD, 0).astype(np.uint32)
    return pose, residual, st, n


def _orientation_batch(mech, config, ang_rad, legs0, dead, takes_yaw, opts, lim):
    platform_j, leg_body = _platform_index(mech), _leg_body_index(mech)
    if not takes_yaw:
        return _orientation_track_batch(mech, ang_rad, legs0, dead, platform_j, leg_body, opts, None)[:3]
    # The streaming form starts each sample from the previous finite yaw of this track whose
    # pose the actuators can reach; that chain is the unique fixed point of
    # "guess = previous result", reached here by repeating the vectorised solve until the
    # guesses stop changing (the yaw moves only where two fits tie, so a few passes in
    # practice, at most one per sample).
    yi = _yaw_index(mech)
    start = float(config.initial_guess_pose(mech)[yi])
    guess = np.full(ang_rad.shape[0], start)
    for _ in range(ang_rad.shape[0] + 1):
        pose, residual, st, _ = _orientation_track_batch(mech, ang_rad, legs0, dead, platform_j, leg_body, opts, guess)
        with np.errstate(invalid="ignore"):
            L = mech.lengths(pose)
            reach = np.all((L >= lim[:, 0]) & (L <= lim[:, 1]), axis=1)
        new = _ffill_previous(np.where(reach, pose[:, yi], np.nan), start)
        if np.array_equal(new, guess):
            break
        guess = new
    return pose, residual, st


def _edge_views(mech, pose, planar_gamma_deg=None):
    """x_mm, y_mm, gamma_deg views of a pose (N, n_pose): the planar gamma, or the yaw."""
    yi = _yaw_index(mech)
    if planar_gamma_deg is not None:
        g = planar_gamma_deg
    elif yi is not None:
        g = pose[:, yi] * RAD_TO_DEG
    else:
        g = pose[:, 2] * RAD_TO_DEG
    return pose[:, 0], pose[:, 1], g


def estimate_batch(rig: Rig, config: EstimatorConfig, t_us, imu_raw, pot_raw=None) -> Estimates:
    """Run the chain over a whole recording (see module docstring for the arrays)."""
    mech = rig.mechanism
    config = config.bound(rig)
    imu_raw = np.asarray(imu_raw)
    if imu_raw.ndim != 3 or imu_raw.shape[1:] != (len(rig.imus), 6):
        raise ValueError(f"imu_raw must be (N, {len(rig.imus)}, 6) counts in rig IMU order, got {imu_raw.shape}")
    n = imu_raw.shape[0]
    if np.shape(t_us) != (n,) or (pot_raw is not None and np.shape(pot_raw) != (n, len(rig.actuators))):
        raise ValueError(
            f"t_us {np.shape(t_us)} and pot_raw {None if pot_raw is None else np.shape(pot_raw)} "
            f"do not match {n} IMU samples"
        )
    layout = _layout(rig, config)
    n_angles = sum(len(b.cols) for b in layout)
    dt, gap = _dt_s(t_us, config.max_dt_s)
    status = np.where(gap, STATUS_DT_GAP, 0).astype(np.uint32)
    acc = np.empty((n, n_angles))
    rate = np.empty((n, n_angles))
    filt = np.empty((n, n_angles))
    finite_in = np.ones(n, dtype=bool)
    dead = np.zeros((n, len(layout)), dtype=bool)
    hold_us = _hold_us(config)
    for body in layout:
        j, cols, raw = body.index, list(body.cols), imu_raw[:, body.imu, :]
        a, w, mag_g, unobservable, finite = _observe_batch(rig, config, body, raw, dt)
        finite_in &= finite
        invalid = ~(mag_g >= config.accel_min_g)
        status |= np.where(invalid, STATUS_ACCEL_INVALID, 0).astype(np.uint32)
        status |= np.where(unobservable & ~invalid, STATUS_UNOBSERVABLE, 0).astype(np.uint32)
        # No usable direction: no angle; the filters skip the sample (state holds).
        a[invalid] = np.nan
        dead[:, j] = imu_dead_batch(t_us, raw, hold_us)
        a[dead[:, j]] = np.nan
        w[dead[:, j]] = np.nan
        acc[:, cols], rate[:, cols] = a, w
        f = np.full(a.shape, np.nan)
        # Each stretch between dead spans is filtered from a fresh start, as the streaming
        # form restarts its filter when the IMU comes back.
        for lo, hi in _segments(~dead[:, j]):
            f[lo:hi] = _filter_batch(config, body, rig, a[lo:hi], w[lo:hi], dt[lo:hi], raw, lo, hi)
        filt[:, cols] = f
    status |= np.where(~finite_in, STATUS_NAN_INPUT, 0).astype(np.uint32)
    status |= np.where(dead.any(axis=1), STATUS_IMU_DEAD, 0).astype(np.uint32)

    lim = rig.length_limits_mm()
    ang_rad = filt * DEG_TO_RAD
    opts, takes_yaw = _orientation_options(rig, config)
    platform_col = layout[_platform_index(mech)].cols
    tracks, poses = {}, {}
    for legs in config.lls_leg_sets:
        legs0 = tuple(k - 1 for k in legs)
        pose, residual, st = _orientation_batch(mech, config, ang_rad, legs0, dead, takes_yaw, opts, lim)
        if mech.planar:
            # eq. (20) at the LLS position with the measured platform angle, as the paper does
            pose_l = np.column_stack([pose[:, 0], pose[:, 1], ang_rad[:, platform_col[0]]])
        else:
            pose_l = pose
        L = mech.lengths(pose_l)
        with np.errstate(invalid="ignore"):
            out_of_range = np.any((L < lim[:, 0]) | (L > lim[:, 1]), axis=1)
        st = st | np.where(out_of_range, STATUS_LENGTH_RANGE, 0).astype(np.uint32)
        x, y, g = _edge_views(mech, pose, filt[:, platform_col[0]].copy() if mech.planar else None)
        name = leg_set_name(legs)
        tracks[name] = LlsTrack(tuple(legs), x, y, g, L, residual, st, pose)
        poses[name] = pose
        status |= st

    nr = [None] * 6
    if pot_raw is not None:
        pot = np.asarray(pot_raw)
        full = np.array([2**a.adc_bits - 1 for a in rig.actuators])
        bad_pot = np.any((pot < 0) | (pot > full), axis=1)
        lengths = pot_to_length_mm(rig, pot)
        status |= np.where(bad_pot, STATUS_LENGTH_RANGE, 0).astype(np.uint32)
        out = np.empty((n, len(mech.pose_coordinates)))
        conv = np.zeros(n, dtype=bool)
        steps = np.zeros(n, dtype=np.int64)
        guess = tuple(float(v) for v in config.initial_guess_pose(mech))
        cold = True  # until the first converged sample: initial_iterations from the eq. (24) guess
        for i in range(n):
            pose, conv[i], steps[i], guess = _nr_track_step(mech, config, guess, lengths[i], cold, not bad_pot[i])
            cold = cold and not conv[i]
            out[i] = pose
        status |= np.where(~conv, STATUS_NR_NOT_CONVERGED, 0).astype(np.uint32)
        x, y, g = _edge_views(mech, out)
        nr = [x, y, g, conv, steps, lengths]
        poses["nr"] = out
    return Estimates(np.asarray(t_us, dtype=np.int64), dt, acc, rate, filt, tracks, *nr, status, dead,
                     poses, _angle_names(mech), tuple(mech.pose_coordinates))


# --- streaming --------------------------------------------------------------------------------


@dataclass(slots=True)
class Estimate:
    """One sample's output of ``StreamingEstimator.update``.

    ``lls`` maps a leg-set name (``lls2``, see `leg_set_name`) to (x_mm, y_mm, gamma_deg, lengths_mm, residual_mm,
    status); ``nr`` is (x_mm, y_mm, gamma_deg, converged, iterations) or None without pots
    (gamma_deg: a spatial kind's yaw); ``pose`` maps each method to its pose tuple (mm, rad) in
    the kind's pose_coordinates order.
    """

    t_us: int
    angle_acc_deg: tuple
    rate_dps: tuple
    angle_deg: tuple
    lls: dict
    nr: tuple | None
    status: int
    pose: dict | None = None


# Bound once: the streaming form's per-sample cost is mostly name lookups.
_atan2, _sqrt, _cos, _sin = math.atan2, math.sqrt, math.cos, math.sin
_INF, _NAN = math.inf, math.nan


def _new_filter(config, j):
    if config.filter == "complementary":
        return ComplementaryFilter(config.tau[j])
    if config.filter == "kalman":
        return KalmanAngleFilter(config.kalman_q[j], config.kalman_r[j], config.kalman_p0)
    return None


class StreamingEstimator:
    """The chain one sample at a time; same numbers as ``estimate_batch``."""

    def __init__(self, rig: Rig, config: EstimatorConfig):
        config = config.bound(rig)
        self.rig, self.config = rig, config
        mech = self._mech = rig.mechanism
        self._layout = _layout(rig, config)
        self._planar = all(b.model == "planar" for b in self._layout)
        self._min_g = config.accel_min_g
        # One filter per angle column (Mahony: one per body).
        self._filters = []
        for b in self._layout:
            if b.model == "mahony":
                self._filters.append([MahonyAttitude(config.mahony_k_p, config.mahony_k_i,
                                                     up_z=up_sign(rig.gravity_base))])
            else:
                self._filters.append([_new_filter(config, b.index) for _ in b.cols])
        # Per planar body: IMU index, eq. (3) coefficients, counts → g, gyro LSB, filter step.
        # Flat tuples: the planar step reads them as locals, without indexing the rows.
        self._bodies = []
        for b in self._layout:
            if b.model == "planar":
                up, r0, r1, r2, alsb, glsb = imu_coefficients(rig, b.imu)
                f = self._filters[b.index][0]
                self._bodies.append((b.index, b.imu, up, *r0, *r1, *r2, alsb / 9.80665, glsb,
                                     None if f is None else f.update, f))
        self._ujoint = [b for b in self._layout if b.model == "ujoint"]
        if self._ujoint:
            imus = [rig.imus[b.imu] for b in self._ujoint]
            self._uj_rbs = np.stack([imu.R_body_sensor for imu in imus])
            self._uj_U = np.stack([b.frames[0] for b in self._ujoint])
            self._uj_L = np.stack([b.frames[1] for b in self._ujoint])
            self._uj_lsb = np.array([[imu.accel_lsb_mps2 / 9.80665, imu.gyro_lsb_dps] for imu in imus])
        self._sets = [(leg_set_name(s), tuple(k - 1 for k in s)) for s in config.lls_leg_sets]
        self._hold_us = _hold_us(config)
        n_b = len(self._layout)
        self._last_raw = [None] * n_b  # per body: the six registers of the previous sample
        # per body: the device time from which its IMU counts as dead (its last sample with changed
        # registers + dead_imu_hold_s; never without a hold)
        self._dead_at = [_INF] * n_b
        self._hold_planar = self._hold_us if self._hold_us > 0 else _INF  # no hold: never dead
        self._platform = _platform_index(mech)
        self._leg_body = _leg_body_index(mech)
        self._opts, self._takes_yaw = _orientation_options(rig, config)
        self._yaw_index = _yaw_index(mech)
        start = config.initial_guess_pose(mech)
        self._yaw = {name: float(start[self._yaw_index]) for name, _ in self._sets} if self._takes_yaw else {}
        if self._planar:
            n_legs = len(self._layout) - 1
            self._leg_geoms = leg_geometry(mech, tuple(range(n_legs)))
            # per leg set: whether it is every leg in order (its rows are then the sample's rows)
            self._planar_sets = [(name, legs, legs == tuple(range(n_legs))) for name, legs in self._sets]
            self.update = self._update_planar  # the planar chain skips update's dispatch
        self._lim = [tuple(map(float, row)) for row in rig.length_limits_mm()]
        self._full = [2**a.adc_bits - 1 for a in rig.actuators]
        self._last_t = None
        self._guess = tuple(float(v) for v in start)
        self._nr_first = True

    def _fresh(self, j, regs, t_now) -> bool:
        """Track register changes of body j (`regs`: its six registers as floats); True while its
        IMU is alive."""
        # Tuple != compares the floats one by one, and a NaN (a new float object each sample) never
        # equals the last one: a NaN register counts as changed, as in the batch form.
        if regs != self._last_raw[j]:
            self._dead_at[j] = t_now + self._hold_us if self._hold_us > 0 else _INF
        self._last_raw[j] = regs
        return t_now < self._dead_at[j]

    def _spatial_angles(self, imu_raw, dt, t_now, acc, rate, filt, dead):
        """The U-joint legs (one vectorised call for all) and the spatial platform; returns status bits."""
        status, finite = 0, True
        rig, min_g = self.rig, self._min_g
        if self._ujoint:
            raw = np.array([[float(v) for v in imu_raw[b.imu][:6]] for b in self._ujoint])
            u1, u2, obs = ujoint_angles(raw[:, :3], self._uj_rbs, self._uj_U, rig.gravity_base, self._uj_L)
            d1, d2, _ = ujoint_rates(raw[:, 3:] * self._uj_lsb[:, 1:2], self._uj_rbs, u2, self._uj_L)
            mag = np.sqrt(np.sum(raw[:, :3] ** 2, axis=1)) * self._uj_lsb[:, 0]
            for m, b in enumerate(self._ujoint):
                pair = (float(u1[m]) * RAD_TO_DEG, float(u2[m]) * RAD_TO_DEG)
                rates = (float(d1[m]), float(d2[m]))
                status |= self._place(b, pair, rates, float(mag[m]), int(obs[m]), dt, t_now, imu_raw, acc, rate,
                                      filt, dead)
                finite = finite and bool(np.all(np.isfinite(raw[m])))
        for b in self._layout:
            if b.model not in ("tilt", "mahony"):
                continue
            imu = rig.imus[b.imu]
            s = np.array([float(v) for v in imu_raw[b.imu][:6]])
            roll, pitch, obs = platform_tilt(s[:3], imu.R_body_sensor, rig.gravity_base)
            _, rates = platform_rates(s[3:] * imu.gyro_lsb_dps, imu.R_body_sensor, roll, pitch)
            pair = (float(roll) * RAD_TO_DEG, float(pitch) * RAD_TO_DEG)
            rr = (float(rates[0]), float(rates[1]))
            mag = math.sqrt(float(np.sum(s[:3] ** 2))) * imu.accel_lsb_mps2 / 9.80665
            status |= self._place(b, pair, rr, mag, int(obs), dt, t_now, imu_raw, acc, rate, filt, dead)
            finite = finite and bool(np.all(np.isfinite(s)))
        return status | (0 if finite else STATUS_NAN_INPUT)

    def _place(self, b, pair, rates, mag_g, obs, dt, t_now, imu_raw, acc, rate, filt, dead):
        status = 0
        if obs & OBS_NO_GRAVITY:
            mag_g = 0.0
        if not mag_g >= self._min_g:
            status |= STATUS_ACCEL_INVALID
            pair = (_NAN,) * len(pair)
        elif obs & OBS_UNOBSERVABLE:
            status |= STATUS_UNOBSERVABLE
        filters = self._filters[b.index]
        if not self._fresh(b.index, tuple(float(v) for v in imu_raw[b.imu][:6]), t_now):
            dead[b.index] = True
            for f in filters:
                if f is not None:
                    f.reset()
            for c in b.cols:
                acc[c] = rate[c] = filt[c] = _NAN
            return status
        for c, a, w in zip(b.cols, pair, rates):
            acc[c], rate[c] = a, w
        if b.model == "mahony":
            imu = self.rig.imus[b.imu]
            s = [float(v) for v in imu_raw[b.imu][:6]]
            gyro, accel = platform_readings(np.array(s[3:]) * (imu.gyro_lsb_dps * DEG_TO_RAD), np.array(s[:3]),
                                            imu.R_body_sensor)
            if not all(abs(v) < _INF for v in pair):
                accel = (_NAN, _NAN, _NAN)  # invalid: the sample is skipped, as in the batch form
            w_, x_, y_, z_ = filters[0].update(gyro, accel, dt)
            filt[b.cols[0]] = math.atan2(2 * (y_ * z_ + w_ * x_), 1 - 2 * (x_ * x_ + y_ * y_)) * RAD_TO_DEG
            filt[b.cols[1]] = math.asin(max(-1.0, min(1.0, -2 * (x_ * z_ - w_ * y_)))) * RAD_TO_DEG
        else:
            for c, a, w, f in zip(b.cols, pair, rates, filters):
                filt[c] = a if f is None else f.update(a, w, dt)
        return status

    def update(self, t_us: int, imu_raw, pot_raw=None) -> Estimate:
        if self._planar:
            return self._update_planar(t_us, imu_raw, pot_raw)
        cfg = self.config
        status = 0
        if self._last_t is None:
            dt = 0.0
        else:
            dt = (int(t_us) - self._last_t) / 1e6
            if dt <= 0.0 or dt > cfg.max_dt_s:
                status |= STATUS_DT_GAP
            dt = min(max(dt, 0.0), cfg.max_dt_s)
        self._last_t = int(t_us)
        t_now = int(t_us)
        n_a = sum(len(b.cols) for b in self._layout)
        acc, rate, filt = [0.0] * n_a, [0.0] * n_a, [0.0] * n_a
        dead = [False] * len(self._layout)
        status |= self._spatial_angles(imu_raw, dt, t_now, acc, rate, filt, dead)
        any_dead = any(dead)
        if any_dead:
            status |= STATUS_IMU_DEAD
        lls, poses = self._orientation(filt, dead, any_dead)
        for v in lls.values():
            status |= v[5]
        nr = None
        if pot_raw is not None:
            nr, poses["nr"], status = self._nr(pot_raw, status)
        return Estimate(t_now, tuple(acc), tuple(rate), tuple(filt), lls, nr, status, poses)

    def _nr(self, pot_raw, status):
        """The warm-started NR pose from the pot counts: (nr tuple, pose, status)."""
        cfg = self.config
        lengths = []
        valid = True
        for k in range(len(self._full)):
            p = pot_raw[k]
            if not 0 <= p <= self._full[k]:
                status |= STATUS_LENGTH_RANGE
                valid = False
            lo, hi = self._lim[k]
            lengths.append(lo + float(p) / self._full[k] * (hi - lo))
        pose, conv, steps, self._guess = _nr_track_step(self._mech, cfg, self._guess, lengths, self._nr_first, valid)
        self._nr_first = self._nr_first and not conv
        if not conv:
            status |= STATUS_NR_NOT_CONVERGED
        g = pose[self._yaw_index] if self._yaw_index is not None else pose[2]
        return (pose[0], pose[1], g * RAD_TO_DEG, conv, steps), tuple(pose), status

    def _in_range(self, L) -> bool:
        return all(lo <= v <= hi for v, (lo, hi) in zip(L, self._lim))

    def _orientation(self, filt, dead, any_dead):
        """Spatial kinds: the kind's plain-float forward_orientation per leg set."""
        mech, plat = self._mech, self._platform
        ang = [v * DEG_TO_RAD for v in filt]
        lls, poses = {}, {}
        for name, legs in self._sets:
            hit = any_dead and (dead[plat] or any(dead[self._leg_body[k]] for k in legs))
            alive = _usable_legs(legs, [dead[self._leg_body[k]] for k in legs], dead[plat]) if hit else legs
            if len(alive) >= 2:
                kw = dict(self._opts)
                if self._takes_yaw:
                    kw["yaw_guess"] = self._yaw[name]
                pose, residual, dk = mech.forward_orientation_float(ang, alive, **kw)
                st = int(_lls_status(dk))
            else:
                pose, residual, st = (_NAN,) * len(mech.pose_coordinates), _NAN, 0
            L = mech.lengths_float(pose)
            reach = self._in_range(L)  # False for a NaN pose
            if pose[0] == pose[0] and not reach:
                st |= STATUS_LENGTH_RANGE
            if self._takes_yaw and reach:
                # warm start: the last pose the actuators can reach, so a branch they cannot
                # reach never becomes the guess that picks the next sample's branch
                self._yaw[name] = pose[self._yaw_index]
            if hit:
                st |= STATUS_IMU_DEAD
            x, y, g = pose[0], pose[1], (pose[self._yaw_index] if self._yaw_index is not None else pose[2]) * RAD_TO_DEG
            lls[name] = (x, y, g, tuple(L), residual, st)
            poses[name] = tuple(pose)
        return lls, poses

    def _update_planar(self, t_us: int, imu_raw, pot_raw=None) -> Estimate:
        """`update` for a planar kind in plain floats, one method so the per-sample work stays
        in locals: eq. (3), the rate about the plane normal, the dead-IMU check and the filter
        per body; then the kind's forward_orientation (the LLS of hil.core.estimation.lls),
        each leg's row computed once and shared by every leg set, its residual and range check."""
        status = 0
        t_now = int(t_us)
        if self._last_t is None:
            dt = 0.0
        else:
            # update's clipped step, without its min/max calls
            dt = (t_now - self._last_t) / 1e6
            if dt <= 0.0:
                status, dt = STATUS_DT_GAP, 0.0
            elif dt > self.config.max_dt_s:
                status, dt = STATUS_DT_GAP, self.config.max_dt_s
        self._last_t = t_now
        out = []  # (angle from gravity, rate, filtered angle) per body
        finite = True
        min_g, hold = self._min_g, self._hold_planar
        last_raw, dead_at = self._last_raw, self._dead_at
        dead = None  # the bodies whose IMU is dead, once one is
        for j, idx, up, r00, r01, r02, r10, r11, r12, r20, r21, r22, g_per_count, glsb, step, f in self._bodies:
            s = imu_raw[idx]
            regs = (float(s[0]), float(s[1]), float(s[2]), float(s[3]), float(s[4]), float(s[5]))
            a0, a1, a2, g0, g1, g2 = regs
            fbx = a0 * r00 + a1 * r01 + a2 * r02
            fby = a0 * r10 + a1 * r11 + a2 * r12
            phi_acc = eq3_angle_deg(up, fbx, fby, _atan2)
            w = (g0 * r20 + g1 * r21 + g2 * r22) * glsb
            # x - x is 0.0 exactly for a finite x, NaN for ±inf or NaN (no call, unlike abs)
            finite = finite and phi_acc - phi_acc == 0.0 and w - w == 0.0
            if not _sqrt(fbx * fbx + fby * fby) * g_per_count >= min_g:
                status |= STATUS_ACCEL_INVALID
                phi_acc = _NAN
            # Dead IMU (as `_fresh`): tuple != compares the floats one by one, and a NaN (a new
            # float object each sample) never equals the last one: a NaN register counts as
            # changed, as in the batch form. Changed registers put the death hold > 0 ahead, so
            # only unchanged ones can be dead.
            if regs != last_raw[j]:
                dead_at[j] = t_now + hold
                last_raw[j] = regs
            elif t_now >= dead_at[j]:
                if dead is None:
                    dead = [False] * len(self._bodies)
                dead[j] = True
                if f is not None:
                    f.reset()
                out.append((_NAN, _NAN, _NAN))
                continue
            out.append((phi_acc, w, phi_acc if step is None else step(phi_acc, w, dt)))
        if not finite:
            status |= STATUS_NAN_INPUT
        if dead is not None:
            status |= STATUS_IMU_DEAD
        acc, rate, filt = zip(*out)
        plat = self._platform
        gamma_deg = filt[plat]
        gamma = gamma_deg * DEG_TO_RAD
        cg, sg = _cos(gamma), _sin(gamma)
        rows = []
        for k, lg in enumerate(self._leg_geoms):
            rows.append(lls_leg_row(lg, cg, sg, filt[k] * DEG_TO_RAD, _cos, _sin))
        lengths_float, cond_limit, lim = self._mech.lengths_float, self.config.lls_cond_limit, self._lim
        lls, poses = {}, {}
        for name, legs, every_leg in self._planar_sets:
            hit = dead is not None and (dead[plat] or any(dead[k] for k in legs))
            if not hit:  # a leg set has at least two legs (EstimatorConfig)
                used = rows if every_leg else [rows[k] for k in legs]
                x, y, _, st = lls_float_from_sums(lls_sums(used), cond_limit)
            elif len(alive := _usable_legs(legs, [dead[k] for k in legs], dead[plat])) >= 2:
                used = [rows[k] for k in alive]
                x, y, _, st = lls_float_from_sums(lls_sums(used), cond_limit)
            else:
                x, y, st = _NAN, _NAN, 0
            L = lengths_float((x, y, gamma))
            if x == x:
                # the kind's residual: the largest distance of a used platform joint from its leg line
                residual = -1.0
                for nx, ny, nq in used:
                    r = abs(nx * x + ny * y - nq)
                    if r > residual:
                        residual = r
                if st == 0:
                    for v, (lo, hi) in zip(L, lim):
                        if not lo <= v <= hi:
                            st |= STATUS_LENGTH_RANGE
                            break
                pose = (x, y, gamma)
            else:
                # (a NaN pose is already flagged as rank-deficient)
                residual = _NAN
                pose = (x, y, _NAN)
            if hit:
                st |= STATUS_IMU_DEAD
            lls[name] = (x, y, gamma_deg, L, residual, st)
            poses[name] = pose
            status |= st
        nr = None
        if pot_raw is not None:
            nr, poses["nr"], status = self._nr(pot_raw, status)
        return Estimate(t_now, acc, rate, filt, lls, nr, status, poses)
