"""Stereo mode of the 3-D optical pipeline: two calibrated cameras see the same labelled
markers; each marker is triangulated (``cv2.triangulatePoints`` on undistorted, normalised
image points) and the body pose is the rigid fit of the layout to the triangulated points.

Rigid fit (3-D Kabsch/Umeyama without scale): with centred model points a_k and measured
points b_k, H = Σ a_k b_kᵀ = U S Vᵀ, R = V diag(1, 1, det(V Uᵀ)) Uᵀ, t = b̄ − R ā. The
determinant term keeps R a proper rotation, so a mirrored labelling cannot fit.
"""

from __future__ import annotations

import numpy as np

from vision.camera_calibration import CameraCalibration
from vision.errors import VisionError
from vision.lazy import lazy_module
from vision.markers3d import MarkerLayout

cv2 = lazy_module("cv2")  # OpenCV takes ~0.3 s to import: loaded at its first use


def triangulate(cal_a: CameraCalibration, cal_b: CameraCalibration, px_a, px_b) -> np.ndarray:
    """Base-frame points (N, 3) mm from their pixels (N, 2) in two calibrated cameras."""
    pts = []
    for cal, px in ((cal_a, px_a), (cal_b, px_b)):
        # cv2.undistortPoints stops after a fixed few iterations (1e-3 px off at the corners):
        # vision.camera's undistortion iterates to convergence.
        pts.append(_normalised(cal, np.asarray(px, dtype=np.float64).reshape(-1, 2)).T)
    P = [np.hstack([c.R_cam_base, np.asarray(c.tvec, float).reshape(3, 1)]) for c in (cal_a, cal_b)]
    X = cv2.triangulatePoints(P[0], P[1], pts[0], pts[1])
    return (X[:3] / X[3]).T


def _normalised(cal: CameraCalibration, px) -> np.ndarray:
    """Undistorted normalised image coordinates (N, 2), iterated to convergence (vision.camera)."""
    und = cal.camera_model().undistort(px)
    K = cal.camera_matrix
    return np.column_stack([(und[:, 0] - K[0, 2]) / K[0, 0], (und[:, 1] - K[1, 2]) / K[1, 1]])


def fit_rigid_3d(model_mm, measured_mm):
    """(R, t, RMS mm) of measured ≈ R·model + t (module docstring), for (N, 3) points, N ≥ 3."""
    a = np.asarray(model_mm, dtype=float)
    b = np.asarray(measured_mm, dtype=float)
    a_bar, b_bar = a.mean(axis=0), b.mean(axis=0)
    H = (a - a_bar).T @ (b - b_bar)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    t = b_bar - R @ a_bar
    rms = float(np.sqrt(np.mean(np.sum((a @ R.T + t - b) ** 2, axis=1))))
    return R, t, rms


def stereo_pose(layout: MarkerLayout, cal_a: CameraCalibration, cal_b: CameraCalibration, px_a, px_b, guess=None):
    """The tracked body's pose from its labelled markers (M, 2) px in two cameras (NaN rows:
    not seen): (pose (n_pose,) mm + rad, rigid-fit RMS mm, markers used)."""
    px_a = np.asarray(px_a, dtype=float).reshape(-1, 2)
    px_b = np.asarray(px_b, dtype=float).reshape(-1, 2)
    if px_a.shape != (layout.n_markers, 2) or px_b.shape != px_a.shape:
        raise VisionError(f"stereo: expected ({layout.n_markers}, 2) labelled pixels per camera, got {px_a.shape} and {px_b.shape}")
    both = np.all(np.isfinite(px_a), axis=1) & np.all(np.isfinite(px_b), axis=1)
    if both.sum() < 3:
        raise VisionError(f"stereo: {int(both.sum())} markers seen by both cameras; a rigid fit needs 3")
    X = triangulate(cal_a, cal_b, px_a[both], px_b[both])
    R, t, rms = fit_rigid_3d(layout.positions_body_mm[both], X)
    pose = layout.pose_from_transform(R, t, layout.workspace_centre if guess is None else guess)
    return pose, rms, int(both.sum())
