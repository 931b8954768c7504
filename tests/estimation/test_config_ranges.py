"""Estimator configurations outside sane ranges are refused naming the key and the range,
whether read from TOML or built in code (the tuner's); legal-looking values that would only give
NaN or flag every sample are refused too."""

import math
import warnings

import numpy as np
import pytest

from hil.core.estimation.config import LIMITS, EstimatorConfig, EstimatorConfigError
from hil.core.estimation.kalman import kalman_batch_vectorised

Q4 = "[0.001, 0.005], [0.001, 0.005], [0.001, 0.005]"


@pytest.mark.parametrize("text,key,fragment", [
    (f"[kalman]\nq = [[1e308, 0.005], {Q4}]", "kalman.q", "1e+308 is outside [0, 1e+06] deg² per sample"),
    (f"[kalman]\nq = [[-1, 0.005], {Q4}]", "kalman.q", "-1 is outside"),
    ("[kalman]\nr = [0, 0.5, 3.75, 1.5]", "kalman.r", "0 is outside [1e-09, 1e+06] deg²"),
    ("[kalman]\nr = [inf, 0.5, 3.75, 1.5]", "kalman.r", "all values must be finite"),
    ("[kalman]\np0 = [-0.1, 0]", "kalman.p0", "-0.1 is outside"),
    ("[complementary]\ntau = [1.0, 0.9, 0.9, 0.9]", "complementary.tau", "1 is outside (0, 1)"),
    ("[complementary]\ntau = [0.0, 0.9, 0.9, 0.9]", "complementary.tau", "0 is outside (0, 1)"),
    ("[complementary]\ntau = [nan, 0.9, 0.9, 0.9]", "complementary.tau", "must be finite"),
    ("[orientation]\naccel_min_g = 1.2", "orientation.accel_min_g", "1.2 is outside [0, 0.9] g"),
    ("[orientation]\nmax_dt_s = 1e-6", "orientation.max_dt_s", "1e-06 is outside [0.001, 60] s"),
    ("[lls]\ncond_limit = 1.01", "lls.cond_limit", "1.01 is outside [10, 1e+16]"),
    ("[nr]\ntol_mm = 1e-15", "nr.tol_mm", "1e-15 is outside [1e-09, 10] mm"),
    ("[nr]\niterations = 0", "nr.iterations", "0 outside the allowed range [1, 1000]"),
    ("[nr]\ninitial_guess = [230, 150, 1e9]", "nr.initial_guess", "gamma_deg 1e+09 is outside [-360, 360] degrees"),
    ("[nr]\ninitial_guess = [1e7, 150, 45]", "nr.initial_guess", "x_mm, y_mm 1e+07 is outside"),
    ("[kalman]\nr = [true, 0.5, 3.75, 1.5]", "kalman.r", "got true (a boolean)"),
    ("[lls]\nleg_sets = [[true, 2]]", "lls.leg_sets", "expected a list of lists of leg numbers"),
    ("[lls]\ncond_limit = " + "1" * 400, "lls.cond_limit", "too large for a number"),
])
def test_out_of_range_values_name_key_range_and_unit(text, key, fragment):
    with pytest.raises(EstimatorConfigError) as info:
        EstimatorConfig.from_toml(text, "est.toml")
    assert info.value.key == key and info.value.file == "est.toml"
    assert fragment in info.value.problem


@pytest.mark.parametrize("changes,key", [
    (dict(kalman_q=((math.nan, 0.005),) * 4), "kalman.q"),
    (dict(kalman_r=(3.75, -0.5, 3.75, 1.5)), "kalman.r"),
    (dict(tau=(0.93, 0.93, 0.93)), "complementary.tau"),
    (dict(lls_cond_limit=math.inf), "lls.cond_limit"),
    (dict(nr_iterations=True), "nr.iterations"),
    (dict(lls_leg_sets=((True, 3),)), "lls.leg_sets"),
])
def test_configurations_built_in_code_are_held_to_the_same_ranges(changes, key):
    with pytest.raises(EstimatorConfigError) as info:
        EstimatorConfig().with_(**changes)
    assert info.value.key == key


def test_the_papers_values_and_the_saved_defaults_are_inside_every_range(tmp_path):
    c = EstimatorConfig()
    path = tmp_path / "est.toml"
    c.save(path)
    assert EstimatorConfig.load(path) == c
    lo, hi, lo_open, hi_open, _, _ = LIMITS["complementary.tau"]
    assert all(lo < t < hi for t in c.tau)


def test_the_edges_of_each_range_are_accepted():
    # the bounds are the documented ones, inclusive where the table says so
    EstimatorConfig().with_(kalman_q=((0.0, 1e6),) * 4, kalman_r=(1e-9, 1e6, 1.0, 1.0), accel_min_g=0.9,
                            lls_cond_limit=10.0, nr_tol_mm=1e-9, max_dt_s=60.0)


def test_q_at_its_bound_stays_finite_where_1e308_gave_two_samples():
    # why the bound: with q = 1e308 the covariance overflows after two samples ("metrics over 2
    # samples"); at the largest accepted q, r and p0 every estimate of a long run is finite
    n = 5000
    acc = 30.0 * np.sin(np.linspace(0.0, 20.0, n))
    rate, dt = np.zeros(n), np.full(n, 0.005)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        huge = kalman_batch_vectorised(acc, rate, dt, (1e308, 1e308), 1.0, (0.0, 0.0))
    assert np.isfinite(huge).sum() == 2
    q_hi = LIMITS["kalman.q"][1]
    for r in (LIMITS["kalman.r"][0], LIMITS["kalman.r"][1]):
        out = kalman_batch_vectorised(acc, rate, dt, (q_hi, q_hi), r, (LIMITS["kalman.p0"][1],) * 2)
        assert np.all(np.isfinite(out))
