"""Checkerboard and point calibrations that would be silently wrong are refused: swapped
board dimensions, a non-positive square size, non-finite values, a homography from 3 points;
boards whose corner colours cannot tell 180° or 90° turns apart are oriented by the camera."""

import math

import numpy as np
import pytest

from hil.cli import main
from vision.calibration import Calibration, calibrate_checkerboard
from vision.camera import CameraModel
from vision.errors import CalibrationError
from vision.synthetic import Effects, SyntheticCamera


def _board(rig, inner, origin=(60.0, 60.0), square=20.0, roll_deg=0.0):
    camera = CameraModel.from_rig(rig, width_px=800, height_px=600, mm_per_px=0.6, roll_deg=roll_deg)
    cam = SyntheticCamera(rig, camera=camera, effects=Effects(optical_blur_px=0.7, read_noise_dn=1.0), seed=1)
    board, _ = cam.render_checkerboard(origin, square, inner)
    return camera, board


def _map_error_mm(cal, camera):
    probe = np.stack(np.meshgrid(np.linspace(90, 200, 5), np.linspace(90, 160, 4)), -1).reshape(-1, 2)
    return float(np.hypot(*(cal.px_to_mm(camera.project_plane(probe)) - probe).T).max())


def test_swapped_board_dimensions_are_refused(rig):
    _, board = _board(rig, (9, 6))
    with pytest.raises(CalibrationError, match=r"^--board 6x9: .* is the board 9x6\?"):
        calibrate_checkerboard(board, (6, 9), 20.0, (60.0, 60.0))


@pytest.mark.parametrize("inner", [(8, 6), (7, 7)], ids=["opposite-corners-alike", "square"])
def test_boards_with_ambiguous_corner_colours_are_oriented_right(rig, inner):
    # 8x6 inner corners: 9x7 squares, the corners opposite the origin are black too (a 180°
    # turn fits as well); 7x7: all four corners black (90° turns too).
    camera, board = _board(rig, inner, roll_deg=8.0)
    cal = calibrate_checkerboard(board, inner, 20.0, (60.0, 60.0))
    assert _map_error_mm(cal, camera) < 0.2


@pytest.mark.parametrize("square", [-20.0, 0.0, math.nan])
def test_a_square_size_that_is_not_positive_is_refused(rig, square):
    _, board = _board(rig, (9, 6))
    with pytest.raises(CalibrationError, match="--square-mm .*: the square size must be a positive number of mm"):
        calibrate_checkerboard(board, (9, 6), square, (60.0, 60.0))


def test_a_calibration_with_a_nan_is_never_written(tmp_path):
    with pytest.raises(CalibrationError, match="origin pixel must be finite"):
        Calibration.scale(0.5, (math.nan, 3.0))
    px = np.array([[0, 0], [100, 0], [100, 100], [0, 100], [50, 40]], dtype=float)
    cal = Calibration.from_points(px, px * 0.5, estimate_distortion=False)
    broken = Calibration("homography", H_mm_from_px=np.where(np.eye(3) > 0, np.nan, 0.0) + np.eye(3),
                         camera_matrix=cal.camera_matrix, dist_coeffs=cal.dist_coeffs, image_size=cal.image_size,
                         residual_rms_mm=0.0, residual_max_mm=0.0, n_points=5, source="test")
    out = tmp_path / "cal.json"
    with pytest.raises(CalibrationError, match="'H_mm_from_px' is not finite"):
        broken.save(out)
    assert not out.exists()


def test_the_cli_refuses_a_homography_from_three_points(tmp_path, capsys):
    points = tmp_path / "points.csv"
    points.write_text("u_px,v_px,x_mm,y_mm\n0,0,0,0\n100,0,50,0\n0,100,0,-50\n")
    out = tmp_path / "cal.json"
    assert main(["vision", "calibrate", "--points", str(points), "--out", str(out)]) == 2
    assert capsys.readouterr().err.strip() == f"hil: error: {points}: a homography needs at least 4 points, got 3"
    assert not out.exists()
