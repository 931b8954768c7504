"""A hinged leg (turning about one base-fixed axis: the 3-RPS's legs, the 3-RRS's cranks) gives
its angle from gravity and its rate from the gyro, the inverse of the one IMU model."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hil.core.estimation.observe import OBS_NO_GRAVITY, OBS_UNOBSERVABLE, hinge_angle, hinge_rate
from hil.core.imu import angular_rate, specific_force
from hil.core.rig import resolve_rig

G = np.array([0.0, 0.0, -9.80665])


def test_hinge_angle_and_rate_invert_the_imu_model_for_any_axis_and_mounting():
    rng = np.random.default_rng(3)
    for _ in range(50):
        axis = rng.normal(size=3)
        axis[2] *= 0.3  # keep it away from vertical
        frame = Rotation.align_vectors([axis], [[0, 0, 1]])[0].as_matrix()  # column 2 = the axis
        mount = Rotation.random(random_state=rng.integers(1 << 30)).as_matrix()
        theta = rng.uniform(-np.pi, np.pi, 20)
        rate = rng.normal(size=20)
        R = frame @ Rotation.from_rotvec(np.outer(theta, [0, 0, 1])).as_matrix()
        f = specific_force(R, np.zeros(3), G, mount)  # static: gravity only
        w = angular_rate(R, rate[:, None] * frame[:, 2], mount)
        got, status = hinge_angle(f, mount, frame, G)
        np.testing.assert_allclose(np.angle(np.exp(1j * (got - theta))), 0, atol=1e-9)
        assert np.all(status == 0)
        np.testing.assert_allclose(hinge_rate(w, mount), rate, atol=1e-12)


def test_a_vertical_hinge_axis_and_a_dead_sensor_are_flagged_nan():
    vertical = np.eye(3)
    theta, status = hinge_angle(np.array([1.0, 2.0, 3.0]), np.eye(3), vertical, G)
    assert np.isnan(theta) and status & OBS_UNOBSERVABLE
    frame = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], dtype=float)
    theta, status = hinge_angle(np.zeros(3), np.eye(3), frame, G)
    assert np.isnan(theta) and status & OBS_NO_GRAVITY


@pytest.mark.parametrize("rig_name", ["rps3_bench", "rrs3_bench"])
def test_the_kinds_hinge_frames_give_their_leg_body_angles(rig_name):
    """R_body = F · Rz(angle) for every leg body of the kind: the frames `hinge_frame` declares
    match `inverse`'s rotations and `body_angles`' angles, so observed and true angles agree."""
    rig = resolve_rig(rig_name)
    mech = rig.mechanism
    poses = mech.sample_workspace(np.random.default_rng(0), 20, rig.workspace)
    rot = mech.inverse(poses).rotations
    angles = mech.body_angles(poses)
    for j, body in enumerate(mech.bodies):
        if body.role != "leg":
            continue
        F = mech.hinge_frame(j)
        want = F @ Rotation.from_rotvec(np.outer(angles[:, j], [0, 0, 1])).as_matrix()
        np.testing.assert_allclose(rot[:, j], want, atol=1e-12)
