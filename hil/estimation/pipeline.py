"""The whole estimation chain, raw samples → body angles → LLS poses and NR poses.

    raw accel ─eq.3─▶ phi_acc ─┐
    raw gyro ──────▶ rate ─────┴─ filter (accel | eq.4 | eqs.5–6) ─▶ angles ─eqs.7–22─▶ LLS pose ─eq.20─▶ lengths
    raw pots ──────▶ lengths ──── Newton-Raphson (warm-started, eq. 24 first guess) ─▶ NR pose

Two forms with the same numbers (tested): ``estimate_batch`` over a whole recording
(numpy, vectorised wherever the maths allows) and ``StreamingEstimator.update`` for
one sample at a time (plain floats: per-sample numpy calls would cost more than the
maths). Both call the same equation functions (``accel.eq3_angle_deg``,
``complementary.eq4_input``, ``lls.lls_leg_row``/``lls_sums``/``lls_solve_terms``,
the kind's NR terms through ``rig.mechanism.forward_nr_float``), with numpy or math as the arithmetic.

Inputs: ``t_us`` (N,) int64 host-unwrapped device time; ``imu_raw`` (N, n_imu, 6)
counts [ax, ay, az, gx, gy, gz] in the rig's IMU order; ``pot_raw`` (N, 3) counts.

Per-sample ``status`` bits (a flagged sample never carries a silently wrong pose:
LLS/NR poses that could not be computed are NaN):
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hil.estimation.accel import (
    DEG_TO_RAD,
    RAD_TO_DEG,
    accel_angle_deg,
    body_rate_dps,
    eq3_angle_deg,
    imu_coefficients,
)
from hil.estimation.complementary import ComplementaryFilter, complementary_batch
from hil.estimation.config import BODIES, EstimatorConfig
from hil.estimation.kalman import KalmanAngleFilter, kalman_batch_vectorised
from hil.estimation.lls import STATUS_LLS_RANK, leg_geometry, lls_batch, lls_float_from_sums, lls_leg_row, lls_sums
from hil.rig import Rig, RigFileError, pot_to_length_mm

STATUS_LLS_RANK = STATUS_LLS_RANK  # 1: leg set rank-deficient / ill-conditioned (per LLS track)
STATUS_NR_NOT_CONVERGED = 2  # NR did not reach tol within the iterations (pose kept, flagged)
STATUS_ACCEL_INVALID = 4  # an IMU's in-plane specific force below accel_min_g: no eq. (3) angle (NaN), filters hold
STATUS_NAN_INPUT = 8  # non-finite input value
STATUS_DT_GAP = 16  # time step ≤ 0 or > max_dt_s (integration step clipped)
STATUS_LENGTH_RANGE = 32  # lengths outside the actuator range (LLS eq. 20 lengths, or pot counts)
STATUS_IMU_DEAD = 64  # an IMU's registers frozen for dead_imu_hold_s: its angles NaN, LLS without it
STATUS_NAMES = {
    STATUS_LLS_RANK: "lls_rank_deficient",
    STATUS_NR_NOT_CONVERGED: "nr_not_converged",
    STATUS_ACCEL_INVALID: "accel_invalid",
    STATUS_NAN_INPUT: "nan_input",
    STATUS_DT_GAP: "dt_gap",
    STATUS_LENGTH_RANGE: "length_out_of_range",
    STATUS_IMU_DEAD: "imu_dead",
}
__doc__ += "\n".join(f"    {bit:3d}  {name}" for bit, name in STATUS_NAMES.items()) + "\n"
__doc__ += """
Dead IMU: a real MPU-9250 always has noise, so six registers bit-identical to the previous
sample's mean nothing new was read (a frozen sensor, or a dead one whose registers the device
zeroes). Once a body's IMU has read nothing new for ``dead_imu_hold_s`` (device time since its
last changed sample), its accelerometer angle, rate and filtered angle are NaN and flagged
``imu_dead``; its filter restarts from the accelerometer angle when the IMU comes back. A
leg set that uses a dead leg is solved with its remaining live legs (still flagged) when at
least two remain, else its pose is NaN; a dead platform IMU leaves no LLS pose at all.
"""


def status_names(status: int) -> list[str]:
    return [name for bit, name in STATUS_NAMES.items() if int(status) & bit]


# One name per LLS estimator, in Estimates.lls, /estimate/live, metrics.json and the report: the
# paper's LLS-2 (legs 1 and 3, Fig. 8) and LLS-3 (all three legs, Fig. 10); any other leg set is
# named by its legs. Recordings made before this naming call them lls_13 and lls_123
# (hil.replay reads both).
PAPER_LEG_SETS = {(1, 3): "lls2", (1, 2, 3): "lls3"}


def leg_set_name(legs) -> str:
    """`lls2`, `lls3`, or `lls_<legs>` (e.g. `lls_23`, `lls_135`) for a leg set, legs counted from 1."""
    legs = tuple(int(k) for k in legs)
    return PAPER_LEG_SETS.get(tuple(sorted(legs))) or "lls_" + "".join(str(k) for k in legs)


def pose_method_name(legs, filt: str) -> str:
    """metrics.json name of an LLS pose with the leg orientations of one filter: `lls2_kalman`."""
    return f"{leg_set_name(legs)}_{filt}"


def _lengths(geom_floats, x, y, gamma, cos, sin, sqrt):
    """Eq. (20) for the three legs, written once for floats and arrays."""
    a, b = geom_floats
    c, s = cos(gamma), sin(gamma)
    out = []
    for k in range(3):
        dx = x + (c * b[2 * k] - s * b[2 * k + 1]) - a[2 * k]
        dy = y + (s * b[2 * k] + c * b[2 * k + 1]) - a[2 * k + 1]
        out.append(sqrt(dx * dx + dy * dy))
    return out


@dataclass
class LlsTrack:
    legs: tuple[int, ...]  # 1-based
    x_mm: np.ndarray
    y_mm: np.ndarray
    gamma_deg: np.ndarray
    lengths_mm: np.ndarray  # (N, 3), eq. (20) from the LLS pose
    cond: np.ndarray
    status: np.ndarray


@dataclass
class Estimates:
    t_us: np.ndarray
    dt_s: np.ndarray
    angle_acc_deg: np.ndarray  # (N, 4) eq. (3), bodies leg1..3, platform
    rate_dps: np.ndarray  # (N, 4)
    angle_deg: np.ndarray  # (N, 4) filtered with config.filter
    lls: dict[str, LlsTrack]
    nr_x_mm: np.ndarray | None
    nr_y_mm: np.ndarray | None
    nr_gamma_deg: np.ndarray | None
    nr_converged: np.ndarray | None
    nr_iterations: np.ndarray | None
    pot_lengths_mm: np.ndarray | None
    status: np.ndarray  # (N,) OR of all flags (LLS flags of every track)
    imu_dead: np.ndarray | None = None  # (N, 4) bool per body: IMU dead (angles NaN)


def _dt_s(t_us, max_dt_s):
    t = np.asarray(t_us, dtype=np.int64)
    dt = np.zeros(t.shape, dtype=float)
    if len(t) > 1:
        dt[1:] = (t[1:] - t[:-1]) / 1e6
    gap = np.zeros(t.shape, dtype=bool)
    gap[1:] = (dt[1:] <= 0.0) | (dt[1:] > max_dt_s)
    return np.minimum(np.maximum(dt, 0.0), max_dt_s), gap


def _body_imus(rig: Rig):
    missing = [b for b in BODIES if not any(imu.body == b for imu in rig.imus)]
    if missing:
        raise RigFileError(rig.source_path, "imus", f"the estimation chain needs an IMU on {', '.join(missing)}")
    return [rig.imu_index(b) for b in BODIES]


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


def _nr_track_step(geom, config, guess, lengths, first, lengths_valid=True):
    """One warm-started NR sample shared by both forms; returns (pose, converged, steps, next guess).

    The result becomes the next guess when it nearly closes the loops (length error
    below ``nr_reuse_limit_mm``), so one corrupt sample (an impossible pot count, a
    diverging step) cannot drag the track into another assembly mode, while a slowly
    converging stretch near a singularity still keeps up with the motion.
    """
    if not lengths_valid:
        return (math.nan, math.nan, math.nan), False, 0, guess
    iterations = config.nr_initial_iterations if first else config.nr_iterations
    pose, converged, steps, residual = geom.forward_nr_float(
        lengths, guess, iterations, config.nr_tol_mm, with_residual=True
    )
    return pose, converged, steps, (pose if residual < config.nr_reuse_limit_mm else guess)


def estimate_batch(rig: Rig, config: EstimatorConfig, t_us, imu_raw, pot_raw=None) -> Estimates:
    """Run the chain over a whole recording (see module docstring for the arrays)."""
    geom = rig.mechanism
    imu_raw = np.asarray(imu_raw)
    if imu_raw.ndim != 3 or imu_raw.shape[1:] != (len(rig.imus), 6):
        raise ValueError(f"imu_raw must be (N, {len(rig.imus)}, 6) counts in rig IMU order, got {imu_raw.shape}")
    n = imu_raw.shape[0]
    if np.shape(t_us) != (n,) or (pot_raw is not None and np.shape(pot_raw) != (n, len(rig.actuators))):
        raise ValueError(
            f"t_us {np.shape(t_us)} and pot_raw {None if pot_raw is None else np.shape(pot_raw)} "
            f"do not match {n} IMU samples"
        )
    dt, gap = _dt_s(t_us, config.max_dt_s)
    status = np.where(gap, STATUS_DT_GAP, 0).astype(np.uint32)
    acc = np.empty((n, 4))
    rate = np.empty((n, 4))
    filt = np.empty((n, 4))
    finite_in = np.ones(n, dtype=bool)
    dead = np.zeros((n, 4), dtype=bool)
    hold_us = _hold_us(config)
    for j, i in enumerate(_body_imus(rig)):
        acc[:, j], mag_g = accel_angle_deg(rig, i, imu_raw[:, i, 0:3])
        rate[:, j] = body_rate_dps(rig, i, imu_raw[:, i, 3:6])
        finite_in &= np.isfinite(acc[:, j]) & np.isfinite(rate[:, j])
        invalid = ~(mag_g >= config.accel_min_g)
        status |= np.where(invalid, STATUS_ACCEL_INVALID, 0).astype(np.uint32)
        # No usable direction: no eq. (3) angle; the filters skip the sample (state holds).
        acc[invalid, j] = np.nan
        dead[:, j] = imu_dead_batch(t_us, imu_raw[:, i, :], hold_us)
        acc[dead[:, j], j] = np.nan
        rate[dead[:, j], j] = np.nan
        filt[:, j] = np.nan
        # Each stretch between dead spans is filtered from a fresh start, as the streaming
        # form restarts its filter when the IMU comes back.
        for lo, hi in _segments(~dead[:, j]):
            a, w, d = acc[lo:hi, j], rate[lo:hi, j], dt[lo:hi]
            if config.filter == "accel":
                filt[lo:hi, j] = a
            elif config.filter == "complementary":
                filt[lo:hi, j] = complementary_batch(a, w, d, config.tau[j])
            else:
                filt[lo:hi, j] = kalman_batch_vectorised(
                    a, w, d, config.kalman_q[j], config.kalman_r[j], config.kalman_p0
                )
    status |= np.where(~finite_in, STATUS_NAN_INPUT, 0).astype(np.uint32)
    status |= np.where(dead.any(axis=1), STATUS_IMU_DEAD, 0).astype(np.uint32)

    lim = rig.length_limits_mm()
    gamma = filt[:, 3] * DEG_TO_RAD
    phi = filt[:, :3] * DEG_TO_RAD
    tracks = {}
    for legs in config.lls_leg_sets:
        legs0 = tuple(k - 1 for k in legs)
        x, y, cond, st = lls_batch(geom, gamma, phi, legs0, config.lls_cond_limit)
        hit = dead[:, list(legs0)].any(axis=1) | dead[:, 3]
        for pattern in np.unique(np.column_stack([dead[hit][:, list(legs0)], dead[hit, 3]]), axis=0):
            rows = hit & np.all(dead[:, list(legs0) + [3]] == pattern, axis=1)
            alive = _usable_legs(legs0, pattern[:-1], pattern[-1])
            if len(alive) >= 2:
                x[rows], y[rows], cond[rows], st[rows] = lls_batch(geom, gamma[rows], phi[rows], alive,
                                                                   config.lls_cond_limit)
            else:
                x[rows], y[rows], cond[rows], st[rows] = np.nan, np.nan, np.inf, 0
        st = st | np.where(hit, STATUS_IMU_DEAD, 0).astype(np.uint32)
        L = np.stack(_lengths(geom._floats, x, y, gamma, np.cos, np.sin, np.sqrt), axis=-1)
        with np.errstate(invalid="ignore"):
            out_of_range = np.any((L < lim[:, 0]) | (L > lim[:, 1]), axis=1)
        st = st | np.where(out_of_range, STATUS_LENGTH_RANGE, 0).astype(np.uint32)
        tracks[leg_set_name(legs)] = LlsTrack(tuple(legs), x, y, filt[:, 3].copy(), L, cond, st)
        status |= st

    nr = [None] * 6
    if pot_raw is not None:
        pot = np.asarray(pot_raw)
        full = np.array([2**a.adc_bits - 1 for a in rig.actuators])
        bad_pot = np.any((pot < 0) | (pot > full), axis=1)
        lengths = pot_to_length_mm(rig, pot)
        status |= np.where(bad_pot, STATUS_LENGTH_RANGE, 0).astype(np.uint32)
        out = np.empty((n, 3))
        conv = np.zeros(n, dtype=bool)
        steps = np.zeros(n, dtype=np.int64)
        gx, gy, gg = config.nr_initial_guess
        guess = (gx, gy, gg * DEG_TO_RAD)
        cold = True  # until the first converged sample: initial_iterations from the eq. (24) guess
        for i in range(n):
            pose, conv[i], steps[i], guess = _nr_track_step(geom, config, guess, lengths[i], cold, not bad_pot[i])
            cold = cold and not conv[i]
            out[i] = pose
        status |= np.where(~conv, STATUS_NR_NOT_CONVERGED, 0).astype(np.uint32)
        nr = [out[:, 0], out[:, 1], out[:, 2] * RAD_TO_DEG, conv, steps, lengths]
    return Estimates(np.asarray(t_us, dtype=np.int64), dt, acc, rate, filt, tracks, *nr, status, dead)


@dataclass(slots=True)
class Estimate:
    """One sample's output of ``StreamingEstimator.update``.

    ``lls`` maps a leg-set name (``lls2``, see `leg_set_name`) to (x_mm, y_mm, gamma_deg, lengths_mm, cond, status);
    ``nr`` is (x_mm, y_mm, gamma_deg, converged, iterations) or None without pots.
    """

    t_us: int
    angle_acc_deg: tuple
    rate_dps: tuple
    angle_deg: tuple
    lls: dict
    nr: tuple | None
    status: int


# Bound once: the streaming form's per-sample cost is mostly name lookups.
_atan2, _sqrt, _cos, _sin = math.atan2, math.sqrt, math.cos, math.sin
_INF, _NAN = math.inf, math.nan


class StreamingEstimator:
    """The chain one sample at a time, in plain floats; same numbers as ``estimate_batch``."""

    def __init__(self, rig: Rig, config: EstimatorConfig):
        self.rig, self.config = rig, config
        self._geom_floats = rig.mechanism._floats
        self._imu_idx = _body_imus(rig)
        self._coef = [imu_coefficients(rig, i) for i in self._imu_idx]
        self._min_g = config.accel_min_g
        if config.filter == "complementary":
            self._filters = [ComplementaryFilter(config.tau[j]) for j in range(4)]
        elif config.filter == "kalman":
            self._filters = [KalmanAngleFilter(config.kalman_q[j], config.kalman_r[j], config.kalman_p0) for j in range(4)]
        else:
            self._filters = None
        # Per body: IMU index, eq. (3) coefficients, counts → g, gyro LSB, filter step.
        self._bodies = []
        for j in range(4):
            up, r0, r1, r2, alsb, glsb = self._coef[j]
            step = None if self._filters is None else self._filters[j].update
            self._bodies.append((self._imu_idx[j], up, r0, r1, r2, alsb / 9.80665, glsb, step))
        self._sets = [(leg_set_name(s), tuple(k - 1 for k in s)) for s in config.lls_leg_sets]
        self._hold_us = _hold_us(config)
        self._last_raw = [None] * 4  # per body: the six registers of the previous sample
        self._t_fresh = [0] * 4  # per body: device time of its last sample with changed registers
        self._leg_geoms = leg_geometry(self._geom_floats, (0, 1, 2))
        self._lim = [tuple(map(float, row)) for row in rig.length_limits_mm()]
        self._full = [2**a.adc_bits - 1 for a in rig.actuators]
        self._last_t = None
        gx, gy, gg = config.nr_initial_guess
        self._guess = (gx, gy, gg * DEG_TO_RAD)
        self._nr_first = True

    def update(self, t_us: int, imu_raw, pot_raw=None) -> Estimate:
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
        acc, rate, filt = [], [], []
        finite = True
        min_g = self._min_g
        t_now = int(t_us)
        dead = [False, False, False, False]
        for j, (idx, up, r0, r1, r2, g_per_count, glsb, step) in enumerate(self._bodies):
            s = imu_raw[idx]
            a0, a1, a2 = float(s[0]), float(s[1]), float(s[2])
            g0, g1, g2 = float(s[3]), float(s[4]), float(s[5])
            fbx = a0 * r0[0] + a1 * r0[1] + a2 * r0[2]
            fby = a0 * r1[0] + a1 * r1[1] + a2 * r1[2]
            phi_acc = eq3_angle_deg(up, fbx, fby, _atan2)
            w = (g0 * r2[0] + g1 * r2[1] + g2 * r2[2]) * glsb
            finite = finite and abs(phi_acc) < _INF and abs(w) < _INF
            if not _sqrt(fbx * fbx + fby * fby) * g_per_count >= min_g:
                status |= STATUS_ACCEL_INVALID
                phi_acc = _NAN
            last = self._last_raw[j]
            # != on floats: a NaN register counts as changed, as in the batch form.
            if last is None or (a0 != last[0] or a1 != last[1] or a2 != last[2]
                                or g0 != last[3] or g1 != last[4] or g2 != last[5]):
                self._t_fresh[j] = t_now
            self._last_raw[j] = (a0, a1, a2, g0, g1, g2)
            if self._hold_us > 0 and t_now - self._t_fresh[j] >= self._hold_us:
                dead[j] = True
                if self._filters is not None:
                    self._filters[j].reset()
                acc.append(_NAN)
                rate.append(_NAN)
                filt.append(_NAN)
                continue
            acc.append(phi_acc)
            rate.append(w)
            filt.append(phi_acc if step is None else step(phi_acc, w, dt))
        if not finite:
            status |= STATUS_NAN_INPUT
        any_dead = dead[0] or dead[1] or dead[2] or dead[3]
        if any_dead:
            status |= STATUS_IMU_DEAD
        gamma_deg = filt[3]
        gamma = gamma_deg * DEG_TO_RAD
        cg, sg = _cos(gamma), _sin(gamma)
        lg = self._leg_geoms
        # Each leg's row once, shared by every leg set.
        rows = (
            lls_leg_row(lg[0], cg, sg, filt[0] * DEG_TO_RAD, _cos, _sin),
            lls_leg_row(lg[1], cg, sg, filt[1] * DEG_TO_RAD, _cos, _sin),
            lls_leg_row(lg[2], cg, sg, filt[2] * DEG_TO_RAD, _cos, _sin),
        )
        lls = {}
        for name, legs in self._sets:
            hit = any_dead and (dead[3] or any(dead[k] for k in legs))
            alive = _usable_legs(legs, [dead[k] for k in legs], dead[3]) if hit else legs
            if len(alive) >= 2:
                x, y, cond, st = lls_float_from_sums(lls_sums([rows[k] for k in alive]), cfg.lls_cond_limit)
            else:
                x, y, cond, st = _NAN, _NAN, _INF, 0
            L = _lengths(self._geom_floats, x, y, gamma, _cos, _sin, _sqrt)
            (lo0, hi0), (lo1, hi1), (lo2, hi2) = self._lim
            if st == 0 and x == x and not (lo0 <= L[0] <= hi0 and lo1 <= L[1] <= hi1 and lo2 <= L[2] <= hi2):
                st |= STATUS_LENGTH_RANGE  # (a NaN pose is already flagged as rank-deficient)
            if hit:
                st |= STATUS_IMU_DEAD
            lls[name] = (x, y, gamma_deg, tuple(L), cond, st)
            status |= st
        nr = None
        if pot_raw is not None:
            lengths = []
            valid = True
            for k in range(3):
                p = pot_raw[k]
                if not 0 <= p <= self._full[k]:
                    status |= STATUS_LENGTH_RANGE
                    valid = False
                lo, hi = self._lim[k]
                lengths.append(lo + float(p) / self._full[k] * (hi - lo))
            pose, conv, steps, self._guess = _nr_track_step(
                self.rig.mechanism, cfg, self._guess, lengths, self._nr_first, valid
            )
            self._nr_first = self._nr_first and not conv
            if not conv:
                status |= STATUS_NR_NOT_CONVERGED
            nr = (pose[0], pose[1], pose[2] * RAD_TO_DEG, conv, steps)
        return Estimate(int(t_us), tuple(acc), tuple(rate), tuple(filt), lls, nr, status)
