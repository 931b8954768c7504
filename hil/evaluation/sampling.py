"""Sampling statistics in the layout of the paper's Table 2.

The paper's sampling rate is the inverse of the mean time between two measurements,
tracked over 1000 measurements. Lost samples come from gaps in the frame sequence
numbers (u16 on the wire), corrupted frames from the decoder's CRC counter.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

TABLE2_WINDOW = 1000
SEQ_MODULUS = 1 << 16


@dataclass(frozen=True)
class SamplingStats:
    rate_hz: float | None
    mean_period_us: float | None
    samples: int
    lost: int
    crc_errors: int
    window: int  # number of inter-sample intervals the mean period was taken over

    def to_dict(self) -> dict:
        return asdict(self)


def unwrap_seq(seq, modulus: int = SEQ_MODULUS) -> np.ndarray:
    """Unwrap a wrapping sequence counter to a monotonic int64 count."""
    seq = np.asarray(seq, dtype=np.int64).ravel()
    if seq.size == 0:
        return seq
    steps = np.diff(seq) % modulus
    return np.concatenate([[seq[0]], seq[0] + np.cumsum(steps)])


def sampling_stats(t_us, seq, crc_errors: int = 0, window: int = TABLE2_WINDOW) -> SamplingStats:
    """Table 2 statistics of received samples.

    `t_us`: unwrapped device timestamps of the received samples (µs), in arrival order.
    `seq`: their frame sequence numbers (wrapping at 2^16); a jump of k > 1 means k - 1
    samples were lost. The mean period is taken over the first `window` intervals
    (all of them when the session is shorter), exactly as the paper's 1000 measurements.
    """
    t = np.asarray(t_us, dtype=np.int64).ravel()
    n = int(t.size)
    seq_u = unwrap_seq(seq)
    if seq_u.size != n:
        raise ValueError(f"{n} timestamps but {seq_u.size} sequence numbers")
    lost = int(np.sum(np.diff(seq_u) - 1)) if n > 1 else 0
    if n < 2:
        return SamplingStats(None, None, n, lost, int(crc_errors), 0)
    intervals = np.diff(t)[:window]
    # A lost sample widens one interval; the paper's mean counts measurements taken, so
    # each interval is divided by the number of periods it spans.
    spans = np.diff(seq_u)[:window]
    mean_period_us = float(intervals.sum() / spans.sum())
    return SamplingStats(
        rate_hz=1e6 / mean_period_us if mean_period_us > 0 else None,
        mean_period_us=mean_period_us,
        samples=n,
        lost=lost,
        crc_errors=int(crc_errors),
        window=int(intervals.size),
    )
