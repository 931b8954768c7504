"""A force-limited emulator sends three frames per sample (SAMPLE, SIM_TRUTH, SIM_DYNAMICS) where
the others send two: the lost-sample count of the sampling table stays exact on such a stream,
whatever frames a lossy link drops (the count between two received samples is bounded by their
time gap, which a SIM_DYNAMICS frame does not shift)."""

from __future__ import annotations

import numpy as np
import pytest

from hil.core.evaluation.sampling import lost_samples_before

PERIOD_US = 5000


def _truly_lost(kinds, keep):
    """Per received sample: how many samples were dropped since the previous received one."""
    samples = np.flatnonzero(kinds == "S")
    received = samples[keep[samples]]
    out = np.zeros(received.size, dtype=np.int64)
    previous = -1
    for j, pos in enumerate(received):
        between = samples[(samples > previous) & (samples < pos)]
        out[j] = np.count_nonzero(~keep[between])
        previous = pos
    return out


@pytest.mark.parametrize("drop_rate", [0.02, 0.2, 0.5])
def test_samples_lost_from_triplet_streams_are_counted_exactly(drop_rate):
    rng = np.random.default_rng(12)
    for _ in range(100):
        n = 50
        kinds = np.array(list("STD") * n)
        # a device time per frame: a sample's truth and dynamics carry its t_us, with jitter
        t_us = np.repeat(np.arange(n) * PERIOD_US + rng.integers(-20, 21, n), 3)
        keep = rng.random(kinds.size) > drop_rate
        keep[0] = True
        if np.count_nonzero(keep & (kinds == "S")) < 3:
            continue
        got = kinds[keep]
        lost = lost_samples_before(np.arange(kinds.size)[keep] & 0xFFFF, got == "S", got == "T",
                                   t_us[keep][got == "S"], period_us=PERIOD_US)
        np.testing.assert_array_equal(lost, _truly_lost(kinds, keep))
