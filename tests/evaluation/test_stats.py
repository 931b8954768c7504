import math

import numpy as np
import pytest
from scipy.stats import norm

from hil.core.evaluation import compute_stats, wrap_deg
from hil.core.evaluation.errors import angle_error_deg


def test_stats_of_small_array_match_hand_computation():
    s = compute_stats([-3.0, 1.0, 2.0])
    assert s.n == 3
    assert s.median == 1.0
    assert s.max_abs == 3.0
    assert s.rmse == pytest.approx(math.sqrt((9 + 1 + 4) / 3))
    assert s.variance == pytest.approx(((-3) ** 2 + 1 + 4) / 3)  # mean is 0
    # linear interpolation between order statistics: p25 sits halfway between -3 and 1
    assert s.p25 == pytest.approx(-1.0)
    assert s.p75 == pytest.approx(1.5)


def test_stats_of_large_normal_sample_match_distribution_quantiles():
    rng = np.random.default_rng(7)
    mu, sigma = 0.8, 2.5
    s = compute_stats(rng.normal(mu, sigma, 400_000))
    assert s.median == pytest.approx(mu, abs=0.02)
    assert s.p25 == pytest.approx(mu + sigma * norm.ppf(0.25), abs=0.02)
    assert s.p75 == pytest.approx(mu + sigma * norm.ppf(0.75), abs=0.02)
    # the whiskers cover the middle 99.3 %
    assert s.p0_35 == pytest.approx(mu + sigma * norm.ppf(0.0035), abs=0.06)
    assert s.p99_65 == pytest.approx(mu + sigma * norm.ppf(0.9965), abs=0.06)
    assert s.variance == pytest.approx(sigma**2, rel=0.01)
    assert s.rmse == pytest.approx(math.sqrt(mu**2 + sigma**2), rel=0.01)


def test_non_finite_values_are_skipped_and_empty_gives_none():
    s = compute_stats([1.0, np.nan, 3.0, np.inf])
    assert s.n == 2 and s.median == 2.0
    empty = compute_stats([np.nan, np.nan])
    assert empty.n == 0
    assert all(v is None for k, v in empty.to_dict().items() if k != "n")


def test_stats_round_trip_through_dict():
    s = compute_stats(np.linspace(-1, 4, 51))
    assert type(s).from_dict(s.to_dict()) == s


def test_angle_errors_wrap_to_plus_minus_180():
    assert angle_error_deg(179.0, -179.0) == pytest.approx(-2.0)
    assert angle_error_deg(-179.0, 179.0) == pytest.approx(2.0)
    assert angle_error_deg(10.0, 370.0) == pytest.approx(0.0)
    wrapped = wrap_deg(np.linspace(-1000, 1000, 2001))
    assert wrapped.min() >= -180.0 and wrapped.max() < 180.0
    assert np.allclose(np.cos(np.radians(wrapped)), np.cos(np.radians(np.linspace(-1000, 1000, 2001))))
