"""Sessions too short or too lossy for a fit are refused before any optimiser runs,
with the figure and the minimum; a session that meets the minimums passes."""

import numpy as np
import pytest

from hil.host.tuning import MAX_LOST_FRACTION, MIN_SAMPLES, MIN_SPAN_S, SKIP_SAMPLES, TuneError, check_tunable


def _session(n, rate_hz):
    t = np.arange(n) / rate_hz
    return t, np.full((n, 4), 10.0)


def test_a_five_sample_session_is_too_short():
    t, truth = _session(5, 25.0)
    with pytest.raises(TuneError, match=r"^s\.mcap: too short to tune: 0\.16 s, 0 samples .* at least 2 s and 100 samples$"):
        check_tunable("s.mcap", t, truth, samples=5, lost=0)


def test_long_enough_in_time_but_not_in_samples_is_too_short():
    t, truth = _session(60, 20.0)  # 2.95 s but 40 usable samples
    with pytest.raises(TuneError, match="too short"):
        check_tunable("s.mcap", t, truth, samples=60, lost=0)


def test_every_other_sample_lost_is_too_lossy():
    t, truth = _session(1000, 100.0)
    with pytest.raises(TuneError, match=r"too lossy to tune: 1000 of 2000 samples lost \(50 %\); .* at most 20 % lost$"):
        check_tunable("s.mcap", t[::1], truth, samples=1000, lost=1000)


def test_a_session_at_the_minimums_passes_and_one_sample_less_does_not():
    rate = 100.0
    n = max(int(MIN_SPAN_S * rate) + 1, MIN_SAMPLES + SKIP_SAMPLES)
    t, truth = _session(n, rate)
    lost = int(MAX_LOST_FRACTION * n / (1 - MAX_LOST_FRACTION))
    check_tunable("s.mcap", t, truth, samples=n, lost=lost)
    truth[-1, 2] = np.nan  # leg 3 loses the ground truth of one sample: still enough
    check_tunable("s.mcap", t, truth, samples=n, lost=lost)
    with pytest.raises(TuneError, match="too short"):
        check_tunable("s.mcap", t[:-2], truth[:-2], samples=n - 2, lost=0)
