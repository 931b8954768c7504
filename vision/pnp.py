"""Pose of a marker body from its labelled image points: PnP, refinement, residual, covariance.

Pure functions over numpy arrays (OpenCV for the solvers):
* :func:`solve_pnp`: ``cv2.solvePnP`` with SQPnP (global, no guess needed, ≥ 4 points) or,
  warm-started from a predicted pose, OpenCV's iterative Levenberg-Marquardt; then
  ``cv2.solvePnPRefineLM`` on the reprojection error.
* :func:`solve_pnp_ransac`: ``cv2.solvePnPRansac`` over putative correspondences when
  distractors may have been paired with markers; returns the inlier mask.
* :func:`pose_covariance`: Cov(pose) ≈ σ̂² (JᵀJ)⁻¹ with J = ∂(pixels)/∂(pose) at the solution
  and σ̂² = SSR / (2N − n) the residual variance (Gauss-Newton's approximation; NaN when the
  fit has no redundancy, 2N ≤ n).
"""

from __future__ import annotations

import numpy as np

from vision.lazy import lazy_module

cv2 = lazy_module("cv2")  # OpenCV takes ~0.3 s to import: loaded at its first use


def reprojection(object_mm, rvec, tvec, K, dist) -> np.ndarray:
    """Pixels (N, 2) of body points (N, 3) under the body → camera transform (rvec, tvec)."""
    px, _ = cv2.projectPoints(np.asarray(object_mm, dtype=float).reshape(-1, 1, 3), rvec, tvec, K, dist)
    return px.reshape(-1, 2)


def rms_px(object_mm, image_px, rvec, tvec, K, dist) -> tuple[float, np.ndarray]:
    """RMS reprojection distance (px) and each point's distance (N,)."""
    err = np.linalg.norm(reprojection(object_mm, rvec, tvec, K, dist) - np.asarray(image_px, float), axis=1)
    return float(np.sqrt(np.mean(err * err))) if err.size else float("nan"), err


def solve_pnp(object_mm, image_px, K, dist, guess=None):
    """(rvec, tvec) of the body → camera transform, or None. With ``guess`` (rvec, tvec): LM
    from it (3 points suffice then: the guess picks the P3P branch); without: SQPnP (≥ 4)."""
    obj = np.ascontiguousarray(np.asarray(object_mm, dtype=np.float64).reshape(-1, 1, 3))
    img = np.ascontiguousarray(np.asarray(image_px, dtype=np.float64).reshape(-1, 1, 2))
    n = len(obj)
    if guess is not None and n >= 3:
        rvec = np.array(guess[0], dtype=np.float64).reshape(3, 1)
        tvec = np.array(guess[1], dtype=np.float64).reshape(3, 1)
        if n == 3:
            # solvePnP's iterative solver wants 4 points; LM alone works from a good guess.
            rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec)
            return rvec.ravel(), tvec.ravel()
        ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, rvec, tvec, useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE)
    elif n >= 4:
        ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_SQPNP)
    else:
        return None
    if not ok or not (np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec))):
        return None
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec)
    return rvec.ravel(), tvec.ravel()


def solve_pnp_ransac(object_mm, image_px, K, dist, threshold_px: float, seed: int = 0):
    """(rvec, tvec, inlier mask (N,)) by ``cv2.solvePnPRansac`` (SQPnP on each minimal set), or
    None when fewer than 4 inliers agree. OpenCV's RANSAC draws from its own RNG: seeded here
    so a frame's result does not depend on the frames before it."""
    obj = np.asarray(object_mm, dtype=np.float64).reshape(-1, 1, 3)
    img = np.asarray(image_px, dtype=np.float64).reshape(-1, 1, 2)
    if len(obj) < 4:
        return None
    cv2.setRNGSeed(int(seed))
    ok, rvec, tvec, inliers = cv2.solvePnPRansac(obj, img, K, dist, reprojectionError=float(threshold_px),
                                                 iterationsCount=200, confidence=0.999, flags=cv2.SOLVEPNP_SQPNP)
    if not ok or inliers is None or len(inliers) < 4:
        return None
    mask = np.zeros(len(obj), bool)
    mask[inliers.ravel()] = True
    return rvec.ravel(), tvec.ravel(), mask


def pose_covariance(jacobian_px, residual_px, n_params: int) -> np.ndarray:
    """σ̂² (JᵀJ)⁻¹ for a stacked pixel Jacobian (2N, n) and residuals (2N,) (module docstring)."""
    J = np.asarray(jacobian_px, dtype=float)
    r = np.asarray(residual_px, dtype=float).ravel()
    dof = r.size - n_params
    if dof <= 0:
        return np.full((n_params, n_params), np.nan)
    sigma2 = float(r @ r) / dof
    try:
        return sigma2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return np.full((n_params, n_params), np.nan)
