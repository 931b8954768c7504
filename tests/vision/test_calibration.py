import json

import numpy as np
import pytest

from vision.calibration import Calibration, calibrate_checkerboard
from vision.camera import CameraModel, apply_homography
from vision.errors import CalibrationError
from vision.synthetic import Effects, SyntheticCamera


def grid_mm(nx=9, ny=7):
    return np.stack(np.meshgrid(np.linspace(120, 320, nx), np.linspace(120, 250, ny)), -1).reshape(-1, 2)


def test_homography_from_exact_points_is_the_generating_one():
    H_true = np.array([[2.7, 0.15, 30.0], [-0.08, -2.6, 900.0], [1.2e-4, -0.8e-4, 1.0]])  # mm → px
    mm = grid_mm()
    px = apply_homography(H_true, mm)
    cal = Calibration.from_points(px, mm, estimate_distortion=False)
    H_est = np.linalg.inv(cal.H_mm_from_px)
    np.testing.assert_allclose(H_est / H_est[2, 2], H_true, rtol=1e-8, atol=1e-10)
    assert cal.residual_rms_mm < 1e-9
    # It maps points it never saw.
    other = np.array([[150.5, 133.3], [301.0, 244.4]])
    np.testing.assert_allclose(cal.px_to_mm(apply_homography(H_true, other)), other, atol=1e-8)
    np.testing.assert_allclose(cal.mm_to_px(other), apply_homography(H_true, other), atol=1e-8)


def test_residuals_report_the_point_noise():
    rng = np.random.default_rng(7)
    cam = CameraModel.looking_at_plane(1280, 960, 0.36, (220.0, 185.0), 1000.0, tilt_x_deg=4.0)
    mm = grid_mm(15, 11)
    px = cam.project_plane(mm) + rng.normal(0, 0.3, (len(mm), 2))
    cal = Calibration.from_points(px, mm, estimate_distortion=False)
    # 0.3 px per axis at 0.36 mm/px is about 0.15 mm of 2-D error, less what 8 parameters absorb.
    assert 0.12 < cal.residual_rms_mm < 0.17
    assert cal.residual_max_mm > cal.residual_rms_mm


def test_lens_distortion_is_estimated_with_the_homography():
    cam = CameraModel.looking_at_plane(1280, 960, 0.36, (220.0, 185.0), 1000.0, dist_coeffs=(-0.12, 0.05, 0, 0, 0))
    mm = np.stack(np.meshgrid(np.linspace(20, 420, 17), np.linspace(30, 340, 13)), -1).reshape(-1, 2)
    px = cam.project_plane(mm)
    plain = Calibration.from_points(px, mm, estimate_distortion=False)
    lens = Calibration.from_points(px, mm, image_size=cam.image_size)
    assert plain.residual_max_mm > 0.5  # a homography alone cannot absorb the distortion
    assert lens.residual_max_mm < 1e-3
    probe = np.array([[60.0, 300.0], [400.0, 50.0], [233.3, 177.7]])
    np.testing.assert_allclose(lens.px_to_mm(cam.project_plane(probe)), probe, atol=1e-3)


def test_checkerboard_frame_calibrates_a_tilted_distorted_camera(rig):
    camera = CameraModel.from_rig(
        rig, width_px=800, height_px=600, mm_per_px=0.6, dist_coeffs=(-0.05, 0, 0, 0, 0), tilt_x_deg=4.0, tilt_y_deg=-3.0
    )
    cam = SyntheticCamera(rig, camera=camera, effects=Effects(optical_blur_px=0.7, read_noise_dn=1.5), seed=2)
    board, corners = cam.render_checkerboard((60.0, 60.0), 25.0, (10, 7))
    cal = calibrate_checkerboard(board, (10, 7), 25.0, (60.0, 60.0))
    mm_per_px = 0.6
    assert cal.n_points == 70
    assert cal.residual_rms_mm < 0.1 * mm_per_px  # corners found to a tenth of a pixel
    # Over the board (where the markers move) the map is right to a few tenths of a pixel.
    probe = np.stack(np.meshgrid(np.linspace(90, 300, 8), np.linspace(90, 220, 6)), -1).reshape(-1, 2)
    err = np.hypot(*(cal.px_to_mm(camera.project_plane(probe)) - probe).T)
    assert err.max() < 0.15 * mm_per_px


def test_scale_mode_follows_the_documented_formula_and_round_trips(tmp_path):
    cal = Calibration.scale(0.36, (100.0, 800.0))
    np.testing.assert_allclose(cal.px_to_mm([[100.0, 800.0], [200.0, 700.0]]), [[0.0, 0.0], [36.0, 36.0]])
    path = tmp_path / "cal.json"
    cal.save(path)
    back = Calibration.load(path)
    assert back.kind == "scale" and back.mm_per_px == 0.36 and back.origin_px == (100.0, 800.0)


def test_homography_file_round_trip(tmp_path):
    cam = CameraModel.looking_at_plane(640, 480, 0.36, (0.0, 0.0), 1000.0, dist_coeffs=(-0.1, 0, 0, 0, 0))
    mm = np.stack(np.meshgrid(np.linspace(-90, 90, 10), np.linspace(-70, 70, 8)), -1).reshape(-1, 2)
    cal = Calibration.from_points(cam.project_plane(mm), mm, image_size=cam.image_size)
    cal.save(tmp_path / "c.json")
    back = Calibration.load(tmp_path / "c.json")
    px = np.array([[10.0, 20.0], [600.0, 450.0]])
    np.testing.assert_allclose(back.px_to_mm(px), cal.px_to_mm(px), atol=1e-12)


@pytest.mark.parametrize(
    "content, message",
    [
        ("not json", "not a JSON calibration"),
        (json.dumps({"format": "other"}), "'format'"),
        (json.dumps({"format": "hil-vision-calibration/1", "kind": "scale"}), "missing key 'mm_per_px'"),
        (json.dumps({"format": "hil-vision-calibration/1", "kind": "magic"}), "'kind'"),
    ],
)
def test_bad_calibration_files_name_the_problem(tmp_path, content, message):
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(CalibrationError, match=message) as info:
        Calibration.load(path)
    assert str(path) in str(info.value)


def test_too_few_or_collinear_points_are_refused():
    with pytest.raises(CalibrationError, match="at least 3"):
        Calibration.from_points([[0, 0], [1, 0]], [[0, 0], [1, 0]])
    with pytest.raises(CalibrationError, match="collinear"):
        Calibration.from_points([[0, 0], [1, 1], [2, 2]], [[0, 0], [1, 0], [0, 1]])


def test_three_base_joint_markers_give_the_affine_map_of_a_square_camera(rig):
    # Table 1's base joints seen by a camera square to the plane: the map is affine.
    cam = CameraModel.from_rig(rig, roll_deg=3.0)
    base = rig.mechanism.base_joints_mm
    cal = Calibration.from_points(cam.project_plane(base), base)
    probe = np.array([[210.0, 150.0], [250.0, 200.0], [30.0, 280.0]])
    np.testing.assert_allclose(cal.px_to_mm(cam.project_plane(probe)), probe, atol=1e-4)
    assert "affine" in cal.source
