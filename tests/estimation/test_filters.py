"""Orientation filters against hand-computed steps of eqs. (3)–(6), filterpy, and wrap-around."""

import math

import numpy as np
import pytest

from hil.core.estimation.accel import accel_angle_deg, body_rate_dps, eq3_angle_deg, unwrap_turns
from hil.core.estimation.complementary import ComplementaryFilter, complementary_batch
from hil.core.estimation.kalman import KalmanAngleFilter, kalman_batch
from hil.core.rig import accel_angle, body_rate

from synthetic_recording import make_recording


def test_accel_angle_of_raw_counts_is_eq3_and_matches_rig_helper(rig):
    rec = make_recording(rig, n=200, static=True)
    for i in range(4):
        deg, mag = accel_angle_deg(rig, i, rec["imu_raw"][:, i, :3])
        si = rec["imu_raw"][:, i, :3] * rig.imus[i].accel_lsb_mps2
        np.testing.assert_allclose(deg, np.degrees(accel_angle(rig, i, si)), atol=1e-9)
        # Static and noise-free: only int16 quantisation separates it from the truth.
        err = (deg - np.degrees(rec["angle_rad"][:, rig.imus[i].body_index]) + 180) % 360 - 180
        assert np.max(np.abs(err)) < 0.01
        np.testing.assert_allclose(mag, 1.0, atol=1e-3)
        # Paper mounting: eq. (3) is atan2(a_y, a_z) of the raw counts.
        raw = rec["imu_raw"][:, i, :3].astype(float)
        np.testing.assert_allclose(deg, np.degrees(np.arctan2(raw[:, 1], raw[:, 2])), atol=1e-9)
        np.testing.assert_allclose(
            body_rate_dps(rig, i, rec["imu_raw"][:, i, 3:]), body_rate(rig, i, rec["imu_raw"][:, i, 3:] * rig.imus[i].gyro_lsb_dps)
        )


def test_complementary_matches_hand_computed_eq4_steps():
    acc = [10.0, 12.0, 11.0, 13.0]
    omega = [0.0, 50.0, -20.0, 10.0]
    dt = [0.0, 0.02, 0.02, 0.01]
    tau = 0.93
    # eq. (4) by hand: phi(i) = tau (phi(i−1) + omega dt) + (1 − tau) phi_acc
    p0 = 10.0
    p1 = 0.93 * (10.0 + 50.0 * 0.02) + 0.07 * 12.0  # 11.07
    p2 = 0.93 * (p1 - 20.0 * 0.02) + 0.07 * 11.0
    p3 = 0.93 * (p2 + 10.0 * 0.01) + 0.07 * 13.0
    assert p1 == pytest.approx(11.07)
    expected = [p0, p1, p2, p3]
    np.testing.assert_allclose(complementary_batch(acc, omega, dt, tau), expected, atol=1e-12)
    f = ComplementaryFilter(tau)
    np.testing.assert_allclose([f.update(a, w, d) for a, w, d in zip(acc, omega, dt)], expected, atol=1e-12)


def _kalman_by_hand(acc, omega, dt, q, r, p0):
    """Eqs. (5)–(6) as interpreted in hil.core.estimation.kalman, with explicit matrices."""
    x = np.array([acc[0], 0.0])
    P = np.diag(p0)
    Q = np.diag(q)
    H = np.array([[1.0, 0.0]])
    out = [acc[0]]
    for i in range(1, len(acc)):
        F = np.array([[1.0, -dt[i]], [0.0, 1.0]])
        B = np.array([dt[i], 0.0])
        x = F @ x + B * omega[i]
        P = F @ P @ F.T + Q
        S = (H @ P @ H.T)[0, 0] + r
        K = (P @ H.T)[:, 0] / S
        x = x + K * (acc[i] - x[0])
        P = P - np.outer(K, K) * S
        out.append(x[0])
    return np.array(out)


def test_kalman_first_step_by_hand():
    # x⁻ = [10 + 0.02·50, 0]; P⁻ = P0 + Q (F P0 Fᵀ with P0 = 0); K = [0.001, 0.005]/(0.001 + 3.75)
    acc, omega, dt = [10.0, 12.0], [0.0, 50.0], [0.0, 0.02]
    prior = 11.0
    k0 = 0.001 / (0.001 + 3.75)
    expected = prior + k0 * (12.0 - prior)
    got = kalman_batch(acc, omega, dt, (0.001, 0.005), 3.75, (0.0, 0.0))
    assert got[0] == 10.0 and got[1] == pytest.approx(expected, abs=1e-12)
    f = KalmanAngleFilter((0.001, 0.005), 3.75, (0.0, 0.0))
    assert [f.update(a, w, d) for a, w, d in zip(acc, omega, dt)][1] == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("p0", [(0.0, 0.0), (2.0, 0.5)])
