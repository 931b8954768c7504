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

The per-sample ``status`` bits, the estimators' names and the rig's observation layout are in
hil.core.estimation.chain; the streaming form is hil.core.estimation.streaming. Both are
importable from here, as before the split (``StreamingEstimator``, ``Estimate``, ``STATUS_*``,
``leg_set_name``...).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hil.core.estimation.accel import DEG_TO_RAD, RAD_TO_DEG, accel_angle_deg, body_rate_dps
from hil.core.estimation.attitude import attitude_batch, platform_readings
from hil.core.estimation.chain import (  # the status bits and names are importable from here, as before
    PAPER_LEG_SETS,
    STATUS_ACCEL_INVALID,
    STATUS_AMBIGUOUS,
    STATUS_DT_GAP,
    STATUS_IMU_DEAD,
    STATUS_INCONSISTENT,
    STATUS_LENGTH_RANGE,
    STATUS_LLS_RANK,
    STATUS_NAMES,
    STATUS_NAN_INPUT,
    STATUS_NR_NOT_CONVERGED,
    STATUS_UNOBSERVABLE,
    _Body,
    _angle_names,
    _dt_s,
    _hold_us,
    _layout,
    _leg_body_index,
    _lls_status,
    _nr_track_step,
    _orientation_options,
    _platform_index,
    _segments,
    _usable_legs,
    _yaw_index,
    imu_dead_batch,
    leg_set_name,
    orientation_leg_sets,
    pose_method_name,
    status_names,
)
from hil.core.estimation.complementary import complementary_batch
from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.kalman import kalman_batch_vectorised
from hil.core.estimation.observe import (
    OBS_NO_GRAVITY,
    OBS_UNOBSERVABLE,
    platform_rates,
    hinge_angle,
    hinge_rate,
    platform_tilt,
    ujoint_angles,
    ujoint_rates,
)
from hil.core.estimation.streaming import Estimate, StreamingEstimator  # the streaming form, importable from here
from hil.core.rig import Rig, pot_to_length_mm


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
    # (N,) NR's own bits: nr_not_converged (its pose NaN, as for an impossible pot count, which
    # adds length_out_of_range); None without pots
    nr_status: np.ndarray | None = None
    # (N,) NR's length residual (mm): max over actuators of |L(pose) - l| at the iterate it stopped
    # at (the converged pose, or the unconverged one whose pose is NaN); NaN where the lengths are
    # invalid; None without pots
    nr_residual_mm: np.ndarray | None = None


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
    if body.model == "hinge":
        theta, obs = hinge_angle(f, imu.R_body_sensor, body.frames[0], rig.gravity_base)
        acc, rate = theta[:, None], hinge_rate(w, imu.R_body_sensor)[:, None]
    elif body.model == "ujoint":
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
                                                config.kalman_p0, config.kalman_variant)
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
        if body.model == "none":
            acc[:, list(body.cols)] = rate[:, list(body.cols)] = filt[:, list(body.cols)] = np.nan
            continue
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
    for legs in orientation_leg_sets(mech, config):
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
        residual = np.empty(n)
        guess = tuple(float(v) for v in config.initial_guess_pose(mech))
        cold = True  # until the first converged sample: initial_iterations from the eq. (24) guess
        for i in range(n):
            pose, conv[i], steps[i], guess, residual[i] = _nr_track_step(mech, config, guess, lengths[i], cold,
                                                                         not bad_pot[i])
            cold = cold and not conv[i]
            out[i] = pose
        nr_status = (np.where(~conv, STATUS_NR_NOT_CONVERGED, 0) | np.where(bad_pot, STATUS_LENGTH_RANGE, 0)
                     ).astype(np.uint32)
        status |= nr_status
        x, y, g = _edge_views(mech, out)
        nr = [x, y, g, conv, steps, lengths]
        poses["nr"] = out
    else:
        nr_status = residual = None
    return Estimates(np.asarray(t_us, dtype=np.int64), dt, acc, rate, filt, tracks, *nr, status, dead,
                     poses, _angle_names(mech), tuple(mech.pose_coordinates), nr_status, residual)
