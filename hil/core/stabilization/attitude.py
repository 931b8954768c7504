"""A body's world roll and pitch from one IMU, and the platform pose that keeps the camera level.

Angles follow the spatial kinds' convention, R = Rz(yaw)·Ry(pitch)·Rx(roll) (ZYX); the IMU's
gyro and accelerometer are taken in the body frame (the rig's R_body_sensor applied by the
caller), rad/s and m/s².
"""

from __future__ import annotations

import math

import numpy as np

from hil.core.kinematics.interface import rotation_rpy, rpy_of_rotation


def euler_rates(roll: float, pitch: float, w_body) -> tuple[float, float]:
    """d(roll)/dt and d(pitch)/dt (rad/s) of a ZYX attitude from the body rates w_body (3,):
    the Euler-angle kinematics, exact for any attitude away from pitch = ±90°."""
    p, q, r = (float(v) for v in w_body)
    sr, cr = math.sin(roll), math.cos(roll)
    return p + (q * sr + r * cr) * math.tan(pitch), q * cr - r * sr


def tilt_of_specific_force(f_body) -> tuple[float, float]:
    """(roll, pitch) rad of a body at rest whose accelerometer reads f_body (3,): the specific
    force is Rᵀ·(−g), +1 g along the body's z when level."""
    fx, fy, fz = (float(v) for v in f_body)
    return math.atan2(fy, fz), math.atan2(-fx, math.hypot(fy, fz))


class ComplementaryAttitude:
    """World roll and pitch: the gyro's Euler rates integrated, pulled towards the
    accelerometer's tilt with time constant `tau_s`, and the gyro's bias on each angle
    integrated out of the same error (a PI complementary filter, critically damped: k_p = 1/τ,
    k_i = k_p²/4), so a bias leaves no standing tilt error. The accelerometer's vibration and
    lever-arm terms at the rotor harmonics are attenuated by about 1/(ω·tau_s)."""

    def __init__(self, tau_s: float):
        self.tau_s = float(tau_s)
        self.roll = 0.0
        self.pitch = 0.0
        self.bias = [0.0, 0.0]  # rad/s on d(roll)/dt, d(pitch)/dt
        self.rates = (0.0, 0.0)
        self._t_s: float | None = None

    def update(self, t_s: float, w_body, f_body) -> tuple[float, float]:
        tilt = tilt_of_specific_force(f_body)
        raw = euler_rates(self.roll, self.pitch, w_body)
        if self._t_s is None:
            self.roll, self.pitch = tilt
            self._t_s = t_s
            self.rates = raw
            return self.roll, self.pitch
        dt = max(0.0, t_s - self._t_s)
        self._t_s = t_s
        kp = 1.0 / self.tau_s
        ki = 0.25 * kp * kp
        self.rates = (raw[0] - self.bias[0], raw[1] - self.bias[1])
        e_roll, e_pitch = tilt[0] - self.roll, tilt[1] - self.pitch
        self.roll += (self.rates[0] + kp * e_roll) * dt
        self.pitch += (self.rates[1] + kp * e_pitch) * dt
        self.bias[0] -= ki * e_roll * dt
        self.bias[1] -= ki * e_pitch * dt
        return self.roll, self.pitch


def levelling_pose(home_pose, base_roll: float, base_pitch: float) -> np.ndarray:
    """The platform pose relative to the base (x y z roll pitch yaw, mm and rad) that makes the
    platform's world attitude a pure yaw when the base's is Rz(ψ)·Ry(pitch)·Rx(roll):
    R_rel = Rx(−roll)·Ry(−pitch)·Rz(ψ_home) gives R_base·R_rel = Rz(ψ + ψ_home), whatever ψ.
    The position is the home pose's."""
    home = np.asarray(home_pose, dtype=float)
    r_rel = rotation_rpy(-base_roll, 0.0, 0.0) @ rotation_rpy(0.0, -base_pitch, 0.0) @ rotation_rpy(0.0, 0.0, home[5])
    out = home.copy()
    out[3:6] = rpy_of_rotation(r_rel)
    return out
