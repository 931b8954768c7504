"""`hil.tuning` recovers known filter parameters.

Identifiability is designed in: (a) ground truth produced by the filter itself at known
parameters, so the residual vanishes only there; (b) a stochastic model whose optimal
filter parameters are known in closed form.
"""

import math

import numpy as np
import pytest

from hil.estimation.complementary import complementary_batch
from hil.tuning import fit_complementary

PERIOD_S = 1 / 57.85


def _inputs(n, seed):
    rng = np.random.default_rng(seed)
    dt = PERIOD_S + rng.normal(0, 2e-4, n)
    t = np.cumsum(dt)
    rate = 25 * np.sin(2 * np.pi * 0.45 * t) + 12 * np.sin(2 * np.pi * 1.1 * t + 1) + rng.normal(0, 1.0, n)
    return rng, dt, rate


def test_complementary_tau_recovered_from_filter_generated_truth():
    rng, dt, rate = _inputs(3000, 1)
    acc = 30 + np.cumsum(rate * dt) + rng.normal(0, 3.0, rate.size)
    tau_true = 0.88
    truth = complementary_batch(acc, rate, dt, tau_true)
    fit = fit_complementary(acc, rate, dt, truth, complementary_batch, tau0=0.5)
    assert fit.tau == pytest.approx(tau_true, abs=1e-5)
    assert fit.rmse_deg < 1e-4 < fit.rmse_before_deg


@pytest.mark.parametrize("seed", [2, 3])
def test_complementary_tau_matches_the_optimal_gain_of_a_random_walk(seed):
    # Truth: phi(i) = phi(i-1) + omega·dt + w, w ~ N(0, q); accelerometer angle phi + v, v ~ N(0, r).
    # Eq. (4) is then a steady-state Kalman filter with gain K = 1 - tau, and the
    # mean-square-optimal gain solves K² / (1 - K) = q / r.
    rng, dt, rate = _inputs(8000, seed)
    q, r = 0.02, 9.0
    truth = 30 + np.cumsum(rate * dt + rng.normal(0, math.sqrt(q), rate.size))
    acc = truth + rng.normal(0, math.sqrt(r), rate.size)
    a = q / r
    tau_opt = 1 - (-a + math.sqrt(a * a + 4 * a)) / 2
    fit = fit_complementary(acc, rate, dt, truth, complementary_batch, tau0=0.7)
    assert fit.tau == pytest.approx(tau_opt, abs=0.01)  # stated tolerance: ±0.01 in tau
    assert fit.rmse_deg < fit.rmse_before_deg


def test_fit_refuses_data_without_ground_truth():
    acc = np.zeros(50)
    with pytest.raises(ValueError, match="ground truth"):
        fit_complementary(acc, acc, acc + PERIOD_S, np.full(50, np.nan), complementary_batch)
