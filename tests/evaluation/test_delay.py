import numpy as np
import pytest

from hil.core.evaluation import estimate_delay

PERIOD_S = 1 / 57.85


def _band_limited(t_s, seed=3):
    rng = np.random.default_rng(seed)
    freqs = rng.uniform(0.1, 2.0, 12)
    phases = rng.uniform(0, 2 * np.pi, 12)
    amps = rng.uniform(1, 5, 12)
    return sum(a * np.sin(2 * np.pi * f * t_s + p) for a, f, p in zip(amps, freqs, phases))


@pytest.mark.parametrize("delay_samples", [0.0, 1.0, 2.5, 3.0, -2.0, 4.3])
def test_delay_of_shifted_signal_is_recovered(delay_samples):
    t = np.arange(810) * PERIOD_S
    reference = _band_limited(t)
    estimate = _band_limited(t - delay_samples * PERIOD_S)
    d = estimate_delay(estimate, reference, PERIOD_S)
    assert d.samples == pytest.approx(delay_samples, abs=0.1)
    assert d.ms == pytest.approx(delay_samples * PERIOD_S * 1000, abs=0.1 * PERIOD_S * 1000)


def test_delay_survives_white_noise_and_missing_truth():
    rng = np.random.default_rng(1)
    t = np.arange(810) * PERIOD_S
    reference = _band_limited(t)
    estimate = _band_limited(t - 2 * PERIOD_S) + rng.normal(0, 1.0, t.size)
    reference[100:130] = np.nan
    assert estimate_delay(estimate, reference, PERIOD_S).samples == pytest.approx(2.0, abs=0.3)


def test_first_order_low_pass_delay_matches_its_group_delay():
    # y[i] = a*y[i-1] + (1-a)*x[i] has low-frequency group delay a/(1-a) samples.
    a = 0.6
    t = np.arange(4000) * PERIOD_S
    rng = np.random.default_rng(5)
    freqs = rng.uniform(0.02, 0.3, 8)
    x = sum(np.sin(2 * np.pi * f * t + p) for f, p in zip(freqs, rng.uniform(0, 6, 8)))
    y = np.empty_like(x)
    y[0] = x[0]
    for i in range(1, x.size):
        y[i] = a * y[i - 1] + (1 - a) * x[i]
    assert estimate_delay(y, x, PERIOD_S).samples == pytest.approx(a / (1 - a), abs=0.1)


def test_constant_series_has_no_delay_value():
    d = estimate_delay(np.ones(100), np.ones(100), PERIOD_S)
    assert d.samples is None and d.ms is None
