"""The camera's pose in the base frame (X_cam = R·X_base + t), for a camera whose intrinsics are
known, from one image of

* a ChArUco board lying face up on the base plate at a known place (vision.charuco's frame):
  its corners are identified by id, so the board's orientation is read, not guessed;
* markers fixed to the base at surveyed base-frame positions (a CSV ``name,x_mm,y_mm,z_mm``):
  red spheres found by vision.detect, labelled by their projection through a nominal camera
  (the rig's ``[camera]``), then by the fitted one, and fitted by PnP.

(A plain checkerboard at a known place: vision.camera_calibration.extrinsics_from_board.)
"""

from __future__ import annotations

import csv
import io
import math

import numpy as np

from vision.camera import CameraModel
from vision.camera_calibration import CameraCalibration
from vision.charuco import CharucoSpec, detect_charuco
from vision.detect import DetectorConfig, blobs_to_array, search_frame
from vision.errors import CalibrationError
from vision.lazy import lazy_module
from vision.markers3d import MIN_MARKERS
from vision.pnp import rms_px, solve_pnp
from vision.textfile import read_text

cv2 = lazy_module("cv2")  # OpenCV takes ~0.3 s to import: loaded at its first use

MAX_RESIDUAL_PX = 1.5  # an extrinsic fit worse than this has mislabelled or misplaced points
PAIR_GATE_PX = 40.0  # nominal camera → detected blob: how far off the nominal camera may be


def _camera_above_plate(calibration, rvec, tvec, source, what):
    R = cv2.Rodrigues(np.asarray(rvec, float).reshape(3, 1))[0]
    centre = -R.T @ np.asarray(tvec, float).ravel()
    if not centre[2] > 0:
        raise CalibrationError(f"{source}: the fit puts the camera below the base plate (z {centre[2]:.1f} mm): {what}")


def extrinsics_from_charuco(calibration: CameraCalibration, image, spec: CharucoSpec, origin_mm, *,
                            source: str = "board") -> CameraCalibration:
    """From one view of a ChArUco board lying face up with its top-left outer corner at
    ``origin_mm`` and its top edge along base +x."""
    if not all(math.isfinite(float(v)) for v in origin_mm):
        raise CalibrationError(f"--board-origin-mm {' '.join(f'{float(v):g}' for v in origin_mm)}: must be finite mm")
    calibration.check_image_size((image.shape[1], image.shape[0]), source)
    found = detect_charuco(image, spec)
    if found is None:
        raise CalibrationError(f"{source}: no {spec.describe()} found (at least 6 identified corners)")
    ids, px = found
    base = spec.corners_base_mm(origin_mm)[ids]
    K, dist = calibration.camera_matrix, calibration.dist_coeffs
    fit = solve_pnp(base, px, K, dist)
    if fit is None:
        raise CalibrationError(f"{source}: no camera pose fits the {len(ids)} board corners")
    rms, _ = rms_px(base, px, fit[0], fit[1], K, dist)
    if not rms <= MAX_RESIDUAL_PX:
        raise CalibrationError(f"{source}: the board corners fit with {rms:.2f} px RMS (over {MAX_RESIDUAL_PX:g} px): "
                               "another board, or intrinsics of another camera?")
    _camera_above_plate(calibration, fit[0], fit[1], source, "is the board face up, its top edge along base +x?")
    return calibration.with_extrinsics(fit[0], fit[1], rms, f"{calibration.source}; extrinsics from {source} "
                                                           f"({len(ids)} ChArUco corners)")


