"""What `hil tune` reads of a recording: per sample the accelerometer angles and rates the
orientation filters take, their time steps and the true angles (hil.host.tuning fits to them).

A long recording (more than hil.host.replay.STREAM_MIN_SAMPLES samples, simulation truth) is
replayed in blocks (hil.host.replay_stream) and `SeriesCollector`, its settings' `collect`,
keeps of each block only these arrays: five numbers a body angle a sample (160 B a sample on
the 3-RPR's four angles), where a one-pass replay holds every estimator's output, some 5 KB a
sample. The arrays are
the one-pass replay's (the blocks' overlap restores each sample's time step and dead-IMU hold;
tested equal), so the fit is the one-pass fit. A shorter recording, or optical truth, is
replayed in one pass, as before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TuneSeries:
    t_s: np.ndarray  # (N,) device time since the first sample
    angle_acc_deg: np.ndarray  # (N, n_angles) accelerometer angles (eq. 3), NaN where unusable
    rate_dps: np.ndarray  # (N, n_angles) gyro rates of the same angles
    dt_s: np.ndarray  # (N,) time steps the filters integrate over
    truth_angles_deg: np.ndarray  # (N, n_angles) ground truth, NaN where none
    angle_names: tuple
    samples: int
    lost: int
    ground_truth: str


class SeriesCollector:
    """The `collect` hook of a streamed replay: keeps each block's fit inputs (accelerometer
    run, rows after the overlap) and nothing else."""

    def __init__(self):
        self._parts: list[tuple] = []

    def __call__(self, run, k: int, block) -> None:
        est = run.by_filter["accel"]
        self._parts.append((block.t_s, est.angle_acc_deg[k:], est.rate_dps[k:], est.dt_s[k:], block.truth_angles_deg))

    @property
    def blocks(self) -> int:
        return len(self._parts)


def tune_series(result, collector: SeriesCollector) -> TuneSeries:
    """The fit's inputs of a replay (`hil.host.replay.ReplayResult`): from the collector when
    the replay streamed (its result holds display rows only), else from the one-pass arrays."""
    session = result.session
    sampling = session.metrics["sampling"]
    if result.estimates is not None:
        est = result.estimates.by_filter["accel"]
        arrays = (session.t_s, est.angle_acc_deg, est.rate_dps, est.dt_s, session.truth_angles_deg)
    else:
        arrays = tuple(np.concatenate(column) for column in zip(*collector._parts))
    return TuneSeries(*arrays, angle_names=tuple(session.angle_names), samples=int(sampling["samples"]),
                      lost=int(sampling["lost"]), ground_truth=session.ground_truth_kind)
