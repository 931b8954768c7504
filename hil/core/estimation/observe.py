"""Observed angles from one IMU on a body: the inverse of hil.core.imu's model, for each kind of body.

Pure functions over arrays (leading axes "..."); angles in radians, rates in the unit of the
gyro reading. A reading is first rotated into the body frame, f_b = R_body_sensor · f_s and
w_b = R_body_sensor · w_s. Gravity gives angles only while the body is not accelerating much;
only the direction of the specific force is used, so any unit works.

- Planar body (the 3-RPR's legs and platform): the general form of eq. (3),
  theta = atan2(up_y, up_x) − atan2(f_b_y, f_b_x) with up = −g_base (in-plane part), and the
  rate about the plane normal, (w_b)_z.
- U-joint leg (a U-P-S leg): the leg frame is R_leg = U · Rx(u1) · Ry(u2) · L, where U (3×3,
  base frame) is the U joint's frame (column 0 the first, base-fixed axis; column 1 the second
  axis at u1 = 0), u1 turns about the first axis, u2 about the second (carried by u1), and L
  is a fixed offset of the kind's leg frame (identity by default). Gravity fixes both angles
  when the first axis is not vertical; when it is vertical, u1 does not change the leg's
  attitude to gravity, so u1 is NaN and flagged OBS_UNOBSERVABLE (u2 still comes out). Of the
  two solutions, u1 is returned on the half-turn that contains the U joint's zero (u1 = 0); the
  mirrored one is 2β − u1 (β below). The gyro gives u1' and u2' (given u2).
- Hinged body (a spatial leg turning about one base-fixed axis: the 3-RPS's legs, the 3-RRS's
  cranks): the body frame is R = F · Rz(theta), F (3×3, base frame) the kind's frame at
  theta = 0 with column 2 the hinge axis; eq. (3)'s general form with up replaced by
  Fᵀ·(−g_base), and the rate (w_b)_z. Gravity gives theta while the axis is not vertical.
- Platform (spatial kinds): roll and pitch of R = Rz(yaw)·Ry(pitch)·Rx(roll) from gravity
  (pitch in [−π/2, π/2]; yaw is unobservable from gravity) and the body rate, with the Euler
  angle rates. Needs gravity along the base z axis.

Each angle function returns a status (...) of OBS_* bits; a flagged angle is NaN, never a
silent value.
"""

from __future__ import annotations

import math

import numpy as np

from hil.errors import HilError
from hil.core.kinematics.interface import wrap_angle

OBS_OK = 0
OBS_UNOBSERVABLE = 1  # the angle does not change the reading (an axis along gravity, gimbal lock)
OBS_NO_GRAVITY = 2  # the reading is too small to carry a direction (dead sensor, free fall)
OBS_INCONSISTENT = 4  # no attitude gives this reading's direction (acceleration): clipped to the nearest

# Below this sine of the angle between an axis and gravity (or this fraction of the reading's
# magnitude), the angle is flagged unobservable: its error grows as 1 / that sine.
MIN_SINE = 1e-6


class ObservationError(HilError):
    """A body whose angles gravity cannot give in the rig's configuration."""


_wrap = wrap_angle  # the bench's one wrap, [−π, π)


def body_frame(R_body_sensor, reading) -> np.ndarray:
    """R_body_sensor · reading (..., 3): a sensor-frame reading in the body frame."""
    R = np.asarray(R_body_sensor, dtype=float)
    v = np.asarray(reading, dtype=float)
    return np.stack([R[..., i, 0] * v[..., 0] + R[..., i, 1] * v[..., 1] + R[..., i, 2] * v[..., 2]
                     for i in range(3)], axis=-1)


