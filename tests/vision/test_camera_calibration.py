"""Full camera calibration from synthetic board views with known intrinsics, distortion and
pose (vision.board renders them; the truth is the CameraModel that drew them)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.vision.spatial_fixtures import H, W
from vision.board import calibration_views, render_board
from vision.calibration import Calibration
from vision.camera import CameraModel
from vision.camera_calibration import CameraCalibration, calibrate_intrinsics, extrinsics_from_board, load_any

DIST = (-0.12, 0.08, 0.0008, -0.0005, 0.0)
F_PX = 1500.0
BOARD, SQUARE = (17, 12), 20.0
ORIGIN = (-180.0, -130.0)


@pytest.fixture(scope="module")
def calibrated():
    views = calibration_views(W, H, F_PX, DIST, (0.0, 0.0), 9, distance_mm=1150.0, max_tilt_deg=25.0, seed=3)
    images = [render_board(v, ORIGIN, SQUARE, BOARD, optical_blur_px=0.8, read_noise_dn=2.0, seed=i)[0] for i, v in enumerate(views)]
    cal = calibrate_intrinsics(images, BOARD, SQUARE)
    truth = CameraModel.looking_at_plane(W, H, 1200.0 / F_PX, distance_mm=1200.0, roll_deg=7.0, tilt_x_deg=4.0,
                                         dist_coeffs=DIST)
    plate, _ = render_board(truth, ORIGIN, SQUARE, BOARD, optical_blur_px=0.8, read_noise_dn=2.0, seed=50)
    return extrinsics_from_board(cal, plate, BOARD, SQUARE, ORIGIN, source="plate.png"), truth


def test_intrinsics_are_recovered(calibrated):
    cal, truth = calibrated
    assert cal.n_views == 9
    assert abs(cal.camera_matrix[0, 0] / F_PX - 1) < 0.002 and abs(cal.camera_matrix[1, 1] / F_PX - 1) < 0.002
    np.testing.assert_allclose(cal.camera_matrix[:2, 2], [(W - 1) / 2, (H - 1) / 2], atol=1.0)
    # The lens displacement field, not each coefficient (k2 and k3 trade off), over the middle
    # 90 % of the image: nine views leave the extreme corners to extrapolation (the benchmark's
    # fifteen views at 1280x960 hold the whole field within 1.3 %).
    u, v = np.meshgrid(np.linspace(0.05 * W, 0.95 * W, 17), np.linspace(0.05 * H, 0.95 * H, 13))
    grid = np.stack([u, v], axis=-1)
    true_shift = truth.distort(grid) - grid
    fit_shift = cal.camera_model().distort(grid) - grid
    assert np.max(np.linalg.norm(fit_shift - true_shift, axis=-1)) < 0.05 * np.max(np.linalg.norm(true_shift, axis=-1))


def test_extrinsics_place_the_camera_in_the_base_frame(calibrated):
    cal, truth = calibrated
    centre = -cal.R_cam_base.T @ cal.tvec
    true_centre = -truth.R_cam_base.T @ truth.t_cam_base_mm
    # one view of a plane fixes the distance only as well as f is known (Z scales with f): 0.2 %
    assert np.linalg.norm(centre - true_centre) < 0.002 * np.linalg.norm(true_centre)
    # X_cam = R(rvec)·X_base + tvec, the file's convention, against the model that drew the board
    pts = np.array([[0.0, 0.0, 0.0], [50.0, -20.0, 30.0], [-80.0, 60.0, 200.0]])
    np.testing.assert_allclose(cal.camera_model().to_camera(pts), truth.to_camera(pts), atol=3.0)
    angle = np.degrees(np.arccos(np.clip((np.trace(cal.R_cam_base @ truth.R_cam_base.T) - 1) / 2, -1, 1)))
    assert angle < 0.05


def test_calibration_file_round_trips_in_the_issue_format(calibrated, tmp_path):
    cal, _ = calibrated
    path = tmp_path / "cal.json"
    cal.save(path)
    doc = json.loads(path.read_text())
    for key in ("camera_matrix", "dist_coeffs", "rvec", "tvec", "rms_reprojection_px", "n_views"):
        assert key in doc
    assert np.shape(doc["camera_matrix"]) == (3, 3) and len(doc["dist_coeffs"]) == 5
    back = load_any(path)
    assert isinstance(back, CameraCalibration)
    for key in ("camera_matrix", "dist_coeffs", "rvec", "tvec"):
        np.testing.assert_array_equal(getattr(back, key), getattr(cal, key))
    assert back.image_size == cal.image_size and back.n_views == cal.n_views


def test_planar_files_stay_readable_and_a_full_calibration_gives_the_plane_map(tmp_path):
    planar = Calibration.scale(0.3, (100.0, 200.0))
    planar.save(tmp_path / "planar.json")
    assert isinstance(load_any(tmp_path / "planar.json"), Calibration)
    model = CameraModel.looking_at_plane(W, H, 0.8, look_at_base_mm=(20.0, -10.0), distance_mm=1200.0, tilt_y_deg=6.0,
                                         dist_coeffs=(-0.05, 0.01, 0, 0, 0))
    plane = CameraCalibration.from_camera_model(model).planar()
    xy = np.array([[0.0, 0.0], [100.0, 50.0], [-120.0, 80.0]])
    np.testing.assert_allclose(plane.px_to_mm(model.project_plane(xy)), xy, atol=1e-6)
