"""The platform attitude filter against the ahrs library's Mahony filter on the same synthetic
data, and the joint-angle filters over any number of angles."""

import math

import numpy as np
import pytest

from hil.core.estimation.attitude import MahonyAttitude, attitude_batch, platform_readings, quaternion_rotation
from hil.core.estimation.complementary import ComplementaryFilter, complementary_batch
from hil.core.estimation.kalman import KalmanAngleFilter, kalman_batch, kalman_batch_vectorised
from hil.core.imu import angular_rate, specific_force
from hil.core.kinematics.interface import quaternion_wxyz, rotation_rpy

ahrs = pytest.importorskip("ahrs")

G = np.array([0.0, 0.0, -9.80665])
RATE_HZ = 200.0


def _synthetic(n=2000, seed=0, bias=(0.02, -0.015, 0.01)):
    """A platform rocking in roll, pitch and yaw; ideal readings from hil.core.imu plus noise and a
    gyro bias. Returns truth rpy (N, 3), sensor-frame gyro and accel (N, 3), the mounting."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / RATE_HZ
    roll, pitch, yaw = 0.4 * np.sin(1.1 * t), 0.3 * np.sin(0.7 * t + 0.5), 0.5 * t
    rd, pd, yd = 0.44 * np.cos(1.1 * t), 0.21 * np.cos(0.7 * t + 0.5), 0.5 + 0 * t
    sr, cr, sp, cp = np.sin(roll), np.cos(roll), np.sin(pitch), np.cos(pitch)
    omega_body = np.stack([rd - sp * yd, cr * pd + sr * cp * yd, -sr * pd + cr * cp * yd], -1)
    rot = rotation_rpy(roll, pitch, yaw)
    omega_base = np.einsum("nij,nj->ni", rot, omega_body)
    mount = rotation_rpy(0.1, -0.2, 2.0)  # a skewed mounting: the readings must be rotated back
    accel = specific_force(rot, rng.normal(0, 0.05, (n, 3)), G, mount) + rng.normal(0, 0.03, (n, 3))
    gyro = angular_rate(rot, omega_base, mount) + np.asarray(bias) @ mount + rng.normal(0, 0.002, (n, 3))
    return np.stack([roll, pitch, yaw], -1), gyro, accel, mount


def _ahrs_mahony(gyro, accel, q0, k_p, k_i):
    ref = ahrs.filters.Mahony(k_P=k_p, k_I=k_i, frequency=RATE_HZ)
    q = np.empty((len(gyro), 4))
    q[0] = q0
    for i in range(1, len(gyro)):
        q[i] = ref.updateIMU(q[i - 1], gyr=gyro[i], acc=accel[i], dt=1.0 / RATE_HZ)
    return q


def test_mahony_agrees_with_the_ahrs_library_on_the_same_data():
    truth, gyro_s, accel_s, mount = _synthetic()
    gyro, accel = platform_readings(gyro_s, accel_s, mount)
    q0 = quaternion_wxyz(rotation_rpy(0.05, -0.05, 0.0))
    track = attitude_batch(gyro, accel, np.full(len(gyro), 1.0 / RATE_HZ), G, k_p=1.0, k_i=0.3, q0=q0)
    ref = _ahrs_mahony(gyro, accel, q0, 1.0, 0.3)
    ref *= np.sign(ref[:, :1]) * np.sign(track.quaternion_wxyz[:, :1])  # q and −q are one rotation
    np.testing.assert_allclose(track.quaternion_wxyz, ref, atol=1e-9)


def test_roll_and_pitch_track_the_truth_and_yaw_is_flagged_unobservable():
    truth, gyro_s, accel_s, mount = _synthetic(seed=1)
    gyro, accel = platform_readings(gyro_s, accel_s, mount)
    track = attitude_batch(gyro, accel, 1.0 / RATE_HZ, G, k_p=1.0, k_i=0.3)
    settled = slice(400, None)  # after the bias integral has converged
    err_roll = (track.roll - truth[:, 0] + np.pi) % (2 * np.pi) - np.pi
    assert np.max(np.abs(err_roll[settled])) < math.radians(1.5)
    assert np.max(np.abs(track.pitch - truth[:, 1])[settled]) < math.radians(1.5)
    assert track.yaw_observable is False and np.all(np.isnan(track.yaw))
    # the first sample starts at the accelerometer's own roll and pitch
    assert abs(track.roll[0] - truth[0, 0]) < math.radians(1.0)
    # the bias integral learns the gyro's bias (in the platform frame)
    np.testing.assert_allclose(track.gyro_bias[-200:].mean(axis=0), [0.02, -0.015, 0.01], atol=0.01)
    np.testing.assert_allclose(np.linalg.norm(track.quaternion_wxyz, axis=1), 1.0, atol=1e-12)


def test_batch_and_streaming_forms_are_equal_and_skip_non_finite_samples():
    _, gyro_s, accel_s, mount = _synthetic(n=500, seed=2)
    gyro, accel = platform_readings(gyro_s, accel_s, mount)
    gyro[100] = np.nan
    accel[200, 1] = np.inf
    track = attitude_batch(gyro, accel, 1.0 / RATE_HZ, G)
    f = MahonyAttitude()
    stream = np.array([f.update(g, a, 1.0 / RATE_HZ) for g, a in zip(gyro, accel)])
    np.testing.assert_array_equal(track.quaternion_wxyz, stream)
    np.testing.assert_array_equal(stream[100], stream[99])  # the state held
    np.testing.assert_array_equal(stream[200], stream[199])


def test_quaternion_rotation_is_the_inverse_of_quaternion_wxyz():
    rot = rotation_rpy(*np.random.default_rng(3).uniform(-1.5, 1.5, (3, 50)))
    np.testing.assert_allclose(quaternion_rotation(quaternion_wxyz(rot)), rot, atol=1e-12)


# --- the joint-angle filters over any number of angles ---------------------------------------


def _angles(m, n=800, seed=4):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 57.85
    truth = np.degrees(np.sin(0.8 * t[:, None] + rng.uniform(0, 6, m)) * rng.uniform(0.2, 3.0, m))
    rate = np.gradient(truth, t, axis=0) + rng.normal(0, 0.5, (n, m))
    acc = truth + rng.normal(0, 3.0, (n, m))
    return acc, rate, np.full(n, 1 / 57.85)


def test_complementary_filter_takes_any_number_of_angles_each_with_its_tau():
    acc, rate, dt = _angles(7)
    taus = np.linspace(0.5, 0.98, 7)
    out = complementary_batch(acc, rate, dt, taus)
    assert out.shape == acc.shape
    for j in range(7):
        f = ComplementaryFilter(taus[j])
        np.testing.assert_allclose(out[:, j], [f.update(a, w, d) for a, w, d in zip(acc[:, j], rate[:, j], dt)],
                                   atol=1e-9)


def test_kalman_filter_takes_any_number_of_angles_each_with_its_q_and_r():
    acc, rate, dt = _angles(5, n=300)
    q = np.stack([np.linspace(0.001, 0.05, 5), np.linspace(0.0001, 0.003, 5)], -1)
    r = np.linspace(1.0, 20.0, 5)
    p0 = (10.0, 1.0)
    fast = kalman_batch_vectorised(acc, rate, dt, q, r, p0)
    ref = kalman_batch(acc, rate, dt, q, r, p0)
    np.testing.assert_allclose(fast, ref, atol=1e-9)
    for j in range(5):
        f = KalmanAngleFilter(q[j], r[j], p0)
        np.testing.assert_allclose(ref[:, j], [f.update(a, w, d) for a, w, d in zip(acc[:, j], rate[:, j], dt)],
                                   atol=1e-9)
