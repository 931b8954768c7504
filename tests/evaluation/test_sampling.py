import numpy as np
import pytest

from hil.evaluation import sampling_stats
from hil.evaluation.sampling import lost_samples_before, unwrap_seq


def test_rate_is_inverse_mean_period_over_1000_samples():
    rng = np.random.default_rng(2)
    period_us = 17286.0  # Table 2 row 4: 57.85 Hz
    t = np.cumsum(rng.normal(period_us, 300.0, 2500)).astype(np.int64)
    s = sampling_stats(t)
    expected = (t[1000] - t[0]) / 1000
    assert s.window == 1000
    assert s.mean_period_us == pytest.approx(expected)
    assert s.rate_hz == pytest.approx(1e6 / expected)
    assert s.samples == 2500 and s.lost == 0 and s.crc_errors == 0


def test_lost_samples_do_not_shorten_the_period():
    period_us = 2502
    k = np.arange(1200)
    keep = np.ones(k.size, bool)
    keep[[10, 11, 12, 600, 1100]] = False
    t = k[keep] * period_us
    lost_before = np.zeros(keep.sum(), dtype=int)
    lost_before[10] = 3  # the received sample after the run 10-12
    lost_before[600 - 3] = 1
    lost_before[1100 - 4] = 1
    s = sampling_stats(t, lost_before, crc_errors=4)
    assert s.lost == 5 and s.samples == keep.sum() and s.crc_errors == 4
    assert s.mean_period_us == pytest.approx(period_us)
    assert s.window == 1000


def test_lost_samples_from_sequence_gaps_without_truth_frames():
    seq = np.arange(65530, 65530 + 40) % 65536
    keep = np.ones(40, bool)
    keep[[3, 4, 20]] = False  # 20 is after the wrap
    lost = lost_samples_before(seq[keep], np.ones(keep.sum(), bool))
    assert lost.sum() == 3
    assert lost[3] == 2 and lost[18] == 1


def test_lost_samples_when_each_sample_is_followed_by_its_truth_frame():
    # frames: S0 T0 S1 T1 ... with seq 0..; lose S2 alone, then T4 alone, then S6+T6 together
    kinds = np.array([k % 2 == 0 for k in range(20)])
    seq = np.arange(20)
    lost_frames = {4, 9, 12, 13}
    keep = np.array([s not in lost_frames for s in seq])
    lost = lost_samples_before(seq[keep], kinds[keep], truth_follows_sample=True)
    assert lost.sum() == 2  # S2 and S6; the lone truth frame T4 is no sample
    received_sample_seq = seq[keep][kinds[keep]]
    assert dict(zip(received_sample_seq.tolist(), lost.tolist()))[6] == 1
    assert dict(zip(received_sample_seq.tolist(), lost.tolist()))[14] == 1


def test_unwrap_seq_is_monotonic_across_wrap():
    assert list(unwrap_seq([65534, 65535, 0, 1, 3])) == [65534, 65535, 65536, 65537, 65539]


def test_short_session_has_no_rate():
    s = sampling_stats([5])
    assert s.rate_hz is None and s.samples == 1