def _unit(v):
    v = np.asarray(v, dtype=float)
    n = np.sqrt(np.sum(v * v, axis=-1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n[..., None], n


# --- planar bodies ---------------------------------------------------------------------------


def planar_angle(f_s, R_body_sensor, gravity_base):
    """Eq. (3), general form: the body angle (rad, in [−π, π)) about the plane normal."""
    up = -np.asarray(gravity_base, dtype=float)
    f = np.asarray(f_s, dtype=float)
    R = np.asarray(R_body_sensor, dtype=float)
    fbx = f @ R[0]
    fby = f @ R[1]
    return _wrap(math.atan2(up[1], up[0]) - np.arctan2(fby, fbx))


def planar_rate(w_s, R_body_sensor):
    """The rate about the plane normal, (R_body_sensor · w_s)_z, in the unit of the input."""
    return np.asarray(w_s, dtype=float) @ np.asarray(R_body_sensor, dtype=float)[2]


# --- hinged bodies ---------------------------------------------------------------------------


def hinge_angle(f_s, R_body_sensor, frame, gravity_base):
    """(theta, status) (...) of a body R = frame · Rz(theta) from its accelerometer reading:
    the planar eq. (3) in the hinge's own plane (static f_b = Rz(−theta)·Fᵀ·up·|g|)."""
    up = body_frame(np.swapaxes(np.asarray(frame, dtype=float), -1, -2), -np.asarray(gravity_base, dtype=float))
    fb = body_frame(R_body_sensor, f_s)
    norm = np.hypot(fb[..., 0], fb[..., 1])
    dead = ~(norm > 0) | ~np.isfinite(norm)
    # the hinge axis along gravity: theta does not change the reading
    vertical = np.hypot(up[..., 0], up[..., 1]) < MIN_SINE * np.linalg.norm(up, axis=-1)
    theta = _wrap(np.arctan2(up[..., 1], up[..., 0]) - np.arctan2(fb[..., 1], fb[..., 0]))
    status = np.where(dead, OBS_NO_GRAVITY, 0) | np.where(vertical & ~dead, OBS_UNOBSERVABLE, 0)
    return np.where(dead | vertical, np.nan, theta), np.asarray(status, dtype=np.int64)


def hinge_rate(w_s, R_body_sensor):
    """The rate about the hinge axis (the body's z axis), in the unit of the input."""
    return body_frame(R_body_sensor, w_s)[..., 2]


# --- U-joint legs ----------------------------------------------------------------------------


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def ujoint_rotation(u_frame, u1, u2, leg_offset=None) -> np.ndarray:
    """The leg frame R_leg = U · Rx(u1) · Ry(u2) · L (..., 3, 3): this module's convention."""
    r = np.asarray(u_frame, dtype=float) @ _rx(np.asarray(u1, dtype=float)) @ _ry(np.asarray(u2, dtype=float))
    return r if leg_offset is None else r @ np.asarray(leg_offset, dtype=float)


def _cross_frame(reading, R_body_sensor, leg_offset):
    m = body_frame(R_body_sensor, reading)
    return m if leg_offset is None else body_frame(leg_offset, m)


# Ry(−π/2) maps x to z and keeps y: Rz(u1)·Ry(u2) = P·Rx(u1)·Ry(u2)·Pᵀ with P = Ry(−π/2).
_X_TO_Z = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


def ujoint_frame(mechanism, leg: int):
    """(U, L) of leg `leg` (0-based) of a kind with U-joint legs, in this module's convention.

    A kind whose leg frames are R_k = R0_k·Rz(u1)·Ry(u2), R0_k = (x0, y0, a_k) with a_k the U
    joint's first axis (the 6-UPS, hil/core/kinematics/stewart_6ups.py), is R_k = U·Rx(u1)·Ry(u2)·L
    with U = R0_k·P and L = Pᵀ, P = Ry(−π/2): the same u1, u2. R0_k comes from the kind's public
    `u_axes` and `leg_directions` (x0 is the direction at u1 = u2 = 0; y0 = a_k × x0)."""
    n_legs = sum(1 for b in mechanism.bodies if b.role == "leg")
    x0 = np.asarray(mechanism.leg_directions(np.zeros(2 * n_legs)), dtype=float)[leg]
    a = np.asarray(mechanism.u_axes, dtype=float)[leg]
    r0 = np.column_stack([x0, np.cross(a, x0), a])
    return r0 @ _X_TO_Z, _X_TO_Z.T.copy()


def ujoint_angles(f_s, R_body_sensor, u_frame, gravity_base, leg_offset=None):
    """(u1, u2, status) (...) of a U-joint leg from its accelerometer reading (..., 3).

    With up_U = Uᵀ·(−g)/|g| and m = L·R_body_sensor·f_s/|f_s| (= Ry(u2)ᵀ·Rx(u1)ᵀ·up_U when static):
    m_y = ρ·cos(u1 − β) with ρ = |(up_U,y, up_U,z)|, β = atan2(up_U,z, up_U,y), and then u2 is
    the turn about y that takes m to Rx(u1)ᵀ·up_U. ρ = 0 is a vertical first axis."""
    up = -np.asarray(gravity_base, dtype=float)
    up = up / np.linalg.norm(up)
    up_u = body_frame(np.swapaxes(np.asarray(u_frame, dtype=float), -1, -2), up)
    rho = np.hypot(up_u[..., 1], up_u[..., 2])
    beta = np.arctan2(up_u[..., 2], up_u[..., 1])
    m, norm = _unit(_cross_frame(f_s, R_body_sensor, leg_offset))
    status = np.zeros(np.broadcast_shapes(m.shape[:-1], rho.shape), dtype=np.int64)
    dead = ~(norm > 0) | ~np.isfinite(norm)
    status = status | np.where(dead, OBS_NO_GRAVITY, 0)
    vertical = rho < MIN_SINE
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = m[..., 1] / rho
        inconsistent = np.abs(ratio) > 1.0 + 1e-12
        # the half-turn of u1 that contains u1 = 0: beta − acos when up_U,z ≥ 0, else beta + acos
        side = np.where(up_u[..., 2] >= 0.0, -1.0, 1.0)
        u1 = _wrap(beta + side * np.arccos(np.clip(ratio, -1.0, 1.0)))
        wx = np.broadcast_to(up_u[..., 0], u1.shape)
        wz = np.where(vertical, 0.0, -np.sin(u1) * up_u[..., 1] + np.cos(u1) * up_u[..., 2])
        u2 = _wrap(np.arctan2(wx, wz) - np.arctan2(m[..., 0], m[..., 2]))
    # u2 is lost when the second axis is vertical: m and Rx(u1)ᵀ·up_U then both lie along y
    second_vertical = np.hypot(m[..., 0], m[..., 2]) < MIN_SINE
    status = status | np.where(vertical | second_vertical, OBS_UNOBSERVABLE, 0)
    status = status | np.where(inconsistent & ~vertical & ~dead, OBS_INCONSISTENT, 0)
    u1 = np.where(vertical | dead, np.nan, u1)
    u2 = np.where(second_vertical | dead, np.nan, u2)
    return u1, u2, status


def ujoint_rates(w_s, R_body_sensor, u2, leg_offset=None):
    """(u1', u2', spin) (...) of a U-joint leg from its gyro reading (..., 3) and the angle u2.

    In the cross frame the leg turns at ω = u1'·(cos u2, 0, sin u2) + u2'·(0, 1, 0); `spin` is
    the rate about the remaining axis (−sin u2, 0, cos u2), zero for an ideal U joint."""
    w = _cross_frame(w_s, R_body_sensor, leg_offset)
    c, s = np.cos(u2), np.sin(u2)
    return c * w[..., 0] + s * w[..., 2], w[..., 1], -s * w[..., 0] + c * w[..., 2]


# --- platforms -------------------------------------------------------------------------------


def up_sign(gravity_base) -> float:
    """+1 when the base z axis points up (gravity along −z), −1 when down; ObservationError otherwise."""
    g = np.asarray(gravity_base, dtype=float)
    norm = float(np.linalg.norm(g))
    if not norm > 0 or math.hypot(g[0], g[1]) > 1e-9 * norm:
        raise ObservationError(
            f"gravity_base {g.tolist()} m/s² is not along the base z axis: roll and pitch from gravity "
            "need the base z axis vertical")
    return -math.copysign(1.0, g[2])


def platform_tilt(f_s, R_body_sensor, gravity_base):
    """(roll, pitch, status) (...) of a platform from its accelerometer reading (..., 3).

    Static, f_b = Rᵀ·up = Rx(−roll)·Ry(−pitch)·(0, 0, 1)·|g|: roll = atan2(f_y, f_z),
    pitch = atan2(−f_x, |(f_y, f_z)|). At pitch = ±90° roll is unobservable (gimbal lock)."""
    m, norm = _unit(body_frame(R_body_sensor, f_s) * up_sign(gravity_base))
    dead = ~(norm > 0) | ~np.isfinite(norm)
    yz = np.hypot(m[..., 1], m[..., 2])
    locked = yz < MIN_SINE
    roll = np.where(locked | dead, np.nan, np.arctan2(m[..., 1], m[..., 2]))
    pitch = np.where(dead, np.nan, np.arctan2(-m[..., 0], yz))
    status = np.where(dead, OBS_NO_GRAVITY, 0) | np.where(locked & ~dead, OBS_UNOBSERVABLE, 0)
    return roll, pitch, status.astype(np.int64)


def platform_rates(w_s, R_body_sensor, roll, pitch):
    """(omega_body (..., 3), euler_rates (..., 3)): the body rate in the platform frame and
    (roll', pitch', yaw') of R = Rz(yaw)·Ry(pitch)·Rx(roll), which omega_body = E·rates gives:
    omega_body = (roll' − sin p·yaw', cos r·pitch' + sin r·cos p·yaw', −sin r·pitch' + cos r·cos p·yaw').
    At pitch = ±90° the rates are not finite (gimbal lock)."""
    w = body_frame(R_body_sensor, w_s)
    cr, sr = np.cos(roll), np.sin(roll)
    cp = np.cos(pitch)
    with np.errstate(invalid="ignore", divide="ignore"):
        yaw_rate = (sr * w[..., 1] + cr * w[..., 2]) / cp
        rates = np.stack([w[..., 0] + np.sin(pitch) * yaw_rate, cr * w[..., 1] - sr * w[..., 2], yaw_rate], axis=-1)
    return w, rates
