"""Accelerometer-only body angle, the general form of eq. (3), and angle unwrapping.

Each equation is written once as plain arithmetic so the same function serves the
batch form (numpy arrays, ``np.arctan2``) and the streaming form (floats,
``math.atan2``); both give the same numbers.
"""

from __future__ import annotations

import math

import numpy as np

from hil.core.kinematics.interface import wrap_deg
from hil.core.rig import Rig

RAD_TO_DEG = 180.0 / math.pi
DEG_TO_RAD = math.pi / 180.0


def eq3_angle_deg(up_angle_rad, fbx, fby, atan2):
    """Eq. (3), general form: theta = atan2(up) − atan2(f_b_y, f_b_x), in degrees, wrapped."""
    return wrap_deg((up_angle_rad - atan2(fby, fbx)) * RAD_TO_DEG)


def imu_coefficients(rig: Rig, imu_index: int):
    """Plain floats for one IMU: rows 0 and 1 of R_body_sensor (body x, y of a reading),
    row 2 (body z: the rate of eq. 4), the LSB scales and the in-plane 'up' angle."""
    up_angle, rows = rig._imu_floats
    r0, r1, r2, accel_lsb, gyro_lsb = rows[imu_index]
    return up_angle, r0, r1, r2, accel_lsb, gyro_lsb


def accel_angle_deg(rig: Rig, imu_index: int, accel_raw):
    """Batch: body angle (deg) from raw accelerometer counts (N, 3) of one IMU.

    Counts need no scaling: eq. (3) uses only the direction of the reading.
    Returns (angle_deg (N,), in-plane magnitude in g (N,)) — a magnitude near 0 means
    the angle is meaningless (dead sensor, free fall, plane normal to gravity).
    """
    up, r0, r1, _, lsb, _ = imu_coefficients(rig, imu_index)
    f = np.asarray(accel_raw, dtype=float)
    fbx = f[..., 0] * r0[0] + f[..., 1] * r0[1] + f[..., 2] * r0[2]
    fby = f[..., 0] * r1[0] + f[..., 1] * r1[1] + f[..., 2] * r1[2]
    mag_g = np.sqrt(fbx * fbx + fby * fby) * (lsb / 9.80665)
    return eq3_angle_deg(up, fbx, fby, np.arctan2), mag_g


def body_rate_dps(rig: Rig, imu_index: int, gyro_raw):
    """Batch: body rate about the plane normal (deg/s) from raw gyro counts (N, 3)."""
    _, _, _, r2, _, lsb = imu_coefficients(rig, imu_index)
    w = np.asarray(gyro_raw, dtype=float)
    return (w[..., 0] * r2[0] + w[..., 1] * r2[1] + w[..., 2] * r2[2]) * lsb


def unwrap_turns(angle_deg):
    """Batch: whole turns to add so that consecutive angles differ by less than 180°.

    Returns K (N,) with ``angle + 360·K`` continuous (K integer-valued).
    """
    a = np.asarray(angle_deg, dtype=float)
    k = np.zeros_like(a)
    if a.shape[0] > 1:
        k[1:] = -np.cumsum(np.round(np.diff(a) / 360.0))
    return k
