"""Errors of estimates against ground truth, and ground truth brought onto sample times.

Ground truth (camera frames at 60 fps, or simulation truth) and device samples have
their own instants; truth is interpolated linearly onto the sample instants, and never
across a gap in the truth (a frame where the dots were not found), so a sample without
nearby truth has NaN error and is left out of the statistics instead of being invented.

Errors are taken in the units they are reported in: a pose coordinate is named by its edge
name (`x_mm`, `gamma_deg`, `roll_deg`: `PoseCoordinate.edge_name`), and a `_deg` coordinate
is an angle whose error is wrapped with the bench's one wrap (`hil.core.kinematics.interface`).
"""

from __future__ import annotations

import numpy as np

from hil.core.estimation.config import BODIES
from hil.core.kinematics.interface import wrap_deg

# The default kind's (the planar 3-RPR's) names, the defaults of the evaluation functions: its
# metrics.json layout. A rig's own come from its kind (hil.host.replay passes them).
IMU_NAMES = BODIES  # the default kind's bodies (hil.core.estimation.config, from the kind's declaration)
POSE_AXES = ("x_mm", "y_mm", "gamma_deg")


def is_angle_name(edge_name: str) -> bool:
    """An edge name in degrees (`gamma_deg`, `yaw_deg`): its errors wrap at ±180°."""
    return edge_name.endswith("_deg")


def angle_error_deg(estimate_deg, truth_deg):
    """Estimate minus truth, wrapped to [-180, 180)."""
    return wrap_deg(np.asarray(estimate_deg, dtype=float) - np.asarray(truth_deg, dtype=float))


def pose_error(estimate, truth, names=POSE_AXES) -> dict[str, np.ndarray]:
    """Per-coordinate error of (N, K) edge-unit poses whose columns are the edge `names`
    (the planar `x_mm, y_mm, gamma_deg` by default); angle coordinates wrapped."""
    est = np.asarray(estimate, dtype=float)
    ref = np.asarray(truth, dtype=float)
    names = tuple(names)
    if est.shape != ref.shape or est.ndim != 2 or est.shape[-1] != len(names):
        raise ValueError(f"pose arrays must both be (N, {len(names)}) for {', '.join(names)}; "
                         f"got {est.shape} and {ref.shape}")
    return {name: angle_error_deg(est[:, k], ref[:, k]) if is_angle_name(name) else est[:, k] - ref[:, k]
            for k, name in enumerate(names)}


def interpolate_truth(t_truth_s, values, t_query_s, angle_columns=(), max_gap_s: float = 0.1,
                      period: float = 360.0):
    """Linear interpolation of truth rows onto query instants.

    `values` is (M,) or (M, K); rows with any non-finite value are treated as missing.
    Columns listed in `angle_columns` are angles of the given `period` (360 for degrees,
    2π for radians) and are unwrapped before interpolating, so a step from 179° to -179°
    interpolates through 180°. Queries outside the truth's time span, or inside a gap
    longer than `max_gap_s`, get NaN.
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
        vals[:, col] = np.unwrap(vals[:, col], period=period)
    right = np.searchsorted(t_truth, tq, side="left")
    inside = (tq >= t_truth[0]) & (tq <= t_truth[-1])
    right_c = np.clip(right, 1, t_truth.size - 1)
    gap = t_truth[right_c] - t_truth[right_c - 1]
    valid = inside & (gap <= max_gap_s)
    for col in range(vals.shape[1]):
        out[valid, col] = np.interp(tq[valid], t_truth, vals[:, col])
    return out[:, 0] if squeeze else out