def test_kalman_filterpy_float_form_and_matrix_equations_agree(p0):
    rng = np.random.default_rng(4)
    n = 1500
    dt = np.r_[0.0, rng.uniform(0.015, 0.019, n - 1)]
    t = np.cumsum(dt)
    truth = 30 + 15 * np.sin(1.1 * t)
    acc = truth + rng.normal(0, 2.0, n)
    omega = 16.5 * np.cos(1.1 * t) + 0.8 + rng.normal(0, 0.3, n)  # gyro with 0.8 °/s bias
    ref = _kalman_by_hand(acc, omega, dt, (0.001, 0.005), 3.75, p0)
    fp = kalman_batch(acc, omega, dt, (0.001, 0.005), 3.75, p0)
    f = KalmanAngleFilter((0.001, 0.005), 3.75, p0)
    fl, bias = [], []
    for a, w, d in zip(acc, omega, dt):
        fl.append(f.update(a, w, d))
        bias.append(f.x1)
    fl = np.array(fl)
    np.testing.assert_allclose(fp, ref, atol=1e-10)
    np.testing.assert_allclose(fl, fp, atol=1e-10)
    # The bias state learns the gyro offset, and the filter beats the raw angle.
    assert np.mean(bias[500:]) == pytest.approx(0.8, abs=0.3)
    assert np.std(fl[100:] - truth[100:]) < 0.5 * np.std(acc - truth)


def test_complementary_batch_equals_streaming_on_noisy_data():
    rng = np.random.default_rng(6)
    n = 1000
    acc = wrap(rng.uniform(-180, 180) + np.cumsum(rng.normal(0, 3, n)))
    omega = rng.normal(0, 20, n)
    dt = np.r_[0.0, rng.uniform(0.01, 0.03, n - 1)]
    batch = complementary_batch(acc, omega, dt, 0.93)
    f = ComplementaryFilter(0.93)
    stream = np.array([f.update(a, w, d) for a, w, d in zip(acc, omega, dt)])
    np.testing.assert_allclose(stream, batch, rtol=0, atol=1e-9)


