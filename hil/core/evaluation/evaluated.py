"""One evaluated session: the per-sample arrays the report plots and the metrics it tabulates.

`hil.host.replay` builds it from a recording; `hil.report` renders one or several of them.
All arrays are aligned on the device samples (row i is sample i); rows without ground
truth hold NaN. This is the report's edge form: poses in the kind's edge units (mm and
degrees, columns `pose_names`), angles in degrees (columns `angle_names`). `hil.host.replay`
converts the core's mm + rad into it once, with `hil.core.kinematics.interface.pose_to_edge`.
The name fields default to the planar 3-RPR's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hil.core.estimation.config import DEFAULT_KIND
from hil.core.evaluation.errors import IMU_NAMES, POSE_AXES
from hil.core.evaluation.metrics import LENGTH_NAMES


@dataclass
class EvaluatedSession:
    label: str  # short name used in comparison tables and legends
    t_s: np.ndarray  # (N,) device time of each sample, from the first sample
    truth_pose: np.ndarray  # (N, n_pose) edge units, columns pose_names (planar: x_mm, y_mm, gamma_deg)
    truth_angles_deg: np.ndarray  # (N, n_angles) body angles, columns angle_names (planar: legs 1-3, platform)
    truth_joints_mm: np.ndarray  # (N, n_legs, 2 or 3) platform joints in the base frame (Fig. 4)
    angles_deg: dict[str, np.ndarray]  # filter -> (N, n_angles)
    poses: dict[str, np.ndarray]  # method -> (N, n_pose), edge units
    lengths_mm: np.ndarray  # (N, n_act) from the potentiometers
    truth_lengths_mm: np.ndarray  # (N, n_act) inverse kinematics of the ground-truth pose
    metrics: dict  # the metrics.json document
    config_summary: str  # one line: the estimator configuration that produced the numbers
    config_toml: str = ""  # the full estimator configuration
    work_mode: int | None = None  # the device's on-board work mode (row of Table 2)
    notes: list[str] = field(default_factory=list)
    pose_names: tuple[str, ...] = POSE_AXES  # the kind's pose edge names
    angle_names: tuple[str, ...] = IMU_NAMES  # one per body angle: "leg1", or "leg1.u1" on a two-angle body
    body_names: tuple[str, ...] = IMU_NAMES  # the bodies that carry an IMU
    length_names: tuple[str, ...] = LENGTH_NAMES  # the actuators
    kind: str = DEFAULT_KIND  # the mechanism kind (the paper's Table 2 figures are the 3-RPR's)
    # A long session's arrays hold only the rows of each pixel column's error extremes
    # (hil.core.evaluation.decimate); its boxplots come from the metrics' statistics.
    display_decimated: bool = False
    # (N,) hil.core.evaluation.nr_track codes: NR converged / not / in a wrong assembly mode;
    # None where replay did not judge it (spatial kinds; the decimated display rows of a
    # recording replayed in blocks, whose estimates CSV has every code)
    nr_status: np.ndarray | None = None
    # (N,) NR's length residual, mm (hil.core.estimation.pipeline.Estimates.nr_residual_mm); None
    # without NR
    nr_residual_mm: np.ndarray | None = None
    # a session on a moving base: hil.host.stabilization_recording.stabilization_section's dict
    # (its "metrics" are metrics.json's `stabilization`), for the report's Stabilisation section
    stabilization: dict | None = None

    @property
    def ground_truth_kind(self) -> str:
        return str(self.metrics.get("source", {}).get("ground_truth", "unknown"))
