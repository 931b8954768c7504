"""`hil.host.tuning` recovers known filter parameters.

Identifiability is designed in: (a) ground truth produced by the filter itself at known
parameters, so the residual vanishes only there; (b) a stochastic model whose optimal
filter parameters are known in closed form.
"""

import math

import numpy as np
import pytest

from hil.core.estimation.complementary import complementary_batch
from hil.host.tuning import TuneError, fit_complementary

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
    with pytest.raises(TuneError, match="ground truth"):
        fit_complementary(acc, acc, acc + PERIOD_S, np.full(50, np.nan), complementary_batch)


def test_kalman_q_recovered_from_filter_generated_truth():
    from hil.host.tuning import fit_kalman, kalman_run

    rng, dt, rate = _inputs(3000, 4)
    acc = 30 + np.cumsum(rate * dt) + rng.normal(0, 2.0, rate.size)
    run = kalman_run()
    q_true, r_true = (0.004, 0.02), 2.0
    truth = run(acc, rate, dt, *q_true, r_true)
    # R is given: the output depends on Q and R only through Q/R (see hil.host.tuning)
    fit = fit_kalman(acc, rate, dt, truth, run, q0=(0.05, 0.0005), r=r_true)
    assert fit.q_angle == pytest.approx(q_true[0], rel=0.01)
    assert fit.q_bias == pytest.approx(q_true[1], rel=0.01)
    assert fit.rmse_deg < 1e-3 < fit.rmse_before_deg


def test_kalman_fit_on_the_filter_model_finds_r_and_an_optimal_q():
    # Data from the filter's own state-space model: angle random walk driven by the
    # bias-corrected gyro rate (q_angle), gyro bias random walk (q_bias), white
    # accelerometer-angle noise (r). R is recovered directly (stated tolerance ±5 %);
    # the fitted Q must filter at least as well as the true Q (it minimises the same
    # error), which an LM that stopped early or a wrong filter would not.
    from hil.host.tuning import fit_kalman, kalman_run

    rng, dt, rate = _inputs(6000, 5)
    q_angle, q_bias, r = 0.01, 0.005, 3.75
    bias = np.cumsum(rng.normal(0, math.sqrt(q_bias), rate.size))
    truth = np.empty(rate.size)
    truth[0] = 30.0
    for i in range(1, rate.size):
        truth[i] = truth[i - 1] + dt[i] * (rate[i] - bias[i - 1]) + rng.normal(0, math.sqrt(q_angle))
    acc = truth + rng.normal(0, math.sqrt(r), rate.size)
    run = kalman_run()
    fit = fit_kalman(acc, rate, dt, truth, run, q0=(0.1, 0.05))
    assert fit.r == pytest.approx(r, rel=0.05)
    rmse_true = math.sqrt(np.mean((run(acc, rate, dt, q_angle, q_bias, r) - truth)[20:] ** 2))
    assert fit.rmse_deg <= rmse_true * 1.001
    assert fit.rmse_deg < fit.rmse_before_deg
    assert 0.2 * q_angle < fit.q_angle < 5 * q_angle