def wrap(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


@pytest.mark.parametrize("kind", ["complementary", "kalman"])
def test_filters_track_a_body_turning_through_180_degrees(kind):
    rng = np.random.default_rng(8)
    n = 800
    dt = np.full(n, 0.017)
    truth_cont = 150.0 + np.cumsum(dt * 40.0)  # 150° → 380°: crosses ±180° once
    truth = wrap(truth_cont)
    acc = wrap(truth + rng.normal(0, 2.0, n))
    omega = np.full(n, 40.0) + rng.normal(0, 0.2, n)
    if kind == "complementary":
        out = complementary_batch(acc, omega, dt, 0.93)
    else:
        out = kalman_batch(acc, omega, dt, (0.001, 0.005), 3.75, (0.0, 0.0))
    err = wrap(out - truth)
    assert np.all(out >= -180) and np.all(out < 180)
    assert np.max(np.abs(err[50:])) < 3.0  # no 360° excursion at the crossing


def test_unwrap_removes_jumps_by_whole_turns():
    a = np.array([170.0, 179.0, -175.0, -170.0, 175.0, -179.9, 179.9])
    k = unwrap_turns(a)
    cont = a + 360 * k
    assert np.all(np.abs(np.diff(cont)) < 180)
    np.testing.assert_array_equal(k, np.round(k))
    np.testing.assert_allclose(cont, np.degrees(np.unwrap(np.radians(a))), atol=1e-9)


def test_eq3_float_and_array_forms_agree():
    rng = np.random.default_rng(9)
    fx, fy = rng.normal(size=1000), rng.normal(size=1000)
    arr = eq3_angle_deg(math.pi / 2, fx, fy, np.arctan2)
    flt = [eq3_angle_deg(math.pi / 2, float(a), float(b), math.atan2) for a, b in zip(fx, fy)]
    np.testing.assert_allclose(arr, flt, rtol=0, atol=1e-12)


def test_complementary_batch_falls_back_where_innovations_reach_180_degrees():
    rng = np.random.default_rng(10)
    n = 300
    acc = wrap(20 + rng.normal(0, 1, n))
    omega = rng.normal(0, 5, n)
    omega[100] = 12000.0  # a corrupt gyro sample: the prediction jumps by ~200°
    dt = np.full(n, 0.017)
    batch = complementary_batch(acc, omega, dt, 0.93)
    f = ComplementaryFilter(0.93)
    stream = np.array([f.update(a, w, d) for a, w, d in zip(acc, omega, dt)])
    np.testing.assert_allclose(batch, stream, rtol=0, atol=1e-9)
    # The wrapped innovation pulls the state back the short way round, towards 20°.
    assert abs(wrap(batch[-1] - 20)) < 3


def test_kalman_innovation_is_wrapped_across_the_branch_cut():
    # Prior just below +180°, measurement just above −180°: the innovation is +0.4°, not −359.6°.
    acc, omega, dt = [179.8, -179.8], [0.0, 0.0], [0.0, 0.02]
    got = kalman_batch(acc, omega, dt, (0.001, 0.005), 3.75, (1.0, 0.0))
    k0 = 1.001 / (1.001 + 3.75)
    assert wrap(got[1] - (179.8 + k0 * 0.4)) == pytest.approx(0, abs=1e-9)
    f = KalmanAngleFilter((0.001, 0.005), 3.75, (1.0, 0.0))
    assert [f.update(a, w, d) for a, w, d in zip(acc, omega, dt)][1] == pytest.approx(got[1], abs=1e-9)


@pytest.mark.parametrize("kind", ["complementary", "kalman"])
def test_a_nan_sample_is_skipped_not_propagated(kind):
    rng = np.random.default_rng(11)
    n = 200
    acc = 30 + rng.normal(0, 1, n)
    omega = rng.normal(0, 2, n)
    dt = np.full(n, 0.017)
    acc[[0, 50]] = np.nan
    omega[120] = np.inf
    if kind == "complementary":
        batch = complementary_batch(acc, omega, dt, 0.93)
        f = ComplementaryFilter(0.93)
    else:
        batch = kalman_batch(acc, omega, dt, (0.001, 0.005), 3.75, (0.0, 0.0))
        f = KalmanAngleFilter((0.001, 0.005), 3.75, (0.0, 0.0))
    stream = np.array([f.update(a, w, d) for a, w, d in zip(acc, omega, dt)])
    assert np.isnan(batch[0]) and batch[1] == pytest.approx(acc[1])  # starts at the first finite phi_acc
    assert np.all(np.isfinite(batch[1:]))
    assert batch[50] == batch[49] and batch[120] == batch[119]  # held over the bad samples
    np.testing.assert_allclose(stream, batch, rtol=0, atol=1e-9)
    assert abs(batch[-1] - 30) < 3


@pytest.mark.parametrize("case", ["smooth", "wrap", "spike", "nan", "short"])
def test_vectorised_kalman_equals_filterpy(case):
    from hil.core.estimation.kalman import kalman_batch_vectorised

    rng = np.random.default_rng(12)
    n = 2 if case == "short" else 1500
    dt = np.r_[0.0, rng.uniform(0.012, 0.022, n - 1)]
    t = np.cumsum(dt)
    truth = (170.0 + 40 * np.sin(0.8 * t)) if case == "wrap" else 30 + 10 * np.sin(t)
    acc = wrap(truth + rng.normal(0, 2.0, n))
    omega = np.gradient(truth, t) if n > 2 else np.zeros(n)
    omega = omega + 0.4 + rng.normal(0, 0.3, n)
    if case == "spike":
        omega[700] = 15000.0  # innovation beyond ±179°: the vectorised form must defer to filterpy
    if case == "nan":
        acc[[0, 300, 301]] = np.nan  # skipped samples, including the first
        omega[900] = np.inf
    for q, r, p0 in [((0.001, 0.005), 3.75, (0.0, 0.0)), ((0.01, 0.0003), 0.5, (4.0, 1.0))]:
        ref = kalman_batch(acc, omega, dt, q, r, p0)
        got = kalman_batch_vectorised(acc, omega, dt, q, r, p0)
        both = np.isfinite(ref)
        np.testing.assert_array_equal(np.isfinite(got), both)
        np.testing.assert_allclose(wrap(got[both] - ref[both]), 0, atol=1e-9)
        assert np.all(got[both] >= -180) and np.all(got[both] < 180)
