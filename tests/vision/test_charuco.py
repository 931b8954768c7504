"""ChArUco boards (vision.charuco) and the extrinsics from a ChArUco board or from base
markers (vision.extrinsics), on synthetic views whose truth is the CameraModel that drew them."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

from vision.camera import CameraModel
from vision.camera_calibration import CameraCalibration, calibrate_intrinsics_charuco
from vision.charuco import CharucoSpec, charuco_texture, charuco_views, detect_charuco, render_charuco
from vision.errors import CalibrationError
from vision.extrinsics import extrinsics_from_charuco, extrinsics_from_markers
from vision.synthetic_spheres import render_spheres

W, H = 640, 480
F_PX = 800.0  # a wide field (corners at r = 0.5): every coefficient is observable
DIST = (-0.12, 0.08, 0.0008, -0.0005, 0.0)
SPEC = CharucoSpec((12, 9), 20.0, 15.0)
ORIGIN = (-120.0, 90.0)  # the board's top-left corner; the board is centred on the base origin


@functools.cache
def texture():
    return charuco_texture(SPEC)


def truth_camera(**kw) -> CameraModel:
    return CameraModel.looking_at_plane(W, H, 600.0 / F_PX, distance_mm=600.0, roll_deg=6.0, tilt_x_deg=5.0,
                                        dist_coeffs=DIST, **kw)


def test_board_frame_maps_to_the_base_plate_face_up():
    c = SPEC.corners_board_mm()
    base = SPEC.corners_base_mm(ORIGIN)
    # corner 0 is the inner corner next to the top-left outer one, down and right of it on the page
    np.testing.assert_allclose(base[0], [ORIGIN[0] + 20.0, ORIGIN[1] - 20.0, 0.0])
    # ids run along the top edge (base +x) first
    np.testing.assert_allclose(base[1] - base[0], [20.0, 0.0, 0.0])
    assert len(c) == (12 - 1) * (9 - 1)


def test_detected_corners_lie_on_their_projections():
    cam = truth_camera()
    img = render_charuco(cam, ORIGIN, SPEC, optical_blur_px=0.8, read_noise_dn=2.0, texture=texture())
    ids, px = detect_charuco(img, SPEC)
    assert len(ids) >= 0.9 * len(SPEC.corners_board_mm())  # the whole board is in view (3 px per marker bit)
    err = np.linalg.norm(px - cam.project_points(SPEC.corners_base_mm(ORIGIN)[ids]), axis=1)
    assert np.sqrt(np.mean(err ** 2)) < 0.08 and err.max() < 0.25


def test_a_board_running_off_the_image_still_gives_its_identified_corners():
    cam = CameraModel.looking_at_plane(W, H, 300.0 / F_PX, look_at_base_mm=(90.0, -60.0), distance_mm=300.0,
                                       dist_coeffs=DIST)
    ids, px = detect_charuco(render_charuco(cam, ORIGIN, SPEC, texture=texture()), SPEC)
    assert 6 <= len(ids) < len(SPEC.corners_board_mm())
    err = np.linalg.norm(px - cam.project_points(SPEC.corners_base_mm(ORIGIN)[ids]), axis=1)
    assert err.max() < 0.2


@functools.cache
def views():
    model = truth_camera()
    return [render_charuco(v, ORIGIN, SPEC, optical_blur_px=0.8, read_noise_dn=2.0, seed=i, texture=texture())
            for i, v in enumerate(charuco_views(model, SPEC, (0.0, 0.0), 8, seed=2))]


@functools.cache
def calibrated(k3="free"):
    return calibrate_intrinsics_charuco(views(), SPEC, k3=k3), truth_camera()


def test_charuco_intrinsics_are_recovered_with_their_standard_deviations():
    cal, model = calibrated()
    assert cal.n_views == 8
    K = cal.camera_matrix
    assert abs(K[0, 0] / F_PX - 1) < 0.002 and abs(K[1, 1] / F_PX - 1) < 0.002
    # each fitted value lies within 4 of its own standard deviations of the truth: the
    # reported σ is honest (k2's is ~30 % of it with 8 views of this board: hil perf vision3d
    # has the 15-view figures)
    truth = np.array([F_PX, F_PX, (W - 1) / 2, (H - 1) / 2, *DIST])
    fitted = np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2], *cal.dist_coeffs])
    sd = cal.std_intrinsics
    assert np.all(np.isfinite(sd)) and np.all(sd > 0)
    assert np.all(np.abs(fitted - truth) < 4 * sd + 1e-12), (fitted - truth) / sd
    assert abs(cal.dist_coeffs[0] / DIST[0] - 1) < 0.05


def test_auto_k3_holds_an_insignificant_k3_and_narrows_k2():
    free, _ = calibrated("free")
    auto, _ = calibrated("auto")
    assert abs(free.dist_coeffs[4]) < 2 * free.std_intrinsics[8]  # the true k3 is 0: not significant
    assert "(k3 held at 0)" in auto.source and auto.dist_coeffs[4] == 0 and auto.std_intrinsics[8] == 0
    assert auto.std_intrinsics[5] < 0.5 * free.std_intrinsics[5]
    assert abs(auto.dist_coeffs[1] - DIST[1]) < 4 * auto.std_intrinsics[5]


def test_standard_deviations_survive_the_file(tmp_path):
    cal, _ = calibrated()
    cal.save(tmp_path / "cal.json")
    doc = json.loads((tmp_path / "cal.json").read_text())
    assert set(doc["std_intrinsics"]) == {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"}
    np.testing.assert_array_equal(CameraCalibration.load(tmp_path / "cal.json").std_intrinsics, cal.std_intrinsics)


def _intrinsics(model):
    return CameraCalibration.from_camera_model(model).with_extrinsics(np.zeros(3), np.zeros(3), np.nan, "intrinsics")


def _centre(cal_or_model):
    if isinstance(cal_or_model, CameraModel):
        return -cal_or_model.R_cam_base.T @ cal_or_model.t_cam_base_mm
    return -cal_or_model.R_cam_base.T @ cal_or_model.tvec


def test_extrinsics_from_a_charuco_board_on_the_plate():
    model = truth_camera()
    img = render_charuco(model, ORIGIN, SPEC, optical_blur_px=0.8, read_noise_dn=2.0, texture=texture())
    cal = extrinsics_from_charuco(_intrinsics(model), img, SPEC, ORIGIN, source="plate.png")
    assert np.linalg.norm(_centre(cal) - _centre(model)) < 0.5  # mm, 600 mm away
    angle = np.degrees(np.arccos(np.clip((np.trace(cal.R_cam_base @ model.R_cam_base.T) - 1) / 2, -1, 1)))
    assert angle < 0.05


def test_a_charuco_board_placed_elsewhere_moves_the_camera_by_as_much():
    model = truth_camera()
    img = render_charuco(model, ORIGIN, SPEC, texture=texture())
    cal = extrinsics_from_charuco(_intrinsics(model), img, SPEC, (ORIGIN[0] + 10.0, ORIGIN[1]), source="plate.png")
    np.testing.assert_allclose(_centre(cal) - _centre(model), [10.0, 0.0, 0.0], atol=1.0)


BASE_MARKERS = np.array([[150.0, 20.0, 0.0], [90.0, 110.0, 10.0], [-30.0, 120.0, 0.0], [-140.0, 70.0, 20.0],
                         [-150.0, -30.0, 0.0], [-80.0, -110.0, 10.0], [40.0, -120.0, 0.0], [130.0, -80.0, 30.0]])


def test_extrinsics_from_base_markers_with_a_nominal_camera_a_little_off():
    model = truth_camera()
    img, _ = render_spheres(model, BASE_MARKERS, 12.0, read_noise_dn=2.0)
    # the rig's nominal camera: 1° and 5 mm off the true one
    nominal = CameraModel.looking_at_plane(W, H, 600.0 / F_PX, look_at_base_mm=(5.0, 0.0), distance_mm=600.0,
                                           roll_deg=7.0, tilt_x_deg=5.0, dist_coeffs=DIST)
    cal = extrinsics_from_markers(_intrinsics(model), img, BASE_MARKERS, 12.0, nominal, source="markers.png")
    assert cal.extrinsic_rms_px < 0.2
    # the sphere centroid's perspective bias, (r/Z)² of its off-axis distance, is below 0.1 mm here
    assert np.linalg.norm(_centre(cal) - _centre(model)) < 1.0


def test_a_base_marker_the_file_misplaces_is_left_out_and_said_so():
    model = truth_camera()
    img, _ = render_spheres(model, BASE_MARKERS, 12.0)
    wrong = BASE_MARKERS.copy()
    wrong[0] += [15.0, 0.0, 0.0]  # one surveyed position 15 mm off: 20 px off in the image
    cal = extrinsics_from_markers(_intrinsics(model), img, wrong, 12.0, model, source="markers.png")
    assert "(7 of 8 base markers)" in cal.source
    assert np.linalg.norm(_centre(cal) - _centre(model)) < 1.0


def test_base_markers_all_misplaced_are_refused():
    model = truth_camera()
    img, _ = render_spheres(model, BASE_MARKERS, 12.0)
    other = BASE_MARKERS * [0.5, 0.5, 1.0]  # another bench's markers: none where these are
    with pytest.raises(CalibrationError, match=r"markers.png: 0 of 8 base markers found within 40 px of where the rig's "
                                               r"camera puts them \(8 red blobs in the image\)"):
        extrinsics_from_markers(_intrinsics(model), img, other, 12.0, model, source="markers.png")