def read_base_markers(path):
    """(names, positions (M, 3) mm) of a CSV with columns name,x_mm,y_mm,z_mm (base frame)."""
    text = read_text(path, CalibrationError)
    try:
        reader = csv.DictReader(io.StringIO(text, newline=""))
        need = ["name", "x_mm", "y_mm", "z_mm"]
        if not reader.fieldnames or any(c not in reader.fieldnames for c in need):
            raise CalibrationError(f"{path}: expected columns name,x_mm,y_mm,z_mm, got {reader.fieldnames}")
        names, xyz = [], []
        for row in reader:
            try:
                p = [float(row[k]) for k in need[1:]]
            except (TypeError, ValueError):
                raise CalibrationError(f"{path}: line {reader.line_num}: x_mm, y_mm, z_mm must be numbers") from None
            if not all(map(math.isfinite, p)):
                raise CalibrationError(f"{path}: line {reader.line_num}: x_mm, y_mm, z_mm must be finite")
            if row["name"] in names:
                raise CalibrationError(f"{path}: line {reader.line_num}: marker name {row['name']!r} used twice")
            names.append(row["name"])
            xyz.append(p)
    except csv.Error as exc:
        raise CalibrationError(f"{path}: not a CSV file ({exc})") from None
    if len(names) < MIN_MARKERS:
        raise CalibrationError(f"{path}: {len(names)} base markers; the camera's pose needs at least {MIN_MARKERS}")
    return tuple(names), np.array(xyz, dtype=float)


def extrinsics_from_markers(calibration: CameraCalibration, image, markers_base_mm, diameter_mm: float,
                            nominal: CameraModel, *, source: str = "markers") -> CameraCalibration:
    """From one image of markers (spheres of ``diameter_mm``) at known base-frame positions
    (M, 3): each marker is paired with the detected blob nearest its projection through the
    ``nominal`` camera (within PAIR_GATE_PX), the pose fitted by PnP, and the pairing redone
    with the fitted camera until it no longer changes."""
    P = np.asarray(markers_base_mm, dtype=float).reshape(-1, 3)
    calibration.check_image_size((image.shape[1], image.shape[0]), source)
    z = nominal.to_camera(P)[:, 2]
    if np.any(z <= 0):
        raise CalibrationError(f"{source}: some base markers are behind the rig's nominal camera; is its [camera] right?")
    radius_px = float(np.mean(nominal.camera_matrix[0, 0] * diameter_mm / 2 / z))
    blobs = blobs_to_array(search_frame(image, DetectorConfig(marker_radius_px=radius_px)))
    K, dist = calibration.camera_matrix, calibration.dist_coeffs
    predicted = nominal.project_points(P)
    gate, fit, pairs = PAIR_GATE_PX, None, None
    for _ in range(4):
        new = _pair(predicted, blobs, gate)
        if pairs is not None and np.array_equal(new, pairs):
            break
        pairs = new
        mi = np.flatnonzero(pairs >= 0)
        if mi.size < MIN_MARKERS:
            raise CalibrationError(f"{source}: {mi.size} of {len(P)} base markers found within {gate:g} px of where the "
                                   f"rig's camera puts them ({len(blobs)} red blobs in the image); at least {MIN_MARKERS} needed")
        fit = solve_pnp(P[mi], blobs[pairs[mi]], K, dist)
        if fit is None:
            raise CalibrationError(f"{source}: no camera pose fits the {mi.size} base markers")
        predicted = cv2.projectPoints(P, fit[0], fit[1], K, dist)[0].reshape(-1, 2)
        gate = 5.0  # the fitted camera predicts to a pixel or so
    mi = np.flatnonzero(pairs >= 0)
    rms, _ = rms_px(P[mi], blobs[pairs[mi]], fit[0], fit[1], K, dist)
    if not rms <= MAX_RESIDUAL_PX:
        raise CalibrationError(f"{source}: the {mi.size} base markers fit with {rms:.2f} px RMS (over {MAX_RESIDUAL_PX:g} px): "
                               "are their positions in the markers file right?")
    _camera_above_plate(calibration, fit[0], fit[1], source, "are the markers' positions in the base frame?")
    return calibration.with_extrinsics(fit[0], fit[1], rms, f"{calibration.source}; extrinsics from {source} "
                                                           f"({mi.size} of {len(P)} base markers)")


def _pair(predicted_px, blobs_px, gate_px) -> np.ndarray:
    """Blob index per marker (−1: none within the gate), one blob per marker (Hungarian)."""
    from scipy.optimize import linear_sum_assignment

    out = np.full(len(predicted_px), -1)
    if len(blobs_px) == 0:
        return out
    d = np.linalg.norm(predicted_px[:, None, :] - blobs_px[None, :, :], axis=-1)
    rows, cols = linear_sum_assignment(np.where(d <= gate_px, d, 1e6))
    keep = d[rows, cols] <= gate_px
    out[rows[keep]] = cols[keep]
    return out
