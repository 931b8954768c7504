"""Observed angles (hil.core.estimation.observe) against hil.core.imu's forward model (round trips over
random poses), scipy's rotations and finite differences of the rotations."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hil.core.estimation.observe import (
    OBS_NO_GRAVITY,
    OBS_OK,
    OBS_UNOBSERVABLE,
    ObservationError,
    planar_angle,
    planar_rate,
    platform_rates,
    platform_tilt,
    ujoint_angles,
    ujoint_rates,
    ujoint_rotation,
)
from hil.core.imu import angular_rate, specific_force
from hil.core.kinematics.interface import rotation_rpy
from hil.core.rig import accel_angle, body_rate, resolve_rig

G_DOWN_Z = np.array([0.0, 0.0, -9.80665])
N = 400


def _mountings(rng, n):
    return Rotation.random(n, random_state=rng).as_matrix()


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def test_planar_angle_and_rate_round_trip_through_the_model_for_any_mounting():
    rng = np.random.default_rng(1)
    gravity = np.array([0.0, -9.80665, 0.0])
    theta = rng.uniform(-np.pi, np.pi, N)
    rate = rng.normal(0, 2.0, N)
    mounts = _mountings(rng, N)
    rot = rotation_rpy(0.0, 0.0, theta)
    omega = np.stack([0 * rate, 0 * rate, rate], -1)
    f_s = specific_force(rot, np.zeros(3), gravity, mounts)
    w_s = angular_rate(rot, omega, mounts)
    got = np.array([planar_angle(f_s[i], mounts[i], gravity) for i in range(N)])
    np.testing.assert_allclose(_wrap(got - theta), 0, atol=1e-9)
    np.testing.assert_allclose([planar_rate(w_s[i], mounts[i]) for i in range(N)], rate, atol=1e-9)


def test_planar_angle_is_the_rigs_eq3():
    rig = resolve_rig("planar_3rpr_paper")
    f = np.random.default_rng(2).normal(0, 9.8, (50, 3))
    for i, imu in enumerate(rig.imus):
        np.testing.assert_array_equal(accel_angle(rig, i, f), planar_angle(f, imu.R_body_sensor, rig.gravity_base))
        np.testing.assert_array_equal(body_rate(rig, i, f), planar_rate(f, imu.R_body_sensor))
        # eq. (3) as printed for the paper's mounting (sensor x along the plane normal)
        np.testing.assert_allclose(_wrap(planar_angle(f, imu.R_body_sensor, rig.gravity_base)
                                         - np.arctan2(f[:, 1], f[:, 2])), 0, atol=1e-12)


def _u_frames(rng, n, min_tilt=0.2):
    """Random U-joint frames whose first axis is at least `min_tilt` (sine) away from vertical."""
    frames = Rotation.random(4 * n, random_state=rng).as_matrix()
    first = frames[..., :, 0]
    frames = frames[np.hypot(first[:, 0], first[:, 1]) > min_tilt]
    return frames[:n]


def _principal_u1(frames, rng):
    """u1 drawn on the half-turn around the U zero that observe returns, 0.1 rad from its ends."""
    up_u = np.einsum("nji,j->ni", frames, [0.0, 0.0, 1.0])
    beta = np.arctan2(up_u[:, 2], up_u[:, 1])
    side = np.where(up_u[:, 2] >= 0, -1.0, 1.0)
    centre = beta + side * np.pi / 2
    return centre + rng.uniform(-np.pi / 2 + 0.1, np.pi / 2 - 0.1, len(frames))


def test_ujoint_angles_round_trip_through_the_model_over_random_poses():
    rng = np.random.default_rng(3)
    frames = _u_frames(rng, N)
    u1 = _wrap(_principal_u1(frames, rng))
    u2 = rng.uniform(-np.pi, np.pi, len(frames))
    offsets = _mountings(rng, len(frames))
    mounts = _mountings(rng, len(frames))
    legs = ujoint_rotation(frames, u1, u2, offsets)
    f_s = specific_force(legs, np.zeros(3), G_DOWN_Z, mounts) * rng.uniform(0.5, 2.0, (len(frames), 1))
    got1, got2, status = ujoint_angles(f_s, mounts, frames, G_DOWN_Z, offsets)
    ok = status == OBS_OK
    assert ok.mean() > 0.99  # only a second axis within 1e-6 of vertical is flagged
    np.testing.assert_allclose(_wrap(got1 - u1)[ok], 0, atol=1e-9)
    np.testing.assert_allclose(_wrap(got2 - u2)[ok], 0, atol=1e-9)


def test_ujoint_convention_is_intrinsic_x_then_y_in_scipy():
    rng = np.random.default_rng(4)
    frames = _u_frames(rng, 50)
    u1, u2 = rng.uniform(-1.5, 1.5, 50), rng.uniform(-3, 3, 50)
    legs = ujoint_rotation(frames, u1, u2)
    ref = frames @ Rotation.from_euler("XY", np.stack([u1, u2], -1)).as_matrix()
    np.testing.assert_allclose(legs, ref, atol=1e-12)


def test_ujoint_angles_of_a_horizontal_first_axis_are_the_closed_form():
    # U = identity: first axis x, second y, both horizontal; static f = (−s2·c1, s1, c1·c2)·|g|
    rng = np.random.default_rng(5)
    f = rng.normal(0, 1, (N, 3))
    f[:, 2] = np.abs(f[:, 2]) + 0.1  # the U zero's half-turn: the leg's z axis upwards
    u1, u2, status = ujoint_angles(f, np.eye(3), np.eye(3), G_DOWN_Z)
    assert np.all(status == OBS_OK)
    np.testing.assert_allclose(u1, np.arctan2(f[:, 1], np.hypot(f[:, 0], f[:, 2])), atol=1e-12)
    np.testing.assert_allclose(u2, np.arctan2(-f[:, 0], f[:, 2]), atol=1e-12)


def test_a_vertical_first_axis_flags_u1_unobservable_and_still_gives_u2():
    rng = np.random.default_rng(6)
    # first axis along base z (up), second along base x at u1 = 0
    frame = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    u1, u2 = rng.uniform(-3, 3, 50), rng.uniform(-1.4, 1.4, 50)
    legs = ujoint_rotation(frame, u1, u2)
    f_s = specific_force(legs, np.zeros(3), G_DOWN_Z, np.eye(3))
    # the reading does not depend on u1 at all
    np.testing.assert_allclose(f_s, specific_force(ujoint_rotation(frame, 0 * u1, u2), np.zeros(3), G_DOWN_Z,
                                                   np.eye(3)), atol=1e-12)
    got1, got2, status = ujoint_angles(f_s, np.eye(3), frame, G_DOWN_Z)
    assert np.all(status & OBS_UNOBSERVABLE) and np.all(np.isnan(got1))
    np.testing.assert_allclose(_wrap(got2 - u2), 0, atol=1e-9)


def test_a_dead_sensor_is_flagged_not_an_angle():
    u1, u2, status = ujoint_angles(np.zeros((2, 3)), np.eye(3), np.eye(3), G_DOWN_Z)
    assert np.all(np.isnan(u1)) and np.all(np.isnan(u2)) and np.all(status & OBS_NO_GRAVITY)
    roll, pitch, status = platform_tilt(np.zeros(3), np.eye(3), G_DOWN_Z)
    assert np.isnan(roll) and np.isnan(pitch) and status & OBS_NO_GRAVITY


def _rotvec_rate(rot_fn, t, h=1e-6):
    """Angular velocity in the base frame by central differences of rotations: log(R(t+h)·R(t−h)ᵀ)/2h."""
    return Rotation.from_matrix(rot_fn(t + h) @ np.swapaxes(rot_fn(t - h), -1, -2)).as_rotvec() / (2 * h)


def test_ujoint_rates_round_trip_and_match_finite_differences():
    rng = np.random.default_rng(7)
    frames = _u_frames(rng, N)
    n = len(frames)
    u1, u2 = rng.uniform(-3, 3, n), rng.uniform(-3, 3, n)
    u1d, u2d = rng.normal(0, 2, n), rng.normal(0, 2, n)
    offsets, mounts = _mountings(rng, n), _mountings(rng, n)

    def leg(t):
        return ujoint_rotation(frames, u1 + u1d * t, u2 + u2d * t, offsets)

    omega = _rotvec_rate(leg, 0.0)
    w_s = angular_rate(leg(0.0), omega, mounts)
    got1, got2, spin = ujoint_rates(w_s, mounts, u2, offsets)
    np.testing.assert_allclose(got1, u1d, atol=1e-6)
    np.testing.assert_allclose(got2, u2d, atol=1e-6)
    np.testing.assert_allclose(spin, 0, atol=1e-6)
    # the exact base-frame rate u1'·a1 + u2'·a2(u1) round-trips to 1e-9
    a1 = frames[..., :, 0]
    a2 = ujoint_rotation(frames, u1, 0 * u2)[..., :, 1]
    exact = u1d[:, None] * a1 + u2d[:, None] * a2
    got1, got2, spin = ujoint_rates(angular_rate(leg(0.0), exact, mounts), mounts, u2, offsets)
    np.testing.assert_allclose(got1, u1d, atol=1e-9)
    np.testing.assert_allclose(got2, u2d, atol=1e-9)
    np.testing.assert_allclose(spin, 0, atol=1e-9)


def test_platform_tilt_round_trips_and_matches_scipy_euler():
    rng = np.random.default_rng(8)
    rpy = np.stack([rng.uniform(-np.pi, np.pi, N), rng.uniform(-1.5, 1.5, N), rng.uniform(-np.pi, np.pi, N)], -1)
    rot = rotation_rpy(rpy[:, 0], rpy[:, 1], rpy[:, 2])
    # the convention: scipy's extrinsic xyz (= intrinsic ZYX) Euler angles
    np.testing.assert_allclose(Rotation.from_matrix(rot).as_euler("xyz"), rpy, atol=1e-9)
    mounts = _mountings(rng, N)
    f_s = specific_force(rot, np.zeros(3), G_DOWN_Z, mounts)
    roll, pitch, status = platform_tilt(f_s, mounts, G_DOWN_Z)
    assert np.all(status == OBS_OK)
    np.testing.assert_allclose(_wrap(roll - rpy[:, 0]), 0, atol=1e-9)
    np.testing.assert_allclose(pitch, rpy[:, 1], atol=1e-9)
    # gravity along +z (a z-down base) is the same tilt
    roll2, pitch2, _ = platform_tilt(specific_force(rot, np.zeros(3), -G_DOWN_Z, mounts), mounts, -G_DOWN_Z)
    np.testing.assert_allclose(_wrap(roll2 - roll), 0, atol=1e-12)
    np.testing.assert_allclose(pitch2, pitch, atol=1e-12)


def test_platform_tilt_flags_gimbal_lock_and_refuses_a_tilted_base():
    rot = rotation_rpy(0.3, np.pi / 2, 0.1)
    roll, pitch, status = platform_tilt(specific_force(rot, np.zeros(3), G_DOWN_Z, np.eye(3)), np.eye(3), G_DOWN_Z)
    assert np.isnan(roll) and status & OBS_UNOBSERVABLE and pitch == pytest.approx(np.pi / 2, abs=1e-6)
    with pytest.raises(ObservationError, match=r"gravity_base \[0.0, -9.80665, 0.0\] m/s² is not along the base z"):
        platform_tilt(np.ones(3), np.eye(3), [0.0, -9.80665, 0.0])


def test_platform_rates_round_trip_and_match_finite_differences():
    rng = np.random.default_rng(9)
    rpy = np.stack([rng.uniform(-3, 3, N), rng.uniform(-1.4, 1.4, N), rng.uniform(-3, 3, N)], -1)
    rates = rng.normal(0, 1.5, (N, 3))
    mounts = _mountings(rng, N)

    def rot(t):
        p = rpy + rates * t
        return rotation_rpy(p[:, 0], p[:, 1], p[:, 2])

    omega_base = _rotvec_rate(rot, 0.0)
    w_s = angular_rate(rot(0.0), omega_base, mounts)
    omega_body, got = platform_rates(w_s, mounts, rpy[:, 0], rpy[:, 1])
    np.testing.assert_allclose(got, rates, atol=1e-5)
    np.testing.assert_allclose(omega_body, np.einsum("nji,nj->ni", rot(0.0), omega_base), atol=1e-12)
    # round trip with the exact body rate E·rates
    sr, cr, sp, cp = np.sin(rpy[:, 0]), np.cos(rpy[:, 0]), np.sin(rpy[:, 1]), np.cos(rpy[:, 1])
    exact = np.stack([rates[:, 0] - sp * rates[:, 2], cr * rates[:, 1] + sr * cp * rates[:, 2],
                      -sr * rates[:, 1] + cr * cp * rates[:, 2]], -1)
    w_b_s = np.einsum("nji,nj->ni", mounts, exact)
    np.testing.assert_allclose(platform_rates(w_b_s, mounts, rpy[:, 0], rpy[:, 1])[1], rates, atol=1e-9)


def test_angles_are_exact_for_a_reading_of_any_magnitude_but_not_for_accelerating_bodies():
    # a static reading scaled by any positive factor gives the same angles; an accelerating
    # body's reading does not (gravity only gives angles at rest): the model and the
    # observation are not inverse to each other beyond statics
    rot = rotation_rpy(0.4, -0.2, 1.0)
    f = specific_force(rot, np.zeros(3), G_DOWN_Z, np.eye(3))
    r1 = platform_tilt(f, np.eye(3), G_DOWN_Z)[:2]
    r2 = platform_tilt(3.7 * f, np.eye(3), G_DOWN_Z)[:2]
    np.testing.assert_allclose(r1, r2, atol=1e-15)
    moving = specific_force(rot, [2.0, 0.0, 0.0], G_DOWN_Z, np.eye(3))
    assert abs(platform_tilt(moving, np.eye(3), G_DOWN_Z)[1] - 0.2 * -1) > math.radians(5)
