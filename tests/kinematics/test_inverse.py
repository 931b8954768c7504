"""Inverse kinematics (eq. 20) and body/point motion against independent computations."""

from pathlib import Path

import numpy as np
import pytest

from hil.core.kinematics.planar_3rpr import body_motion, inverse, point_kinematics
from hil.core.rig import load_rig
from vision.geometry import RigGeometry

PAPER = Path(__file__).resolve().parents[2] / "rigs" / "planar_3rpr_paper.toml"


@pytest.fixture(scope="module")
def geom():
    return load_rig(PAPER).mechanism


def test_inverse_matches_eq20_written_with_3d_rotation_matrix(geom):
    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.uniform(185, 240, 50), rng.uniform(145, 160, 50), np.radians(rng.uniform(10, 46, 50))])
    lengths, phi, joints = inverse(geom, poses)
    for pose, L, ph, J in zip(poses, lengths, phi, joints):
        g = pose[2]
        R = np.array([[np.cos(g), -np.sin(g), 0], [np.sin(g), np.cos(g), 0], [0, 0, 1]])  # eq. (1)
        for k in range(3):
            b = np.append(geom.platform_joints_mm[k], 0.0)
            a = np.append(geom.base_joints_mm[k], 0.0)
            v = np.array([pose[0], pose[1], 0.0]) + R @ b - a  # eq. (20)
            assert L[k] == pytest.approx(np.linalg.norm(v), abs=1e-12)
            assert ph[k] == pytest.approx(np.arctan2(v[1], v[0]), abs=1e-12)
            np.testing.assert_allclose(J[k], (np.array([pose[0], pose[1], 0]) + R @ b)[:2], atol=1e-12)


def test_paper_workspace_gives_the_reported_leg_angle_ranges(geom):
    # Section 3.2: legs ~33–41°, 102–119°, −21…−33° over the trajectory's region.
    x, y, g = np.meshgrid(np.linspace(185, 240, 12), np.linspace(145, 160, 4), np.radians(np.linspace(10, 46, 10)))
    lengths, phi, _ = inverse(geom, np.stack([x, y, g], -1).reshape(-1, 3))
    deg = np.degrees(phi)
    assert 25 < deg[:, 0].min() and deg[:, 0].max() < 45
    assert 95 < deg[:, 1].min() and deg[:, 1].max() < 125
    assert -40 < deg[:, 2].min() and deg[:, 2].max() < -15
    # The workspace is the trajectory's bounding box; all but a corner of it is reachable.
    reachable = np.all((lengths >= 168) & (lengths <= 268), axis=1)
    assert 0.95 < reachable.mean() < 1.0


def _trajectory(t):
    """Smooth pose path with analytic derivatives."""
    x = 210 + 20 * np.sin(1.3 * t)
    y = 152 + 6 * np.cos(0.7 * t)
    g = 0.5 + 0.3 * np.sin(2.1 * t)
    xd, yd, gd = 26 * np.cos(1.3 * t), -4.2 * np.sin(0.7 * t), 0.63 * np.cos(2.1 * t)
    xdd, ydd, gdd = -33.8 * np.sin(1.3 * t), -2.94 * np.cos(0.7 * t), -1.323 * np.sin(2.1 * t)
    return np.stack([x, y, g], -1), np.stack([xd, yd, gd], -1), np.stack([xdd, ydd, gdd], -1)


def test_point_velocity_and_acceleration_match_finite_differences(geom):
    t = np.linspace(0, 3, 7)
    h = 1e-4
    point = np.array([35.0, 4.0, 20.0])
    for body in ("leg1", "leg2", "leg3", "platform"):
        pos, vel, acc = point_kinematics(geom, *_trajectory(t), body, point)
        p_plus = point_kinematics(geom, *_trajectory(t + h), body, point)[0]
        p_minus = point_kinematics(geom, *_trajectory(t - h), body, point)[0]
        np.testing.assert_allclose(vel, (p_plus - p_minus) / (2 * h), atol=1e-5)
        np.testing.assert_allclose(acc, (p_plus - 2 * pos + p_minus) / h**2, atol=2e-2)
        assert np.all(pos[:, 2] == 20.0) and np.all(vel[:, 2] == 0) and np.all(acc[:, 2] == 0)


