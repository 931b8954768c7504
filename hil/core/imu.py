"""The ideal IMU: what an accelerometer and a gyro fixed on a rigid body read, noise-free.

One model for every mechanism kind (docs/architecture.md, "Frames and IMUs"):

    f_s = R_body_sensorᵀ · R_bodyᵀ · (a_point − g_base)      specific force, sensor frame
    w_s = R_body_sensorᵀ · R_bodyᵀ · ω_base                   body rate, sensor frame

R_body (..., 3, 3) is the body frame in the base frame (columns: body axes in base
coordinates) and ω_base its angular velocity in the base frame, both as the kinematics give
them (`BodyMotion` of hil.core.kinematics.interface); a_point is the base-frame acceleration of
the mount point (the kind's `point_motion`), g_base the rig's gravity vector. Both readings
are linear, so they come out in the unit of their input (m/s² in, m/s² out; rad/s or °/s).

`specific_force` and `angular_rate` are the reference, over full rotations (SO(3)) and
vectorised over leading axes. The products are written out component by component (no BLAS,
no FMA), so that for a planar body, R_body = Rz(theta) with its exact zeros and ones, they
give bit for bit the numbers of the planar fast form `planar_readings` beside them: the
emulator's IMU bank uses that form to read a whole block of every IMU of a planar rig at
once, and tests/emulator/test_sensor_models.py checks it equal to the reference.
"""

from __future__ import annotations

import numpy as np

from hil.core.kinematics.interface import BodyMotion


def rotate_transposed(rot, vec) -> np.ndarray:
    """rotᵀ · vec for rotations (..., 3, 3) and vectors (..., 3), broadcast over leading axes.

    Each component is R[0, i]·v0 + R[1, i]·v1 + R[2, i]·v2, summed in that order."""
    rot = np.asarray(rot, dtype=float)
    vec = np.asarray(vec, dtype=float)
    v0, v1, v2 = vec[..., 0], vec[..., 1], vec[..., 2]
    # each component summed into its place in the result (the emulator's small blocks: no np.stack)
    out = np.empty(np.broadcast_shapes(rot.shape[:-2], vec.shape[:-1]) + (3,))
    for i in range(3):
        o = out[..., i]
        np.multiply(rot[..., 0, i], v0, out=o)
        o += rot[..., 1, i] * v1
        o += rot[..., 2, i] * v2
    return out


def specific_force(rotation, accel_point, gravity_base, R_body_sensor) -> np.ndarray:
    """f_s = R_body_sensorᵀ · R_bodyᵀ · (a_point − g_base), (..., 3), the unit of the inputs."""
    a = np.asarray(accel_point, dtype=float) - np.asarray(gravity_base, dtype=float)
    return rotate_transposed(R_body_sensor, rotate_transposed(rotation, a))


def angular_rate(rotation, angular_velocity, R_body_sensor) -> np.ndarray:
    """w_s = R_body_sensorᵀ · R_bodyᵀ · ω_base, (..., 3), the unit of the input."""
    return rotate_transposed(R_body_sensor, rotate_transposed(rotation, angular_velocity))


def ideal_readings(motion: BodyMotion, body: int, accel_point_mm_s2, gravity_base_mps2, R_body_sensor):
    """Ideal (f_s m/s², w_s rad/s), each (..., 3), of an IMU on body `body` of a `BodyMotion`
    whose mount point accelerates at `accel_point_mm_s2` (..., 3) in the base frame."""
    f_s = specific_force(motion.rotations[..., body, :, :], np.asarray(accel_point_mm_s2, dtype=float) * 1e-3,
                         gravity_base_mps2, R_body_sensor)
    w_s = angular_rate(motion.rotations[..., body, :, :], motion.angular_velocity[..., body, :], R_body_sensor)
    return f_s, w_s


# --- on a moving base ----------------------------------------------------------------------


