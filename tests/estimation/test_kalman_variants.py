"""The Kalman variants of issue 15, item 6 (hil.core.estimation.config.KALMAN_VARIANTS): each
variant's three forms (filterpy reference, vectorised batch, streaming floats) agree, each
matches an independent transcription of its source, and `hil tune` fits each as itself."""

import math

import numpy as np
import pytest

from hil.core.estimation.config import DEFAULT_KALMAN_VARIANT, KALMAN_VARIANTS, EstimatorConfig, EstimatorConfigError
from hil.core.estimation.kalman import KalmanAngleFilter, kalman_batch, kalman_batch_vectorised
from hil.host.replay_estimators import config_summary
from hil.host.tuning import fit_kalman, kalman_run, tune_config

PERIOD_S = 1 / 57.85
Q, R, P0 = (0.004, 0.02), 3.75, (1.0, 0.5)


def _inputs(n=600, seed=0, nan_at=(150,)):
    rng = np.random.default_rng(seed)
    dt = PERIOD_S + rng.normal(0, 3e-4, n)
    t = np.cumsum(dt)
    rate = 30 * np.sin(2 * np.pi * 0.4 * t) + 0.8 + rng.normal(0, 1.0, n)  # 0.8 °/s gyro bias
    truth = 20 + np.cumsum((rate - 0.8) * dt)
    acc = truth + rng.normal(0, math.sqrt(R), n)
    acc[list(nan_at)] = np.nan  # a skipped sample: the state holds in every form
    return acc, rate, dt, truth


def _streaming(acc, rate, dt, variant, q=Q, r=R, p0=P0):
    f = KalmanAngleFilter(q, r, p0, variant)
    return np.array([f.update(a, w, d) for a, w, d in zip(acc.tolist(), rate.tolist(), dt.tolist())])


def _tkj_arduino(acc, rate, dt, q, r, p0):
    """TKJ Electronics' KalmanFilter library (Kalman.cpp, getAngle) transcribed line by line,
    with its 2×2 P written out as the library does (P[0][1] and P[1][0] kept apart)."""
    angle, bias = acc[0], 0.0
    P = [[p0[0], 0.0], [0.0, p0[1]]]
    out = [angle]
    for new_angle, new_rate, d in zip(acc[1:], rate[1:], dt[1:]):
        if not np.isfinite(new_angle):
            out.append(angle)
            continue
        rate_c = new_rate - bias
        angle += d * rate_c
        P[0][0] += d * (d * P[1][1] - P[0][1] - P[1][0] + q[0])
        P[0][1] -= d * P[1][1]
        P[1][0] -= d * P[1][1]
        P[1][1] += q[1] * d
        S = P[0][0] + r
        K = [P[0][0] / S, P[1][0] / S]
        y = new_angle - angle
        angle += K[0] * y
        bias += K[1] * y
        p00, p01 = P[0][0], P[0][1]
        P[0][0] -= K[0] * p00
        P[0][1] -= K[0] * p01
        P[1][0] -= K[1] * p00
        P[1][1] -= K[1] * p01
        out.append(angle)
    return np.array(out)


def _literal(acc, rate, dt, q, r, p0):
    """Eq. (6) as printed, in matrices: x⁻ = F x + B ω, P⁻ = P⁺ + Q, H = [1, 0]."""
    x = np.array([acc[0], 0.0])
    P = np.diag(p0).astype(float)
    Qm, H = np.diag(q), np.array([[1.0, 0.0]])
    out = [x[0]]
    for z, w, d in zip(acc[1:], rate[1:], dt[1:]):
        if not np.isfinite(z):
            out.append(x[0])
            continue
        x = np.array([[1.0, -d], [0.0, 1.0]]) @ x + np.array([d, 0.0]) * w
        P = P + Qm
        S = (H @ P @ H.T)[0, 0] + r
        K = (P @ H.T)[:, 0] / S
        x = x + K * (z - x[0])
        P = P - np.outer(K, K) * S
        out.append(x[0])
    return np.array(out)


@pytest.mark.parametrize("variant", list(KALMAN_VARIANTS))
def test_batch_vectorised_and_streaming_forms_agree_per_variant(variant):
    acc, rate, dt, _ = _inputs()
    ref = kalman_batch(acc, rate, dt, Q, R, P0, variant)
    np.testing.assert_allclose(kalman_batch_vectorised(acc, rate, dt, Q, R, P0, variant), ref, atol=1e-9)
    np.testing.assert_allclose(_streaming(acc, rate, dt, variant), ref, atol=1e-9)


