"""Stereo mode: two calibrated cameras, triangulation and a rigid fit, against exact
projections by CameraModel.project_points (independent of OpenCV)."""

import numpy as np
import pytest

from tests.vision.spatial_fixtures import camera, random_poses, rig
from vision.camera import CameraModel
from vision.camera_calibration import CameraCalibration
from vision.errors import VisionError
from vision.markers3d import MarkerLayout
from vision.stereo import fit_rigid_3d, stereo_pose


@pytest.fixture(scope="module")
def pair():
    a = camera(dist_coeffs=(-0.08, 0.02, 0, 0, 0))
    b = CameraModel.looking_at_plane(640, 480, 0.8, look_at_base_mm=(0.0, 0.0), distance_mm=1200.0, tilt_x_deg=18.0,
                                     tilt_y_deg=-12.0, roll_deg=30.0, dist_coeffs=(-0.05, 0.0, 0.001, 0, 0))
    return a, b


def test_stereo_pose_from_exact_projections(pair):
    layout = MarkerLayout.from_rig(rig())
    a, b = pair
    cal_a, cal_b = CameraCalibration.from_camera_model(a), CameraCalibration.from_camera_model(b)
    for pose in random_poses(5, seed=11):
        X = layout.positions_base(pose)
        est, rms, n = stereo_pose(layout, cal_a, cal_b, a.project_points(X), b.project_points(X))
        assert n == 6 and rms < 1e-6
        np.testing.assert_allclose(est, pose, atol=1e-7)


def test_stereo_with_two_markers_hidden_and_pixel_noise(pair):
    layout = MarkerLayout.from_rig(rig())
    a, b = pair
    cal_a, cal_b = CameraCalibration.from_camera_model(a), CameraCalibration.from_camera_model(b)
    pose = random_poses(1, seed=12)[0]
    X = layout.positions_base(pose)
    rng = np.random.default_rng(0)
    pa = a.project_points(X) + rng.normal(0, 0.05, (6, 2))
    pb = b.project_points(X) + rng.normal(0, 0.05, (6, 2))
    pa[1] = np.nan
    pb[4] = np.nan
    est, rms, n = stereo_pose(layout, cal_a, cal_b, pa, pb)
    assert n == 4
    assert np.max(np.abs(est[:3] - pose[:3])) < 0.5 and np.max(np.abs(np.degrees(est[3:] - pose[3:]))) < 0.3
    pa[0] = pa[2] = np.nan
    with pytest.raises(VisionError, match="2 markers seen by both cameras; a rigid fit needs 3"):
        stereo_pose(layout, cal_a, cal_b, pa, pb)


def test_rigid_fit_never_returns_a_reflection():
    model = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]]) * 50
    mirrored = model * np.array([1, 1, -1])  # no proper rotation maps one onto the other
    R, _, rms = fit_rigid_3d(model, mirrored)
    assert np.linalg.det(R) == pytest.approx(1.0) and rms > 10.0
