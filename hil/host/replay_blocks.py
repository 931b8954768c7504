"""Replay's estimators over a recording decoded in blocks, carrying their state from block to
block by overlap: each block is estimated together with the last `warmup` samples before it
(`run_estimators`, the one-pass batch form), whose outputs are dropped.

Over the overlap every piece of state the batch form builds from the recording's start comes
back to the one-pass value: the time step of the first sample (its predecessor is there), the
dead-IMU hold (`dead_imu_hold_s` of device time), the complementary filter (its start decays as
tau^n: 0.93^400 < 1e-12), the Kalman filter of eqs. (5)-(6) (from P0, the covariance reaches its
steady state and the state's start decays with the slowest eigenvalue of (I − KH)F, 0.9955 per
sample at 500 Hz with the paper's Q and R: 1e-12 after about 6000 samples), the Mahony attitude
filter, a kind's yaw warm start, and NR, restarted from the eq. (24) guess and converged to the
same pose at its tolerance. `WARMUP_SAMPLES` = 8192 covers them; the block-equality test holds
block-wise replay to one pass to 1e-9.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hil.host.recorded_samples import DecodedSamples
from hil.host.replay_estimators import EstimatorRun, run_estimators

WARMUP_SAMPLES = 8192
_ROW_FIELDS = ("t_us", "t_device_us", "seq", "imu_raw", "pot_raw", "drive", "state")


def take_rows(samples: DecodedSamples, rows) -> DecodedSamples:
    return dataclasses.replace(samples, **{k: getattr(samples, k)[rows] for k in _ROW_FIELDS})


def join_rows(a: DecodedSamples | None, b: DecodedSamples) -> DecodedSamples:
    if a is None or a.t_us.size == 0:
        return b
    return dataclasses.replace(b, **{k: np.concatenate([getattr(a, k), getattr(b, k)]) for k in _ROW_FIELDS})


def drop_rows(run: EstimatorRun, k: int) -> EstimatorRun:
    """The run without its first k rows (`by_filter` keeps the whole overlap: the live check
    looks samples up in it by time)."""
    return EstimatorRun({f: a[k:] for f, a in run.angles_deg.items()}, {m: p[k:] for m, p in run.poses.items()},
                        run.lengths_mm[k:], run.rate_dps[k:], run.by_filter)


class BlockEstimators:
    """`run(block)` → (this block's EstimatorRun, the run over overlap + block, overlap + block
    samples, overlap length)."""

    def __init__(self, rig, config, warmup: int = WARMUP_SAMPLES):
        self.rig, self.config, self.warmup = rig, config, int(warmup)
        self._prefix: DecodedSamples | None = None

    def run(self, block: DecodedSamples):
        ext = join_rows(self._prefix, block)
        k = ext.t_us.size - block.t_us.size
        run_ext = run_estimators(self.rig, self.config, ext)
        self._prefix = take_rows(ext, slice(max(ext.t_us.size - self.warmup, 0), None))
        return drop_rows(run_ext, k), run_ext, ext, k
