"""The streaming chain of a spatial kind with U-joint legs and a tilt-sensed platform (the
6-UPS bench: 7 IMUs) in plain floats: `StreamingEstimator.update`'s spatial form (its
`_spatial_angles`, `_place` and `_orientation`) with the per-body constants computed once, the
observation in hil.core.estimation.observe_float, and every leg set of a sample solved
in one call of the kind's `forward_orientation_sets_float` where the kind has it (its per-leg
terms are the same for every set). Tested equal to the general spatial form
(tests/estimation/test_streaming_spatial.py) and, through it, to `estimate_batch`.

A Mahony-filtered platform runs its filter's own plain-float update (hil.core.estimation.attitude).
"""

from __future__ import annotations

import math

import numpy as np

from hil.core.estimation.accel import DEG_TO_RAD, RAD_TO_DEG
from hil.core.estimation.chain import (
    STATUS_ACCEL_INVALID,
    STATUS_AMBIGUOUS,
    STATUS_DT_GAP,
    STATUS_IMU_DEAD,
    STATUS_INCONSISTENT,
    STATUS_LENGTH_RANGE,
    STATUS_LLS_RANK,
    STATUS_NAN_INPUT,
    STATUS_UNOBSERVABLE,
    _usable_legs,
)
from hil.core.estimation.observe import OBS_NO_GRAVITY, OBS_UNOBSERVABLE
from hil.core.estimation.observe_float import (
    platform_constants,
    platform_rates_float,
    platform_tilt_float,
    ujoint_angles_float,
    ujoint_constants,
    ujoint_rates_float,
)
from hil.core.kinematics.interface import DK_AMBIGUOUS, DK_INCONSISTENT, DK_INVALID_INPUT, DK_SINGULAR

_INF, _NAN = math.inf, math.nan
_G = 9.80665


def applies(layout) -> bool:
    """Whether this form covers the layout: U-joint legs and a platform sensed by its tilt
    (filtered per angle, or by the Mahony 3-D attitude filter) only."""
    return bool(layout) and all(b.model in ("ujoint", "tilt", "mahony") for b in layout) and any(
        b.model in ("tilt", "mahony") for b in layout)


_LEG, _TILT, _MAHONY = 0, 1, 2
_MODELS = {"ujoint": _LEG, "tilt": _TILT, "mahony": _MAHONY}


def _mahony_step(f, R, w0, w1, w2, a0, a1, a2, roll_deg, pitch_deg, dt):
    """`StreamingEstimator._place`'s Mahony step: the readings (gyro in rad/s) in the platform
    frame (`platform_readings`, R row-major), the filter's update, its roll and pitch (degrees;
    NaN before the filter starts, as the batch form's `rpy_of_rotation`)."""
    gyro = (R[0] * w0 + R[1] * w1 + R[2] * w2, R[3] * w0 + R[4] * w1 + R[5] * w2, R[6] * w0 + R[7] * w1 + R[8] * w2)
    if abs(roll_deg) < _INF and abs(pitch_deg) < _INF:
        accel = (R[0] * a0 + R[1] * a1 + R[2] * a2, R[3] * a0 + R[4] * a1 + R[5] * a2,
                 R[6] * a0 + R[7] * a1 + R[8] * a2)
    else:
        accel = (_NAN, _NAN, _NAN)  # invalid: the sample is skipped, as in the batch form
    w_, x_, y_, z_ = f.update(gyro, accel, dt)
    s = -2 * (x_ * z_ - w_ * y_)
    return (math.atan2(2 * (y_ * z_ + w_ * x_), 1 - 2 * (x_ * x_ + y_ * y_)) * RAD_TO_DEG,
            math.asin(-1.0 if s < -1.0 else 1.0 if s > 1.0 else s) * RAD_TO_DEG)


def _lls_status_float(dk: int) -> int:
    """`chain._lls_status` of one sample's DK_* bits."""
    st = STATUS_LLS_RANK if dk & (DK_SINGULAR | DK_INVALID_INPUT) else 0
    if dk & DK_AMBIGUOUS:
        st |= STATUS_AMBIGUOUS
    if dk & DK_INCONSISTENT:
        st |= STATUS_INCONSISTENT
    return st


