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


def lost_samples_before(frame_seq, is_sample, is_truth=None, sample_t_us=None, period_us=None) -> np.ndarray:
    """How many sample frames (SAMPLE or SAMPLE_POTS) were lost just before each received sample.

    `frame_seq`: sequence numbers of every accepted device frame in wire order (the device
    numbers all its frames, wrapping at 2^16); `is_sample` / `is_truth`: which of them are
    samples (SAMPLE or SAMPLE_POTS) / SIM_TRUTH. A run of g missing numbers between accepted
    frames A and B is g lost frames. Without simulation truth nearly all traffic is samples, so all g count.
    An emulator sends each SIM_TRUTH right after its SAMPLE and other frames (ACK, PONG,
    STATUS) only between such pairs, so: if A is a SAMPLE the run starts with A's truth;
    if B is a SIM_TRUTH the run ends with B's sample; the rest of the run is whole pairs
    (an odd frame left over is another kind). With `sample_t_us` (the received samples'
    device times) the count between two samples is also capped by their time gap in
    median sample periods, which tells a lost ACK or STATUS from a lost sample when
    there is no truth frame to pair with. `period_us`: the configured sample period, used
    instead of the median when known (a session that lost every other sample has a median
    of two periods, and would cap every gap to nothing). Returns an int64 array, one per sample.
    """
    seq_u = unwrap_seq(frame_seq)
    is_sample = np.asarray(is_sample, dtype=bool).ravel()
    if seq_u.size != is_sample.size:
        raise ValueError(f"{seq_u.size} sequence numbers but {is_sample.size} frame kinds")
    is_truth = np.zeros_like(is_sample) if is_truth is None else np.asarray(is_truth, dtype=bool).ravel()
    sample_pos = np.flatnonzero(is_sample)
    lost = np.zeros(sample_pos.size, dtype=np.int64)
    if seq_u.size < 2 or sample_pos.size == 0:
        return lost
    gaps = np.maximum(np.diff(seq_u) - 1, 0)
    if is_truth.any():
        opens_with_truth = is_sample[:-1] & (gaps > 0)
        closes_with_sample = is_truth[1:] & (gaps > 0)
        middle = np.maximum(gaps - opens_with_truth - closes_with_sample, 0)
        in_gap = middle // 2 + closes_with_sample
    else:
        in_gap = gaps
    # the gap after frame j precedes the first sample at position >= j + 1
    target = np.searchsorted(sample_pos, np.arange(1, seq_u.size), side="left")
    inside = target < sample_pos.size
    np.add.at(lost, target[inside], in_gap[inside])
    if sample_t_us is not None and sample_pos.size > 2:
        t = np.asarray(sample_t_us, dtype=np.int64).ravel()
        dt = np.diff(t).astype(float)
        period = float(np.median(dt)) if period_us is None else float(period_us)
        if period > 0:
            by_time = np.maximum(np.rint(dt / period) - 1, 0).astype(np.int64)
            lost[1:] = np.minimum(lost[1:], by_time)
    return lost


def sampling_stats(t_us, lost_before=None, crc_errors: int = 0, window: int = TABLE2_WINDOW) -> SamplingStats:
    """Table 2 statistics of received samples.

    `t_us`: unwrapped device timestamps of the received samples (µs), in arrival order.
    `lost_before[i]`: samples lost between received samples i-1 and i (see
    `lost_samples_before`); none when omitted. The mean period is taken over the first
    `window` sample periods (all when the session is shorter), like the paper's 1000
    measurements; an interval spanning lost samples counts as that many periods.
    """
    t = np.asarray(t_us, dtype=np.int64).ravel()
    n = int(t.size)
    lost_b = np.zeros(n, dtype=np.int64) if lost_before is None else np.asarray(lost_before, dtype=np.int64).ravel()
    if lost_b.size != n:
        raise ValueError(f"{n} timestamps but {lost_b.size} lost-sample counts")
    lost = int(lost_b[1:].sum()) if n > 1 else 0
    if n < 2:
        return SamplingStats(None, None, n, lost, int(crc_errors), 0)
    spans = 1 + lost_b[1:]
    periods = np.cumsum(spans)
    last = int(np.searchsorted(periods, window, side="right"))  # intervals within the window
    last = max(last, 1)
    mean_period_us = float((t[last] - t[0]) / periods[last - 1])
    return SamplingStats(
        rate_hz=1e6 / mean_period_us if mean_period_us > 0 else None,
        mean_period_us=mean_period_us,
        samples=n,
        lost=lost,
        crc_errors=int(crc_errors),
        window=int(periods[last - 1]),
    )
