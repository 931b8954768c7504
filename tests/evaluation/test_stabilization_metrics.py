"""The stabilisation metrics on synthetic signals with a known attenuation."""

from __future__ import annotations

import json
import math

import numpy as np

from hil.core.evaluation.stabilization import peak_speed_mm_s, stabilization_metrics, tilt_psd

F1 = 12.0
ORDERS = (1, 2, 3)


def _tilt(t, amps, rng, noise):
    roll = sum(a * np.sin(2 * np.pi * F1 * k * t + 0.3 * k) for k, a in zip(ORDERS, amps))
    pitch = sum(a * np.cos(2 * np.pi * F1 * k * t - 0.7 * k) for k, a in zip(ORDERS, amps))
    return np.column_stack([roll, pitch]) + rng.normal(0.0, noise, (t.size, 2))


def test_a_pair_of_signals_gives_the_attenuation_they_were_made_with():
    rng = np.random.default_rng(0)
    t = np.arange(0, 20.0, 1 / 200)
    open_amp = np.array([0.5, 0.2, 0.08])
    gain_db = np.array([26.0, 14.0, 3.0])
    closed_amp = open_amp * 10 ** (-gain_db / 20)
    open_ = _tilt(t, open_amp, rng, 0.001)
    closed = _tilt(t, closed_amp, rng, 0.001)
    m = stabilization_metrics(t, closed, t, open_, F1, ORDERS, settle_s=2.0)
    got = np.array([h["attenuation_db"] for h in m["harmonics"]])
    assert np.allclose(got, gain_db, atol=0.3)
    # the tilt vector's amplitude: roll and pitch lines of equal amplitude a give a*sqrt(2)
    assert np.allclose([h["open_deg"] for h in m["harmonics"]], open_amp * math.sqrt(2), rtol=0.01)
    assert [h["freq_hz"] for h in m["harmonics"]] == [12.0, 24.0, 36.0]
    # RMS of the tilt of sum of lines: sqrt(sum a^2) (each axis contributes a^2/2 per line)
    assert math.isclose(m["rms_open_deg"], math.sqrt(np.sum(open_amp ** 2)), rel_tol=0.01)
    assert set(m) == {"harmonics", "rms_open_deg", "rms_closed_deg"}


def test_a_slow_manoeuvre_does_not_leak_into_the_lines():
    rng = np.random.default_rng(1)
    t = np.arange(0, 20.0, 1 / 200)
    tilt = _tilt(t, [0.5, 0.2, 0.08], rng, 0.0)
    slow = tilt + 2.0 * np.sin(2 * np.pi * 0.1 * t)[:, None]
    a = stabilization_metrics(t, slow, t, tilt, F1, ORDERS, settle_s=3.0)
    assert all(abs(h["attenuation_db"]) < 0.05 for h in a["harmonics"])


def test_welch_psd_peaks_at_the_lines_and_integrates_to_the_variance():
    rng = np.random.default_rng(2)
    t = np.arange(0, 20.0, 1 / 200)
    tilt = _tilt(t, [0.5, 0.2, 0.08], rng, 0.01)
    f, p = tilt_psd(t, tilt, settle_s=0.0)
    for line in (12.0, 24.0, 36.0):
        near = np.abs(f - line) < 2.0
        assert abs(f[near][np.argmax(p[near])] - line) < 1e-9
        assert p[near].max() > 100 * np.median(p)
    assert math.isclose(np.sum(p) * (f[1] - f[0]), np.sum(np.var(tilt, axis=0)), rel_tol=0.05)


def test_peak_speed_is_the_largest_rate_of_the_lengths():
    t = np.arange(0, 1.0, 1e-3)
    L = np.column_stack([3.0 * np.sin(2 * np.pi * 5 * t), 0.5 * t])
    assert np.allclose(peak_speed_mm_s(t, L), [3.0 * 2 * np.pi * 5, 0.5], rtol=1e-3)


def test_a_session_shorter_than_the_settling_time_gives_nulls_and_says_why():
    # a recovered or cut session: its closed loop ends before the settling time is over
    rng = np.random.default_rng(1)
    t_open, t_closed = np.arange(0, 20.0, 1 / 200), np.arange(0, 2.5, 1 / 200)
    open_ = _tilt(t_open, [0.5, 0.2, 0.08], rng, 0.001)
    closed = _tilt(t_closed, [0.05, 0.05, 0.05], rng, 0.001)
    sat = {"setpoints": 500, "stroke_clipped": 0, "speed_clipped": 0,
           "peak_speed_mm_s": list(peak_speed_mm_s(t_closed[:1], np.zeros((1, 3)))), "max_speed_mm_s": [100.0] * 3}
    m = stabilization_metrics(t_closed, closed, t_open, open_, F1, ORDERS, settle_s=3.0, saturation=sat)
    assert all(h["closed_deg"] is None and h["attenuation_db"] is None for h in m["harmonics"])
    assert all(h["open_deg"] > 0 for h in m["harmonics"])  # the open loop is long enough
    assert m["rms_closed_deg"] is None and m["saturation"]["peak_speed_mm_s"] == [None] * 3
    assert m["note"].startswith("not measured: the closed loop has fewer than")
    json.dumps(m, allow_nan=False)  # metrics.json holds no NaN
