"""A platform's attitude from its IMU: Mahony's explicit complementary filter on SO(3).

The filter (Mahony, Hamel, Pflimlin 2008, IMU form) keeps a unit quaternion q (w, x, y, z) of
the platform frame in the base frame and a gyro bias b (rad/s). Per sample, with the gyro
reading ω and the accelerometer reading a, both in the platform frame:

    v = R(q)ᵀ·up                     the expected direction of −g in the platform frame
    e = (a/|a|) × v                  the attitude error gravity sees
    b ← b − k_I·e·dt
    q ← normalise(q + ½·q ⊗ (0, ω − b + k_P·e)·dt)

It is the algorithm of `ahrs.filters.Mahony.updateIMU` written in plain floats (tests check
the two agree on the same data to 1e-9 per quaternion component; the library is the reference,
this form is what a streaming chain can afford per sample). Unlike the library, a zero gyro
reading is filtered like any other and a non-finite sample is skipped (the state holds), as in
the joint-angle filters. The filter starts at the roll and pitch of its first accelerometer
reading (yaw 0), or at `q0`: the first finite sample sets the state (as phi(0) = phi_acc(0)
in eq. 4), the next ones update it.

Gravity fixes roll and pitch only: without a magnetometer, yaw is the integral of the gyro,
drifts with its bias, and is unobservable. The outputs are roll and pitch of
R = Rz(yaw)·Ry(pitch)·Rx(roll); yaw is NaN and `yaw_observable` False.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hil.core.estimation.observe import body_frame, platform_tilt, up_sign
from hil.core.kinematics.interface import quaternion_wxyz, rotation_rpy, rpy_of_rotation

_INF = math.inf


@dataclass
class AttitudeTrack:
    """Batch output: `quaternion_wxyz` (N, 4); `roll`, `pitch` (N,) rad; `yaw` (N,) NaN (no
    magnetometer); `gyro_bias` (N, 3) rad/s; `yaw_observable` False."""

    quaternion_wxyz: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    gyro_bias: np.ndarray
    yaw_observable: bool = False


class MahonyAttitude:
    """Streaming form: `update(gyro_rad_s, accel, dt_s) -> (w, x, y, z)` for readings already
    in the platform frame (see `platform_readings`); `up_z` is +1 for gravity along −z."""

    __slots__ = ("k_p", "k_i", "up_z", "q0", "q", "b")

    def __init__(self, k_p: float = 1.0, k_i: float = 0.3, q0=None, up_z: float = 1.0):
        self.k_p, self.k_i, self.up_z = float(k_p), float(k_i), float(up_z)
        self.q0 = None if q0 is None else tuple(float(v) for v in q0)
        self.q = None
        self.b = (0.0, 0.0, 0.0)

    def reset(self) -> None:
        self.q, self.b = None, (0.0, 0.0, 0.0)

    def _start(self, ax: float, ay: float, az: float):
        if self.q0 is not None:
            return self.q0
        roll, pitch, _ = platform_tilt(np.array([ax, ay, az]), np.eye(3), [0.0, 0.0, -self.up_z])
        q = quaternion_wxyz(rotation_rpy(float(np.nan_to_num(roll)), float(pitch), 0.0))
        return tuple(float(v) for v in q)

    def update(self, gyro_rad_s, accel, dt_s: float):
        gx, gy, gz = (float(v) for v in gyro_rad_s)
        ax, ay, az = (float(v) for v in accel)
        if not all(abs(v) < _INF for v in (gx, gy, gz, ax, ay, az, dt_s)):
            return self.q if self.q is not None else (math.nan,) * 4  # skipped: the state holds
        norm = math.sqrt(ax * ax + ay * ay + az * az)
        if self.q is None:
            if norm == 0.0 and self.q0 is None:
                return (math.nan,) * 4
            self.q = self._start(ax, ay, az)
            return self.q
        w, x, y, z = self.q
        bx, by, bz = self.b
        if norm > 0.0:
            ax, ay, az = ax / norm, ay / norm, az / norm
            u = self.up_z  # v = R(q)ᵀ·(0, 0, u): the third row of R(q), times u
            vx = 2.0 * (x * z - w * y) * u
            vy = 2.0 * (w * x + y * z) * u
            vz = (1.0 - 2.0 * (x * x + y * y)) * u
            ex, ey, ez = ay * vz - az * vy, az * vx - ax * vz, ax * vy - ay * vx
            bx, by, bz = bx - self.k_i * ex * dt_s, by - self.k_i * ey * dt_s, bz - self.k_i * ez * dt_s
            ox, oy, oz = gx - bx + self.k_p * ex, gy - by + self.k_p * ey, gz - bz + self.k_p * ez
        else:
            ox, oy, oz = gx - bx, gy - by, gz - bz
        h = 0.5 * dt_s
        w, x, y, z = (w + h * (-x * ox - y * oy - z * oz), x + h * (w * ox + y * oz - z * oy),
                      y + h * (w * oy - x * oz + z * ox), z + h * (w * oz + x * oy - y * ox))
        n = math.sqrt(w * w + x * x + y * y + z * z)
        self.q = (w / n, x / n, y / n, z / n)
        self.b = (bx, by, bz)
        return self.q


def platform_readings(gyro_s, accel_s, R_body_sensor):
    """A platform IMU's sensor-frame readings (..., 3) rotated into the platform frame."""
    return body_frame(R_body_sensor, gyro_s), body_frame(R_body_sensor, accel_s)


def quaternion_rotation(q) -> np.ndarray:
    """R(q) (..., 3, 3) of unit quaternions (w, x, y, z)."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def attitude_batch(gyro_rad_s, accel, dt_s, gravity_base, k_p: float = 1.0, k_i: float = 0.3,
                   q0=None) -> AttitudeTrack:
    """The filter over a recording: readings (N, 3) in the platform frame, dt (N,) s
    (``dt_s[0]`` unused). The same steps as `MahonyAttitude.update`, sample by sample."""
    gyro = np.asarray(gyro_rad_s, dtype=float)
    acc = np.asarray(accel, dtype=float)
    dt = np.broadcast_to(np.asarray(dt_s, dtype=float), gyro.shape[:1])
    f = MahonyAttitude(k_p, k_i, q0, up_sign(gravity_base))
    n = gyro.shape[0]
    quat = np.empty((n, 4))
    bias = np.empty((n, 3))
    for i, (g, a, d) in enumerate(zip(gyro.tolist(), acc.tolist(), dt.tolist())):
        quat[i] = f.update(g, a, d)
        bias[i] = f.b
    rpy = rpy_of_rotation(quaternion_rotation(quat))
    return AttitudeTrack(quat, rpy[:, 0], rpy[:, 1], np.full(n, np.nan), bias)