def moving_base_terms(base_omega, base_alpha, base_accel_mm_s2, base_rotation, gravity_world_mps2,
                      point_mm, point_velocity_mm_s):
    """What a moving base adds to the readings of an IMU whose mount point is at `point_mm`
    moving at `point_velocity_mm_s` relative to the base (both in the base frame), as base-frame
    vectors (..., 3): (the point's extra acceleration in mm/s², gravity in the base frame in m/s²).

    With the base's angular velocity ω, angular acceleration α and origin acceleration a_O, all in
    its own frame, and its attitude R_WB (base_rotation, columns = base axes in the world), the
    point's world acceleration seen in the base frame is its relative one plus
    a_O + α × p + ω × (ω × p) + 2·ω × v (transport and Coriolis), and gravity is R_WBᵀ·g_W. The
    IMU then reads `specific_force(R_body, a_rel + extra, g_base, R_bs)`, and its gyro the body's
    relative rate plus ω (`angular_rate`): the one model on the world motion."""
    w = np.asarray(base_omega, dtype=float)
    p = np.asarray(point_mm, dtype=float)
    wp = np.cross(w, p)
    extra = (np.asarray(base_accel_mm_s2, dtype=float) + np.cross(base_alpha, p) + np.cross(w, wp)
             + 2.0 * np.cross(w, point_velocity_mm_s))
    gravity = np.einsum("...ji,j->...i", np.asarray(base_rotation, dtype=float),
                        np.asarray(gravity_world_mps2, dtype=float))
    return extra, gravity


# --- the planar special case ---------------------------------------------------------------


def planar_readings(theta, rate, alpha, origin_accel_mm_s2, mount_body_mm, gravity_base_mps2, R_body_sensor,
                    gyro_rate=None) -> np.ndarray:
    """Fast form of `specific_force` and `angular_rate` for planar bodies, many IMUs at once.

    theta, rate, alpha (N, K): each IMU's body angle (rad), rate (rad/s) and angular
    acceleration (rad/s²) about the plane normal; origin_accel_mm_s2 (2, N, K): the in-plane
    acceleration of each body frame's origin; mount_body_mm (2, K): the in-plane mount point in
    its body frame; R_body_sensor (K, 3, 3); gyro_rate (N, K): the rate in the unit wanted for
    the gyro (default `rate`). Returns (K, N, 6): f_s (m/s²) and w_s.

    The reference's special case R_body = Rz(theta), ω = (0, 0, rate), with the mount point's
    planar acceleration a_O + α × r − rate²·r (r = Rz(theta)·p; the kinematics' `point_motion`
    of a planar body, which also has no z component). Rz(theta)ᵀ is written out without its
    zero products, which add exact zeros in the reference, and the mounting goes through the
    reference's own `rotate_transposed`: the numbers are the reference's, bit for bit."""
    c, s = np.cos(theta), np.sin(theta)
    px, py = mount_body_mm
    ox, oy = origin_accel_mm_s2
    g = np.asarray(gravity_base_mps2, dtype=float)
    R = np.asarray(R_body_sensor, dtype=float)
    rx = c * px - s * py
    ry = s * px + c * py
    w2 = rate * rate
    ax = (ox - alpha * ry - w2 * rx) * 1e-3 - g[0]
    ay = (oy + alpha * rx - w2 * ry) * 1e-3 - g[1]
    k = R.shape[0]
    out = np.empty((k, ax.shape[0], 6))
    # f_b = Rz(theta)ᵀ · (a − g), with a_z = 0; then f_s = R_body_sensorᵀ · f_b per IMU
    fb = np.empty(ax.shape + (3,))
    fb[..., 0] = c * ax + s * ay
    fb[..., 1] = c * ay - s * ax
    fb[..., 2] = -g[2]
    out[..., :3] = rotate_transposed(R, fb).transpose(1, 0, 2)
    # w_s = R_body_sensorᵀ · (0, 0, rate): the sensor axes' components along z
    gyro = rate if gyro_rate is None else gyro_rate
    np.multiply(np.asarray(gyro).T[:, :, None], R[:, 2, None, :], out=out[..., 3:])
    return out
