"""Camera–IMU clock offset of a spatial platform: optical rotations against the platform gyro,
whose rates come from the mechanism interface's body_motion (independent of the optical
differencing)."""

import numpy as np
import pytest

from tests.vision.spatial_fixtures import rig
from vision.markers3d import MarkerLayout
from vision.synthetic3d import workspace_trajectory3d
from vision.timesync import estimate_clock_offset_3d, optical_angular_velocity

OFFSET_S = 0.137  # t_device = t_camera + offset


def _streams(seed=4):
    layout = MarkerLayout.from_rig(rig())
    traj = workspace_trajectory3d(rig(), seed=seed)
    mech = rig().mechanism
    t_cam = np.arange(0, 8.0, 1 / 60)
    R_cam = layout.body_transform(traj(t_cam))[0]
    t_dev = np.arange(0.2, 8.0, 1 / 500)
    t_true = t_dev - OFFSET_S  # the instant each device sample saw, on the camera clock
    h = 1e-4
    p, pp, pm = traj(t_true), traj(t_true + h), traj(t_true - h)
    motion = mech.body_motion(p, (pp - pm) / (2 * h), (pp - 2 * p + pm) / h**2)
    R = motion.rotations[:, layout.body_index]
    w_base = motion.angular_velocity[:, layout.body_index]
    gyro_body = np.degrees(np.einsum("nji,nj->ni", R, w_base))  # Rᵀ ω: what a body-fixed gyro reads
    gyro_body += np.random.default_rng(seed).normal(0, 0.05, gyro_body.shape)
    return t_cam, R_cam, t_dev, gyro_body


def test_optical_angular_velocity_of_a_constant_spin_is_exact():
    axis = np.array([0.3, -0.5, 0.81])
    axis /= np.linalg.norm(axis)
    w = 0.7  # rad/s
    t = np.arange(0, 1, 0.02)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.array([np.eye(3) + np.sin(w * s) * K + (1 - np.cos(w * s)) * K @ K for s in t])  # Rodrigues
    _, omega = optical_angular_velocity(t, R)
    np.testing.assert_allclose(omega, np.tile(w * axis, (len(t) - 1, 1)), atol=1e-9)


@pytest.mark.parametrize("vector", [False, True])
def test_the_known_offset_is_found(vector):
    t_cam, R_cam, t_dev, gyro = _streams()
    found = estimate_clock_offset_3d(t_cam, R_cam, t_dev, gyro, vector=vector)
    assert found.offset_s == pytest.approx(OFFSET_S, abs=0.002)
    assert found.correlation > 0.99


def test_the_speed_needs_no_gyro_mounting():
    t_cam, R_cam, t_dev, gyro = _streams()
    c, s = np.cos(0.9), np.sin(0.9)
    mount = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    found = estimate_clock_offset_3d(t_cam, R_cam, t_dev, gyro @ mount)  # axes turned: same |ω|
    assert found.offset_s == pytest.approx(OFFSET_S, abs=0.002)
