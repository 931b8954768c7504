import numpy as np
import pytest

from hil.evaluation import sampling_stats
from hil.evaluation.sampling import unwrap_seq


def test_rate_is_inverse_mean_period_over_1000_samples():
    rng = np.random.default_rng(2)
    period_us = 17286.0  # Table 2 row 4: 57.85 Hz
    t = np.cumsum(rng.normal(period_us, 300.0, 2500)).astype(np.int64)
    s = sampling_stats(t, np.arange(2500))
    expected = (t[1000] - t[0]) / 1000
    assert s.window == 1000
    assert s.mean_period_us == pytest.approx(expected)
    assert s.rate_hz == pytest.approx(1e6 / expected)
    assert s.samples == 2500 and s.lost == 0 and s.crc_errors == 0


def test_lost_samples_counted_from_wrapping_sequence_numbers():
    period_us = 2502
    seq_all = np.arange(65000, 65000 + 1200)
    keep = np.ones(seq_all.size, bool)
    keep[[10, 11, 12, 600, 1100]] = False  # one loss straddles nothing, one after the wrap
    t = (seq_all[keep] - 65000) * period_us
    s = sampling_stats(t, seq_all[keep] % 65536, crc_errors=4)
    assert s.lost == 5
    assert s.samples == keep.sum()
    assert s.crc_errors == 4
    # a lost sample widens an interval but not the period of the measurements taken
    assert s.mean_period_us == pytest.approx(period_us)


def test_unwrap_seq_is_monotonic_across_wrap():
    assert list(unwrap_seq([65534, 65535, 0, 1, 3])) == [65534, 65535, 65536, 65537, 65539]


def test_short_session_has_no_rate():
    s = sampling_stats([5], [0])
    assert s.rate_hz is None and s.samples == 1
