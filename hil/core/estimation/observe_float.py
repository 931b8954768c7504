"""Plain-float forms of hil.core.estimation.observe for one reading at a time (the streaming
chain of a spatial kind: per-call numpy costs more than the maths): the same terms as
`ujoint_angles` / `ujoint_rates` and `platform_tilt` / `platform_rates`, tested equal to them
(tests/estimation/test_streaming_spatial.py). The per-body constants (up in the U frame, ρ, β,
the half-turn side, the reading's rotation into the cross frame) are computed once by
`ujoint_constants` / `platform_constants`. Angles in radians, rates in the gyro reading's unit.
"""

from __future__ import annotations

import math

import numpy as np

from hil.core.estimation.observe import (
    MIN_SINE,
    OBS_INCONSISTENT,
    OBS_NO_GRAVITY,
    OBS_UNOBSERVABLE,
    body_frame,
    up_sign,
)
_acos, _atan2, _cos, _sin, _sqrt, _hypot = math.acos, math.atan2, math.cos, math.sin, math.sqrt, math.hypot
_PI, _TWO_PI, _NAN = math.pi, 2.0 * math.pi, math.nan


def ujoint_constants(R_body_sensor, u_frame, gravity_base, leg_offset=None) -> tuple:
    """The per-leg constants of `ujoint_angles_float`: (M row-major (9 floats, the reading into
    the cross frame, L·R_body_sensor), up_U (3), ρ, β, side, vertical)."""
    up = -np.asarray(gravity_base, dtype=float)
    up = up / np.linalg.norm(up)
    up_u = body_frame(np.swapaxes(np.asarray(u_frame, dtype=float), -1, -2), up)
    R = np.asarray(R_body_sensor, dtype=float)
    M = R if leg_offset is None else np.asarray(leg_offset, dtype=float) @ R
    rho = float(np.hypot(up_u[1], up_u[2]))
    return (tuple(float(v) for v in M.ravel()), tuple(float(v) for v in up_u), rho,
            float(np.arctan2(up_u[2], up_u[1])), -1.0 if up_u[2] >= 0.0 else 1.0, rho < MIN_SINE)


def ujoint_angles_float(consts, f0, f1, f2):
    """`ujoint_angles` of one reading (floats): (u1, u2, status)."""
    M, (up0, up1, up2), rho, beta, side, vertical = consts
    v0 = M[0] * f0 + M[1] * f1 + M[2] * f2
    v1 = M[3] * f0 + M[4] * f1 + M[5] * f2
    v2 = M[6] * f0 + M[7] * f1 + M[8] * f2
    norm = _sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if not (norm > 0 and norm - norm == 0.0):
        return _NAN, _NAN, OBS_NO_GRAVITY  # (the caller needs no other bit of a dead reading)
    m0, m1, m2 = v0 / norm, v1 / norm, v2 / norm
    status = 0
    if vertical:
        u1, wz, status = _NAN, 0.0, OBS_UNOBSERVABLE
    else:
        ratio = m1 / rho
        if abs(ratio) > 1.0 + 1e-12:
            status = OBS_INCONSISTENT
        u1 = beta + side * _acos(1.0 if ratio > 1.0 else -1.0 if ratio < -1.0 else ratio)
        u1 = (u1 + _PI) % _TWO_PI - _PI
        wz = -_sin(u1) * up1 + _cos(u1) * up2
    u2 = (_atan2(up0, wz) - _atan2(m0, m2) + _PI) % _TWO_PI - _PI
    if _hypot(m0, m2) < MIN_SINE:
        u2, status = _NAN, status | OBS_UNOBSERVABLE
    return u1, u2, status


def ujoint_rates_float(consts, w0, w1, w2, u2):
    """(u1', u2') of `ujoint_rates` for one gyro reading (floats, any unit) and the angle u2."""
    M = consts[0]
    x = M[0] * w0 + M[1] * w1 + M[2] * w2
    y = M[3] * w0 + M[4] * w1 + M[5] * w2
    z = M[6] * w0 + M[7] * w1 + M[8] * w2
    return _cos(u2) * x + _sin(u2) * z, y


def platform_constants(R_body_sensor, gravity_base) -> tuple:
    """The per-platform constants of `platform_tilt_float`: (R_body_sensor row-major, up sign)."""
    return tuple(float(v) for v in np.asarray(R_body_sensor, dtype=float).ravel()), up_sign(gravity_base)


def platform_tilt_float(consts, f0, f1, f2):
    """`platform_tilt` of one reading (floats): (roll, pitch, status)."""
    R, up = consts
    v0 = (R[0] * f0 + R[1] * f1 + R[2] * f2) * up
    v1 = (R[3] * f0 + R[4] * f1 + R[5] * f2) * up
    v2 = (R[6] * f0 + R[7] * f1 + R[8] * f2) * up
    norm = _sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if not (norm > 0 and norm - norm == 0.0):
        return _NAN, _NAN, OBS_NO_GRAVITY
    m0, m1, m2 = v0 / norm, v1 / norm, v2 / norm
    yz = _hypot(m1, m2)
    if yz < MIN_SINE:
        return _NAN, _atan2(-m0, yz), OBS_UNOBSERVABLE
    return _atan2(m1, m2), _atan2(-m0, yz), 0


def platform_rates_float(consts, w0, w1, w2, roll, pitch):
    """(roll', pitch') of `platform_rates` for one gyro reading (floats) at roll, pitch (rad)."""
    R = consts[0]
    x = R[0] * w0 + R[1] * w1 + R[2] * w2
    y = R[3] * w0 + R[4] * w1 + R[5] * w2
    z = R[6] * w0 + R[7] * w1 + R[8] * w2
    cr, sr, cp = _cos(roll), _sin(roll), _cos(pitch)
    yaw_rate = (sr * y + cr * z) / cp if cp != 0.0 else math.copysign(math.inf, sr * y + cr * z)
    return x + _sin(pitch) * yaw_rate, cr * y - sr * z
