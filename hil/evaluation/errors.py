"""Errors of estimates against ground truth, and ground truth brought onto sample times.

Ground truth (camera frames at 60 fps, or simulation truth) and device samples have
their own instants; truth is interpolated linearly onto the sample instants, and never
across a gap in the truth (a frame where the dots were not found), so a sample without
nearby truth has NaN error and is left out of the statistics instead of being invented.
"""

from __future__ import annotations

import numpy as np

from hil.estimation.config import BODIES
from hil.evaluation.stats import wrap_deg

IMU_NAMES = BODIES  # the default kind's bodies (hil.estimation.config, from the kind's declaration)
POSE_AXES = ("x_mm", "y_mm", "gamma_deg")


def angle_error_deg(estimate_deg, truth_deg):
    """Estimate minus truth, wrapped to [-180, 180)."""
    return wrap_deg(np.asarray(estimate_deg, dtype=float) - np.asarray(truth_deg, dtype=float))


def pose_error(estimate, truth) -> dict[str, np.ndarray]:
    """Per-axis error of (N, 3) poses `[x_mm, y_mm, gamma_deg]`; gamma wrapped."""
    est = np.asarray(estimate, dtype=float)
    ref = np.asarray(truth, dtype=float)
    if est.shape != ref.shape or est.shape[-1] != 3:
        raise ValueError(f"pose arrays must both be (N, 3); got {est.shape} and {ref.shape}")
    return {
        "x_mm": est[:, 0] - ref[:, 0],
        "y_mm": est[:, 1] - ref[:, 1],
        "gamma_deg": angle_error_deg(est[:, 2], ref[:, 2]),
    }


def interpolate_truth(t_truth_s, values, t_query_s, angle_columns=(), max_gap_s: float = 0.1):
    """Linear interpolation of truth rows onto query instants.

    `values` is (M,) or (M, K); rows with any non-finite value are treated as missing.
    Columns listed in `angle_columns` are in degrees and are unwrapped before
    interpolating, so a step from 179° to -179° interpolates through 180°. Queries
    outside the truth's time span, or inside a gap longer than `max_gap_s`, get NaN.
    """
    t_truth = np.asarray(t_truth_s, dtype=float).ravel()
    vals = np.asarray(values, dtype=float)
    squeeze = vals.ndim == 1
    vals = vals.reshape(t_truth.size, -1)
    tq = np.asarray(t_query_s, dtype=float).ravel()
    keep = np.isfinite(t_truth) & np.all(np.isfinite(vals), axis=1)
    t_truth, vals = t_truth[keep], vals[keep]
    out = np.full((tq.size, vals.shape[1]), np.nan)
    if t_truth.size < 2:
        return out[:, 0] if squeeze else out
    order = np.argsort(t_truth, kind="stable")
    t_truth, vals = t_truth[order], vals[order].copy()
    for col in angle_columns:
        vals[:, col] = np.unwrap(vals[:, col], period=360.0)
    right = np.searchsorted(t_truth, tq, side="left")
    inside = (tq >= t_truth[0]) & (tq <= t_truth[-1])
    right_c = np.clip(right, 1, t_truth.size - 1)
    gap = t_truth[right_c] - t_truth[right_c - 1]
    valid = inside & (gap <= max_gap_s)
    for col in range(vals.shape[1]):
        out[valid, col] = np.interp(tq[valid], t_truth, vals[:, col])
    return out[:, 0] if squeeze else out
