"""The estimation chain one sample at a time: ``StreamingEstimator.update``, the streaming form
of hil.core.estimation.pipeline's ``estimate_batch`` with the same numbers (tested), in plain
floats for the planar chain (per-sample numpy calls would cost more than the maths). The
chain, its units and its status bits are described in hil.core.estimation.pipeline and
hil.core.estimation.chain."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hil.core.estimation.accel import DEG_TO_RAD, RAD_TO_DEG, eq3_angle_deg, imu_coefficients
from hil.core.estimation.attitude import MahonyAttitude, platform_readings
from hil.core.estimation.chain import (
    STATUS_ACCEL_INVALID,
    STATUS_DT_GAP,
    STATUS_IMU_DEAD,
    STATUS_LENGTH_RANGE,
    STATUS_NAN_INPUT,
    STATUS_NR_NOT_CONVERGED,
    STATUS_UNOBSERVABLE,
    _hold_us,
    _layout,
    _leg_body_index,
    _lls_status,
    _nr_track_step,
    _orientation_options,
    _platform_index,
    _usable_legs,
    _yaw_index,
    leg_set_name,
    orientation_leg_sets,
)
from hil.core.estimation.complementary import ComplementaryFilter
from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.kalman import KalmanAngleFilter
from hil.core.estimation.streaming_spatial import SpatialStep
from hil.core.estimation.streaming_spatial import applies as spatial_step_applies
from hil.core.estimation.lls import leg_geometry, lls_float_from_sums, lls_leg_row, lls_sums
from hil.core.estimation.observe import (
    OBS_NO_GRAVITY,
    OBS_UNOBSERVABLE,
    platform_rates,
    hinge_angle,
    hinge_rate,
    platform_tilt,
    ujoint_angles,
    ujoint_rates,
    up_sign,
)
from hil.core.rig import Rig


@dataclass(slots=True)
class Estimate:
    """One sample's output of ``StreamingEstimator.update``.

    ``lls`` maps a leg-set name (``lls2``, see `leg_set_name`) to (x_mm, y_mm, gamma_deg, lengths_mm, residual_mm,
    status); ``nr`` is (x_mm, y_mm, gamma_deg, converged, iterations, status: NR's own bits, as
    ``Estimates.nr_status``, residual_mm: as ``Estimates.nr_residual_mm``) or None without pots (gamma_deg: a spatial kind's yaw; the pose NaN
    where NR did not converge); ``pose`` maps each method to its pose tuple (mm, rad) in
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
        return KalmanAngleFilter(config.kalman_q[j], config.kalman_r[j], config.kalman_p0, config.kalman_variant)
    return None


class StreamingEstimator:
    """The chain one sample at a time; same numbers as ``estimate_batch``."""

    def __init__(self, rig: Rig, config: EstimatorConfig, *, fast: bool = True):
        """`fast=False` keeps the general spatial form (the reference of hil.core.estimation.streaming_spatial)."""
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
        self._no_imu_cols = [c for b in self._layout if b.model == "none" for c in b.cols]
        if self._ujoint:
            imus = [rig.imus[b.imu] for b in self._ujoint]
            self._uj_rbs = np.stack([imu.R_body_sensor for imu in imus])
            self._uj_U = np.stack([b.frames[0] for b in self._ujoint])
            self._uj_L = np.stack([b.frames[1] for b in self._ujoint])
            self._uj_lsb = np.array([[imu.accel_lsb_mps2 / 9.80665, imu.gyro_lsb_dps] for imu in imus])
        self._sets = [(leg_set_name(s), tuple(k - 1 for k in s)) for s in orientation_leg_sets(mech, config)]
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
        if fast and not self._planar and spatial_step_applies(self._layout):
            # U-joint legs and a tilt platform (the 6-UPS) in plain floats, tested equal to update's
            self.update = SpatialStep(self, Estimate).update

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
            if b.model != "hinge":
                continue
            imu = rig.imus[b.imu]
            s = np.array([float(v) for v in imu_raw[b.imu][:6]])
            theta, obs = hinge_angle(s[:3], imu.R_body_sensor, b.frames[0], rig.gravity_base)
            w = float(hinge_rate(s[3:] * imu.gyro_lsb_dps, imu.R_body_sensor))
            mag = math.sqrt(float(np.sum(s[:3] ** 2))) * imu.accel_lsb_mps2 / 9.80665
            status |= self._place(b, (float(theta) * RAD_TO_DEG,), (w,), mag, int(obs), dt, t_now, imu_raw, acc,
                                  rate, filt, dead)
            finite = finite and bool(np.all(np.isfinite(s)))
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
            # clipped as np.clip does, NaN kept (min/max would turn a NaN quaternion's into 90°)
            sp = -2 * (x_ * z_ - w_ * y_)
            filt[b.cols[1]] = math.asin(-1.0 if sp < -1.0 else 1.0 if sp > 1.0 else sp) * RAD_TO_DEG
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
        for c in self._no_imu_cols:
            acc[c] = rate[c] = filt[c] = _NAN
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
        pose, conv, steps, self._guess, residual = _nr_track_step(self._mech, cfg, self._guess, lengths,
                                                                  self._nr_first, valid)
        self._nr_first = self._nr_first and not conv
        nr_bits = (0 if conv else STATUS_NR_NOT_CONVERGED) | (0 if valid else STATUS_LENGTH_RANGE)
        g = pose[self._yaw_index] if self._yaw_index is not None else pose[2]
        return (pose[0], pose[1], g * RAD_TO_DEG, conv, steps, nr_bits, residual), tuple(pose), status | nr_bits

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