def test_leg_point_lies_on_the_leg_and_platform_origin_is_the_pose(geom):
    pose, pd, pdd = _trajectory(np.linspace(0, 2, 5))
    lengths, phi, joints = inverse(geom, pose)
    for k in range(3):
        pos = point_kinematics(geom, pose, pd, pdd, k, np.column_stack([lengths[:, k], np.zeros(5)]))[0]
        np.testing.assert_allclose(pos[:, :2], joints[:, k], atol=1e-9)
    pos, vel, acc = point_kinematics(geom, pose, pd, pdd, "platform", [0.0, 0.0])
    np.testing.assert_allclose(pos[:, :2], pose[:, :2])
    np.testing.assert_allclose(vel[:, :2], pd[:, :2])
    np.testing.assert_allclose(acc[:, :2], pdd[:, :2])


def test_body_rates_match_finite_differences_of_angles(geom):
    t = np.linspace(0, 3, 9)
    h = 1e-5
    angle, rate, accel = body_motion(geom, *_trajectory(t))
    a_plus = body_motion(geom, *_trajectory(t + h))[0]
    a_minus = body_motion(geom, *_trajectory(t - h))[0]
    np.testing.assert_allclose(rate, (a_plus - a_minus) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(accel, (a_plus - 2 * angle + a_minus) / h**2, atol=1e-3)


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from hil.core.kinematics.planar_3rpr import Planar3RPR  # noqa: E402

coords = st.floats(-200, 200, allow_nan=False)


@settings(max_examples=80, deadline=None)
@given(
    base=st.lists(coords, min_size=6, max_size=6),
    plat=st.lists(st.floats(-80, 80), min_size=4, max_size=4),
    body=st.integers(0, 3),
    point=st.lists(st.floats(-100, 100), min_size=3, max_size=3),
    phase=st.floats(0, 6.0),
)
def test_random_rigs_point_motion_is_the_derivative_of_point_position(base, plat, body, point, phase):
    geom = Planar3RPR(np.reshape(base, (3, 2)), np.array([[0.0, 0.0], plat[:2], plat[2:]]))
    t = np.array([phase])
    pose = _trajectory(t)[0]
    lengths = inverse(geom, pose)[0]
    if lengths.min() < 5.0:  # a leg through its base joint has no direction
        return
    h = 1e-5
    pos, vel, acc = point_kinematics(geom, *_trajectory(t), body, point)
    p_plus = point_kinematics(geom, *_trajectory(t + h), body, point)[0]
    p_minus = point_kinematics(geom, *_trajectory(t - h), body, point)[0]
    scale = 1.0 + np.abs(vel).max() + np.abs(acc).max()
    np.testing.assert_allclose(vel, (p_plus - p_minus) / (2 * h), atol=1e-4 * scale)
    np.testing.assert_allclose(acc, (p_plus - 2 * pos + p_minus) / h**2, atol=2e-2 * scale)


def test_every_form_of_the_planar_inverse_gives_the_references_lengths(geom):
    # the reference `inverse` (eq. 20, hypot of d_k) against its fast forms in the same module
    # (`lengths` and `lengths_float` through the NR terms, the interface's `inverse`) and the
    # copy vision keeps because it may not import hil (RigGeometry.joints_mm, degrees)
    rng = np.random.default_rng(20)
    poses = np.column_stack([rng.uniform(150, 350, 200), rng.uniform(80, 260, 200), rng.uniform(-3.1, 3.1, 200)])
    lengths, _, joints = inverse(geom, poses)
    np.testing.assert_allclose(geom.lengths(poses), lengths, rtol=0, atol=1e-9)
    np.testing.assert_allclose([geom.lengths_float(tuple(p)) for p in poses], lengths, rtol=0, atol=1e-9)
    ik = geom.inverse(poses)
    np.testing.assert_array_equal(ik.actuators, lengths)
    np.testing.assert_array_equal(ik.platform_joints_mm[..., :2], joints)
    vision = RigGeometry(geom.platform_joints_mm, geom.base_joints_mm, 6.0, {})
    edge = np.column_stack([poses[:, :2], np.degrees(poses[:, 2])])
    np.testing.assert_allclose(vision.joints_mm(edge), joints, rtol=0, atol=1e-9)
