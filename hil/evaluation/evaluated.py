"""One evaluated session: the per-sample arrays the report plots and the metrics it tabulates.

`hil.replay` builds it from a recording; `hil.report` renders one or several of them.
All arrays are aligned on the device samples (row i is sample i); rows without ground
truth hold NaN.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class EvaluatedSession:
    label: str  # short name used in comparison tables and legends
    t_s: np.ndarray  # (N,) device time of each sample, from the first sample
    truth_pose: np.ndarray  # (N, 3) x_mm, y_mm, gamma_deg
    truth_angles_deg: np.ndarray  # (N, 4) leg 1-3 and platform angles
    truth_joints_mm: np.ndarray  # (N, 3, 2) platform joints J_k,2 in the base frame (Fig. 4)
    angles_deg: dict[str, np.ndarray]  # filter -> (N, 4)
    poses: dict[str, np.ndarray]  # method -> (N, 3)
    lengths_mm: np.ndarray  # (N, 3) from the potentiometers
    truth_lengths_mm: np.ndarray  # (N, 3) inverse kinematics of the ground-truth pose
    metrics: dict  # the metrics.json document
    config_summary: str  # one line: the estimator configuration that produced the numbers
    config_toml: str = ""  # the full estimator configuration
    work_mode: int | None = None  # the device's on-board work mode (row of Table 2)
    notes: list[str] = field(default_factory=list)

    @property
    def ground_truth_kind(self) -> str:
        return str(self.metrics.get("source", {}).get("ground_truth", "unknown"))
