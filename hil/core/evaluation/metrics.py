"""The metrics.json document of one evaluated session (layout: docs/metrics.md).

Every section is keyed by the kind's names: pose coordinates by their edge names (`x_mm`,
`y_mm`, `gamma_deg` for the planar 3-RPR; `x_mm` ... `yaw_deg` for spatial kinds), orientation
and delay by body angle (`leg1`, ..., `platform` for the 3-RPR, `leg1.u1`, `platform.roll` for a
6-UPS: `hil.core.estimation.pipeline.Estimates.angle_names`), lengths by leg. The defaults are the
planar names, so the 3-RPR layout is the one it has always been.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from hil.core.estimation.config import actuator_names
from hil.core.estimation.pipeline import STATUS_LENGTH_RANGE, STATUS_NAMES, STATUS_NR_NOT_CONVERGED, pose_method_name
from hil.core.evaluation.delay import estimate_delay
from hil.core.evaluation.errors import IMU_NAMES, POSE_AXES, angle_error_deg, is_angle_name, pose_error
from hil.core.evaluation.sampling import SamplingStats
from hil.core.evaluation.stats import compute_stats

METRICS_FORMAT = "hil-metrics/1"
FILTERS = ("accel", "complementary", "kalman")
LENGTH_NAMES = actuator_names()  # the default kind's actuators, from its declaration


def units(pose_names=POSE_AXES) -> dict:
    """The "units" section: one entry per pose coordinate (its edge unit), then the others."""
    return ({name: "deg" if is_angle_name(name) else "mm" for name in pose_names}
            | {"orientation": "deg", "lengths": "mm", "delay": "samples and ms"})


UNITS = units()


def pose_method_names(filters=FILTERS) -> list[str]:
    """The pose methods of metrics.json: LLS with legs {1,3}, LLS with all legs, NR."""
    return ([pose_method_name((1, 3), f) for f in filters] + [pose_method_name((1, 2, 3), f) for f in filters]
            + ["nr"])


def orientation_errors(angles_deg: Mapping[str, np.ndarray], truth_angles_deg) -> dict:
    """{filter: (N, n_angles) wrapped error of every body angle} in degrees."""
    truth = np.asarray(truth_angles_deg, dtype=float)
    return {name: angle_error_deg(est, truth) for name, est in angles_deg.items()}


def pose_errors(poses: Mapping[str, np.ndarray], truth_pose, pose_names=POSE_AXES) -> dict:
    """{method: {edge name: (N,) error}}, e.g. {x_mm, y_mm, gamma_deg}."""
    return {name: pose_error(est, truth_pose, pose_names) for name, est in poses.items()}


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
    pose_status=None,
    pose_names=POSE_AXES,
    angle_names=IMU_NAMES,
    body_names=IMU_NAMES,
    length_names=LENGTH_NAMES,
) -> dict:
    """Assemble metrics.json from per-sample arrays aligned on the device samples, in edge units.

    `angles_deg[filter]` and `truth_angles_deg` are (N, n_angles) degrees, columns `angle_names`
    (the planar leg 1-3 and platform by default); `poses[method]` and `truth_pose` are
    (N, n_pose), columns the edge `pose_names` (mm and degrees; `[x_mm, y_mm, gamma_deg]` by
    default); `lengths_mm` are the potentiometer lengths (N, n_act), columns the actuators
    `length_names`, `truth_lengths_mm` the inverse kinematics of the ground-truth pose. Rows
    without ground truth hold NaN and are not counted. `imu_dead` (N, n_bodies) bool, columns `body_names`, marks the samples whose body
    angles a dead IMU left NaN; the statistics exclude them, and `invalid_samples` says how
    many there were per body. `pose_status` {method: (N,) STATUS_* bits of that method's own
    estimate} (NR's `Estimates.nr_status`): its NaN poses (an invalid estimate: NR not
    converged) are excluded from the statistics like every NaN, and `invalid_samples.pose`
    counts them, by status.
    """
    pose_names, angle_names = tuple(pose_names), tuple(angle_names)
    truth_angles = np.asarray(truth_angles_deg, dtype=float)
    if truth_angles.ndim != 2 or truth_angles.shape[1] != len(angle_names):
        raise ValueError(f"truth angles must be (N, {len(angle_names)}) for {', '.join(angle_names)}; "
                         f"got {truth_angles.shape}")
    orient = orientation_errors(angles_deg, truth_angles)
    pose_err = pose_errors(poses, truth_pose, pose_names)
    length_err = np.asarray(lengths_mm, dtype=float) - np.asarray(truth_lengths_mm, dtype=float)
    legs = tuple(length_names)
    # Delay is measured on continuous angles so a wrap at ±180° is not a jump.
    truth_cont = _unwrap_columns(truth_angles)
    delay = {}
    for name, est in angles_deg.items():
        est_cont = truth_cont + orient[name]
        delay[name] = {
            imu: estimate_delay(est_cont[:, k], truth_cont[:, k], period_s, max_delay_samples).to_dict()
            for k, imu in enumerate(angle_names)
        }
    return {
        "format": METRICS_FORMAT,
        "units": units(pose_names),
        "pose": {
            method: {axis: compute_stats(err[axis]).to_dict() for axis in pose_names}
            for method, err in pose_err.items()
        },
        "orientation": {
            name: {imu: compute_stats(err[:, k]).to_dict() for k, imu in enumerate(angle_names)}
            for name, err in orient.items()
        },
        "delay": delay,
        "lengths": {leg: compute_stats(length_err[:, k]).to_dict() for k, leg in enumerate(legs)},
        "sampling": sampling.to_dict(),
        "invalid_samples": invalid_sample_counts(imu_dead, len(truth_angles), body_names, pose_status, poses),
        "source": dict(source),
    }


def invalid_sample_counts(imu_dead, n: int, body_names=IMU_NAMES, pose_status=None, poses=None) -> dict:
    """{"imu_dead": {body: samples}}: what the statistics excluded because a sensor was dead;
    with `pose_status` {method: (N,) STATUS_* bits} and `poses` {method: (N, n_pose)}, also
    "pose": {method: {"excluded": samples whose pose is NaN, <status name>: those of them
    carrying that bit}} (`pose_invalid_counts`)."""
    dead = np.zeros((n, len(body_names)), dtype=bool) if imu_dead is None else np.asarray(imu_dead, dtype=bool)
    out = {"imu_dead": {imu: int(dead[:, k].sum()) for k, imu in enumerate(body_names)}}
    if pose_status:
        out["pose"] = {method: pose_invalid_counts(status, poses[method]) for method, status in pose_status.items()}
    return out


# The bits that leave an NR sample without a pose: every one is a key of invalid_samples.pose.nr,
# zero or not, so the document's layout does not depend on the session (sweeps tabulate it).
NR_INVALID_BITS = (STATUS_NR_NOT_CONVERGED, STATUS_LENGTH_RANGE)


def pose_invalid_counts(status, pose, bits=NR_INVALID_BITS) -> dict:
    """{"excluded": NaN poses, <status name>: those of them with that bit, for each of `bits`}:
    one method's invalid estimates."""
    status = np.asarray(status, dtype=np.uint32)
    invalid = ~np.all(np.isfinite(np.asarray(pose, dtype=float)), axis=1)
    out = {"excluded": int(invalid.sum())}
    for bit in bits:
        out[STATUS_NAMES[bit]] = int(np.sum(invalid & ((status & bit) != 0)))
    return out