class SpatialStep:
    """`update` of a `StreamingEstimator` whose layout `applies`: shares the estimator's state
    (filters, dead-IMU tracking, yaw warm starts, NR track)."""

    def __init__(self, est, estimate_cls):
        self._est, self._estimate = est, estimate_cls
        rig = est.rig
        # per body: (index, imu, model (_LEG, _TILT, _MAHONY), constants, accel LSB, gyro LSB, cols,
        # filters)
        self._bodies = []
        for b in est._layout:
            imu = rig.imus[b.imu]
            if b.model == "ujoint":
                consts = ujoint_constants(imu.R_body_sensor, b.frames[0], rig.gravity_base, b.frames[1])
            else:
                consts = platform_constants(imu.R_body_sensor, rig.gravity_base)
            filters = est._filters[b.index]  # one per angle column, or None each without a filter
            self._bodies.append((b.index, b.imu, _MODELS[b.model], consts, imu.accel_lsb_mps2,
                                 imu.gyro_lsb_dps, b.cols, filters if filters[0] is not None else None))
        self._n_angles = sum(len(b.cols) for b in est._layout)
        mech = est._mech
        # a kind-specific fast form, optional (interface.Mechanism.forward_orientation says so)
        self._sets_call = getattr(mech, "forward_orientation_sets_float", None)
        opts = dict(est._opts)
        if self._sets_call is not None and opts.get("length_limits_mm") is not None:
            lim = np.broadcast_to(np.asarray(opts["length_limits_mm"], dtype=float), (len(rig.actuators), 2))
            opts["length_limits_mm"] = tuple((float(lo), float(hi)) for lo, hi in lim)
        self._opts = opts
        self._leg_bodies = [(name, legs, tuple(est._leg_body[k] for k in legs)) for name, legs in est._sets]
        self._all_alive = [(name, legs, False) for name, legs in est._sets]
        self._all_sets = [(name, legs) for name, legs in est._sets if len(legs) >= 2]

    def update(self, t_us: int, imu_raw, pot_raw=None):
        est = self._est
        status = 0
        t_now = int(t_us)
        if est._last_t is None:
            dt = 0.0
        else:
            dt = (t_now - est._last_t) / 1e6
            if dt <= 0.0:
                status, dt = STATUS_DT_GAP, 0.0
            elif dt > est.config.max_dt_s:
                status, dt = STATUS_DT_GAP, est.config.max_dt_s
        est._last_t = t_now
        n_a = self._n_angles
        acc, rate, filt = [0.0] * n_a, [0.0] * n_a, [0.0] * n_a
        dead = None
        finite = True
        min_g, hold = est._min_g, est._hold_us
        last_raw, dead_at = est._last_raw, est._dead_at
        for j, idx, model, consts, alsb, glsb, cols, filters in self._bodies:
            s = imu_raw[idx]
            regs = (float(s[0]), float(s[1]), float(s[2]), float(s[3]), float(s[4]), float(s[5]))
            a0, a1, a2, g0, g1, g2 = regs
            mag2 = a0 * a0 + a1 * a1 + a2 * a2
            if model == _LEG:
                ang0, ang1, obs = ujoint_angles_float(consts, a0, a1, a2)
                w0, w1 = ujoint_rates_float(consts, g0 * glsb, g1 * glsb, g2 * glsb, ang1)
                mag_g = math.sqrt(mag2) * (alsb / _G)
            else:
                ang0, ang1, obs = platform_tilt_float(consts, a0, a1, a2)
                w0, w1 = platform_rates_float(consts, g0 * glsb, g1 * glsb, g2 * glsb, ang0, ang1)
                mag_g = math.sqrt(mag2) * alsb / _G
            finite = finite and mag2 - mag2 == 0.0 and g0 - g0 == 0.0 and g1 - g1 == 0.0 and g2 - g2 == 0.0
            # `StreamingEstimator._place`
            if obs & OBS_NO_GRAVITY:
                mag_g = 0.0
            if not mag_g >= min_g:
                status |= STATUS_ACCEL_INVALID
                p0 = p1 = _NAN
            else:
                p0, p1 = ang0 * RAD_TO_DEG, ang1 * RAD_TO_DEG
                if obs & OBS_UNOBSERVABLE:
                    status |= STATUS_UNOBSERVABLE
            # `StreamingEstimator._fresh`: a NaN register never equals the last one (changed)
            if regs != last_raw[j]:
                dead_at[j] = t_now + hold if hold > 0 else _INF
            last_raw[j] = regs
            c0, c1 = cols
            if not t_now < dead_at[j]:
                if dead is None:
                    dead = [False] * len(self._bodies)
                dead[j] = True
                if filters:
                    for f in filters:
                        f.reset()
                acc[c0] = acc[c1] = rate[c0] = rate[c1] = filt[c0] = filt[c1] = _NAN
                continue
            acc[c0], acc[c1], rate[c0], rate[c1] = p0, p1, w0, w1
            if model == _MAHONY:
                gk = glsb * DEG_TO_RAD
                filt[c0], filt[c1] = _mahony_step(filters[0], consts[0], g0 * gk, g1 * gk, g2 * gk, a0, a1, a2, p0, p1,
                                                  dt)
            elif filters:
                filt[c0] = filters[0].update(p0, w0, dt)
                filt[c1] = filters[1].update(p1, w1, dt)
            else:
                filt[c0], filt[c1] = p0, p1
        if not finite:
            status |= STATUS_NAN_INPUT
        if dead is not None:
            status |= STATUS_IMU_DEAD
        lls, poses = self._orientation(filt, dead)
        for v in lls.values():
            status |= v[5]
        nr = None
        if pot_raw is not None:
            nr, poses["nr"], status = est._nr(pot_raw, status)
        return self._estimate(t_now, tuple(acc), tuple(rate), tuple(filt), lls, nr, status, poses)

    def _orientation(self, filt, dead):
        """`StreamingEstimator._orientation`, every leg set in one call where the kind allows."""
        est = self._est
        mech, plat, yaw_index = est._mech, est._platform, est._yaw_index
        ang = [v * DEG_TO_RAD for v in filt]
        takes_yaw, yaws = est._takes_yaw, est._yaw
        if dead is None:
            jobs, solvable = self._all_alive, self._all_sets  # a leg set has ≥ 2 legs (EstimatorConfig)
        else:
            jobs = []  # (name, legs used, hit)
            for name, legs, bodies in self._leg_bodies:
                hit = dead[plat] or any(dead[j] for j in bodies)
                alive = _usable_legs(legs, [dead[j] for j in bodies], dead[plat]) if hit else legs
                jobs.append((name, alive, hit))
            solvable = [(name, alive) for name, alive, _ in jobs if len(alive) >= 2]
        results = {}
        if solvable:
            if self._sets_call is not None:
                out = self._sets_call(ang, [a for _, a in solvable],
                                      [yaws[name] if takes_yaw else 0.0 for name, _ in solvable], **self._opts)
            else:
                out = [mech.forward_orientation_float(ang, alive, **self._opts,
                                                      **({"yaw_guess": yaws[name]} if takes_yaw else {}))
                       for name, alive in solvable]
            results = {name: r for (name, _), r in zip(solvable, out)}
        nan_pose = (_NAN,) * len(mech.pose_coordinates)
        lengths_float, lim = mech.lengths_float, est._lim
        lls, poses = {}, {}
        for name, _, hit in jobs:
            if name in results:
                pose, residual, dk = results[name]
                st = _lls_status_float(dk)
            else:
                pose, residual, st = nan_pose, _NAN, 0
            L = lengths_float(pose)
            reach = True  # False for a NaN pose
            for v, (lo, hi) in zip(L, lim):
                if not lo <= v <= hi:
                    reach = False
                    break
            if pose[0] == pose[0] and not reach:
                st |= STATUS_LENGTH_RANGE
            if takes_yaw and reach:
                yaws[name] = pose[yaw_index]
            if hit:
                st |= STATUS_IMU_DEAD
            g = (pose[yaw_index] if yaw_index is not None else pose[2]) * RAD_TO_DEG
            lls[name] = (pose[0], pose[1], g, tuple(L), residual, st)
            poses[name] = tuple(pose)
        return lls, poses