@pytest.mark.parametrize("variant, source", [("arduino", _tkj_arduino), ("literal", _literal)])
def test_each_variant_is_its_source(variant, source):
    acc, rate, dt, _ = _inputs(seed=4)
    np.testing.assert_allclose(_streaming(acc, rate, dt, variant), source(acc, rate, dt, Q, R, P0), atol=1e-9)


def test_variants_are_different_filters_and_the_default_is_the_projects_reading():
    acc, rate, dt, _ = _inputs(seed=5)
    out = {v: _streaming(acc, rate, dt, v) for v in KALMAN_VARIANTS}
    assert DEFAULT_KALMAN_VARIANT == "project" == EstimatorConfig().kalman_variant
    unnamed = KalmanAngleFilter(Q, R, P0)  # what every caller built before the variants
    np.testing.assert_array_equal([unnamed.update(a, w, d) for a, w, d in zip(acc.tolist(), rate.tolist(), dt.tolist())],
                                  out["project"])
    for a, b in (("project", "literal"), ("project", "arduino"), ("literal", "arduino")):
        assert np.max(np.abs(out[a] - out[b])) > 1e-3
    # with a constant step, Q·Δt per second is the project's Q per sample
    dt_c = np.full_like(dt, PERIOD_S)
    np.testing.assert_allclose(_streaming(acc, rate, dt_c, "arduino", q=(Q[0] / PERIOD_S, Q[1] / PERIOD_S)),
                               _streaming(acc, rate, dt_c, "project"), atol=1e-9)


def test_variant_is_a_configuration_key_round_tripped_through_toml():
    for variant in KALMAN_VARIANTS:
        cfg = EstimatorConfig(kalman_variant=variant)
        assert EstimatorConfig.from_toml(cfg.to_toml()).kalman_variant == variant
    assert EstimatorConfig().with_keys({"kalman.variant": "literal"}).kalman_variant == "literal"
    with pytest.raises(EstimatorConfigError, match=r"kalman.variant: 'tkj' is not one of"):
        EstimatorConfig(kalman_variant="tkj")


@pytest.mark.parametrize("variant", list(KALMAN_VARIANTS))
def test_tuning_recovers_each_variants_q_from_its_own_output(variant):
    acc, rate, dt, _ = _inputs(3000, seed=6, nan_at=())
    q_true = (0.003, 0.0004) if variant != "arduino" else (0.15, 0.02)  # arduino: per second
    truth = _streaming(acc, rate, dt, variant, q=q_true, p0=(0.0, 0.0))
    fit = fit_kalman(acc, rate, dt, truth, kalman_run((0.0, 0.0), variant), q0=(0.01, 0.01), r=R)
    if variant == "literal":
        # without the F propagation P's off-diagonal stays 0: the bias gain is 0, q_bias acts on nothing
        assert fit.q_angle == pytest.approx(q_true[0], rel=1e-3)
        np.testing.assert_array_equal(_streaming(acc, rate, dt, variant, q=(q_true[0], 1.0), p0=(0.0, 0.0)), truth)
        return
    assert (fit.q_angle, fit.q_bias) == pytest.approx(q_true, rel=1e-3)


def test_tune_config_fits_the_configurations_variant_and_keeps_it():
    acc, rate, dt, truth = _inputs(3000, seed=7, nan_at=())
    cols = lambda v: np.column_stack([v] * 4)  # noqa: E731 - the four planar bodies alike
    fits = {}
    for variant in ("project", "arduino"):
        base = EstimatorConfig(kalman_variant=variant)
        tuned = tune_config(base, cols(acc), cols(rate), dt, cols(truth))
        assert tuned.config.kalman_variant == variant
        fits[variant] = tuned.config.kalman_q[0]
    # the same optimum seen through Q per second: about the per-sample Q over the mean step
    assert fits["arduino"][0] == pytest.approx(fits["project"][0] / np.mean(dt), rel=0.05)


def test_the_reports_configuration_line_names_a_variant_other_than_the_default():
    assert "Kalman diag Q" in config_summary(EstimatorConfig(), "defaults")
    assert "Kalman (literal variant) diag Q" in config_summary(EstimatorConfig(kalman_variant="literal"), "defaults")