def add_invalid_counts(total: dict | None, part: dict) -> dict:
    """`total` + `part`, two invalid_samples documents summed key by key (blocks of one recording)."""
    total = {} if total is None else total
    for key, section in part.items():
        into = total.setdefault(key, {})
        for name, value in section.items():
            if isinstance(value, dict):
                counts = into.setdefault(name, {})
                for status, k in value.items():
                    counts[status] = counts.get(status, 0) + k
            else:
                into[name] = into.get(name, 0) + value
    return total


def _unwrap_columns(angles_deg: np.ndarray) -> np.ndarray:
    out = np.array(angles_deg, dtype=float)
    for k in range(out.shape[1]):
        col = out[:, k]
        finite = np.isfinite(col)
        if finite.sum() > 1:
            col[finite] = np.unwrap(col[finite], period=360.0)
    return out


def nr_pose_status(est) -> dict | None:
    """compute_metrics' `pose_status` of an `Estimates`: NR's own bits, where the run had pots."""
    return None if est.nr_status is None else {"nr": est.nr_status}


def nr_invalid_note(invalid: dict) -> str | None:
    """The report's line on the NR samples the statistics excluded (NaN: not converged)."""
    nr = invalid.get("pose", {}).get("nr")
    if not nr or not nr["excluded"]:
        return None
    why = ", ".join(f"{name} {k}" for name, k in nr.items() if name != "excluded" and k)
    return f"NR: {nr['excluded']} samples without a pose ({why}), NaN and excluded from statistics"
