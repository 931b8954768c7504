"""The metrics.json document of one evaluated session (layout: docs/metrics.md)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from hil.estimation.config import actuator_names
from hil.estimation.pipeline import pose_method_name
from hil.evaluation.delay import estimate_delay
from hil.evaluation.errors import IMU_NAMES, POSE_AXES, angle_error_deg, pose_error
from hil.evaluation.sampling import SamplingStats
from hil.evaluation.stats import compute_stats

METRICS_FORMAT = "hil-metrics/1"
FILTERS = ("accel", "complementary", "kalman")
LENGTH_NAMES = actuator_names()  # the default kind's actuators, from its declaration
UNITS = {
    "x_mm": "mm",
    "y_mm": "mm",
    "gamma_deg": "deg",
    "orientation": "deg",
    "lengths": "mm",
    "delay": "samples and ms",
}


def pose_method_names(filters=FILTERS) -> list[str]:
    """The pose methods of metrics.json: LLS with legs {1,3}, LLS with all legs, NR."""
    return ([pose_method_name((1, 3), f) for f in filters] + [pose_method_name((1, 2, 3), f) for f in filters]
            + ["nr"])


def orientation_errors(angles_deg: Mapping[str, np.ndarray], truth_angles_deg) -> dict:
    """{filter: (N, 4) wrapped error of leg 1-3 and platform angles} in degrees."""
    truth = np.asarray(truth_angles_deg, dtype=float)
    return {name: angle_error_deg(est, truth) for name, est in angles_deg.items()}


def pose_errors(poses: Mapping[str, np.ndarray], truth_pose) -> dict:
    """{method: {x_mm, y_mm, gamma_deg: (N,) error}}."""
    return {name: pose_error(est, truth_pose) for name, est in poses.items()}


def compute_metrics(
    *,
    period_s: float,
    truth_pose,
    truth_angles_deg,
    angles_deg: Mapping[str, np.ndarray],
    poses: Mapping[str, np.ndarray],
    lengths_mm,
    truth_lengths_mm,
    sampling: SamplingStats,
    source: Mapping,
    max_delay_samples: int = 20,
    imu_dead=None,
) -> dict:
    """Assemble metrics.json from per-sample arrays aligned on the device samples.

    `angles_deg[filter]` and `truth_angles_deg` are (N, 4) (leg 1-3, platform);
    `poses[method]` and `truth_pose` are (N, 3) `[x_mm, y_mm, gamma_deg]`;
    `lengths_mm` are the potentiometer lengths, `truth_lengths_mm` the inverse kinematics
    of the ground-truth pose. Rows without ground truth hold NaN and are not counted.
    `imu_dead` (N, 4) bool marks the samples whose body angles a dead IMU left NaN; the
    statistics exclude them, and `invalid_samples` says how many there were per body.
    """
    truth_angles = np.asarray(truth_angles_deg, dtype=float)
    orient = orientation_errors(angles_deg, truth_angles)
    pose_err = pose_errors(poses, truth_pose)
    length_err = np.asarray(lengths_mm, dtype=float) - np.asarray(truth_lengths_mm, dtype=float)
    # Delay is measured on continuous angles so a wrap at ±180° is not a jump.
    truth_cont = _unwrap_columns(truth_angles)
    delay = {}
    for name, est in angles_deg.items():
        est_cont = truth_cont + orient[name]
        delay[name] = {
            imu: estimate_delay(est_cont[:, k], truth_cont[:, k], period_s, max_delay_samples).to_dict()
            for k, imu in enumerate(IMU_NAMES)
        }
    return {
        "format": METRICS_FORMAT,
        "units": UNITS,
        "pose": {
            method: {axis: compute_stats(err[axis]).to_dict() for axis in POSE_AXES}
            for method, err in pose_err.items()
        },
        "orientation": {
            name: {imu: compute_stats(err[:, k]).to_dict() for k, imu in enumerate(IMU_NAMES)}
            for name, err in orient.items()
        },
        "delay": delay,
        "lengths": {leg: compute_stats(length_err[:, k]).to_dict() for k, leg in enumerate(LENGTH_NAMES)},
        "sampling": sampling.to_dict(),
        "invalid_samples": invalid_sample_counts(imu_dead, len(truth_angles)),
        "source": dict(source),
    }


def invalid_sample_counts(imu_dead, n: int) -> dict:
    """{"imu_dead": {body: samples}}: what the statistics excluded because a sensor was dead."""
    dead = np.zeros((n, len(IMU_NAMES)), dtype=bool) if imu_dead is None else np.asarray(imu_dead, dtype=bool)
    return {"imu_dead": {imu: int(dead[:, k].sum()) for k, imu in enumerate(IMU_NAMES)}}


def _unwrap_columns(angles_deg: np.ndarray) -> np.ndarray:
    out = np.array(angles_deg, dtype=float)
    for k in range(out.shape[1]):
        col = out[:, k]
        finite = np.isfinite(col)
        if finite.sum() > 1:
            col[finite] = np.unwrap(col[finite], period=360.0)
    return out
