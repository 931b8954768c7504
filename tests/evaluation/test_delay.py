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


@pytest.mark.parametrize("delay_samples", [0.0, 1.0, 2.5, 4.0, 3.0, -2.0, 4.3])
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


def _first_order(x, a):
    y = np.empty_like(x)
    y[0] = x[0]
    for i in range(1, x.size):
        y[i] = a * y[i - 1] + (1 - a) * x[i]
    return y


def _phase_delay_samples(a, omega):
    # H(e^iw) = (1 - a) / (1 - a e^-iw): phase delay -arg(H)/w, a/(1 - a) as w -> 0
    return np.arctan2(a * np.sin(omega), 1 - a * np.cos(omega)) / omega


@pytest.mark.parametrize("a", [0.3, 0.6, 0.75])
def test_causal_first_order_low_pass_lags_by_its_phase_delay(a):
    t = np.arange(4000) * PERIOD_S
    rng = np.random.default_rng(5)
    freqs = rng.uniform(0.5, 2.0, 8)
    x = sum(np.sin(2 * np.pi * f * t + p) for f, p in zip(freqs, rng.uniform(0, 6, 8)))
    d = estimate_delay(_first_order(x, a), x, PERIOD_S).samples
    band = _phase_delay_samples(a, 2 * np.pi * freqs * PERIOD_S)
    assert d > 0
    assert band.min() - 0.1 <= d <= band.max() + 0.1


def test_standard_error_covers_the_scatter_of_noisy_estimates():
    # 40 noisy records of one 2-sample shift: the estimates scatter as their standard
    # errors say (about 95 % within two of them), not several samples beyond
    t = np.arange(810) * PERIOD_S
    hits, spread = 0, []
    for seed in range(40):
        rng = np.random.default_rng(100 + seed)
        reference = _band_limited(t, seed=seed)
        estimate = _band_limited(t - 2 * PERIOD_S, seed=seed) + rng.normal(0, 2.0, t.size)
        d = estimate_delay(estimate, reference, PERIOD_S)
        hits += abs(d.samples - 2.0) <= 2 * d.se_samples
        spread.append(d.samples)
    assert hits >= 34
    assert np.median(spread) == pytest.approx(2.0, abs=0.1)


def test_white_noise_alone_gives_no_delay_not_a_random_one():
    rng = np.random.default_rng(9)
    d = estimate_delay(rng.normal(size=810), rng.normal(size=810), PERIOD_S)
    assert d.samples is None or abs(d.samples) <= 3 * d.se_samples


def test_constant_series_has_no_delay_value():
    d = estimate_delay(np.ones(100), np.ones(100), PERIOD_S)
    assert d.samples is None and d.ms is None
