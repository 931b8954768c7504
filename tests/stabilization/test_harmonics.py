"""The harmonic estimator against the values that generated its input."""

from __future__ import annotations

import numpy as np
import pytest

from hil.core.stabilization.harmonics import (
    RecursiveHarmonicFit,
    fit,
    harmonic_values,
    weighted_fit,
)

F1 = 12.0
FREQS = F1 * np.array([1.0, 2.0, 3.0])
AMP = np.array([[0.5, 0.2, 0.08], [0.3, 0.15, 0.05]])  # per signal, per order
PHASE = np.array([[0.4, -1.2, 2.5], [1.9, 0.1, -2.8]])  # y = A sin(w t + phase)


def _signal(t, rng, noise=0.02, offset=(0.1, -0.2)):
    w = 2 * np.pi * FREQS
    y = np.asarray(offset)[None, :] + np.einsum("mk,nmk->nm", AMP, np.sin(w[None, None, :] * t[:, None, None] + PHASE[None]))
    return y + rng.normal(0.0, noise, y.shape)


def _amp_phase(phasors):
    # Re(Z e^{jwt}) = |Z| cos(wt + arg Z) = |Z| sin(wt + arg Z + pi/2)
    return np.abs(phasors), np.angle(phasors) + np.pi / 2


def _wrapped(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def test_recursive_fit_recovers_amplitudes_and_phases_of_a_noisy_sum_of_harmonics():
    rng = np.random.default_rng(3)
    t = np.arange(0, 4.0, 1 / 200)
    y = _signal(t, rng)
    rls = RecursiveHarmonicFit(FREQS, 2, forgetting=0.995)
    for ti, yi in zip(t, y):
        rls.update(ti, yi)
    amp, phase = _amp_phase(rls.phasors)
    # noise 0.02 over a memory of ~200 samples: the coefficients' sd is about 0.02 * sqrt(2/200)
    assert np.allclose(amp, AMP, atol=0.01)
    assert np.allclose(_wrapped(phase - PHASE), 0.0, atol=0.01 / AMP.min() * 2)
    assert np.allclose(rls.offsets, [0.1, -0.2], atol=0.01)


def test_recursive_fit_is_the_weighted_least_squares_of_its_samples():
    rng = np.random.default_rng(4)
    t = np.arange(0, 1.0, 1 / 200)
    y = _signal(t, rng, noise=0.05)
    rls = RecursiveHarmonicFit(FREQS, 2, forgetting=0.99, p0=50.0)
    for ti, yi in zip(t, y):
        rls.update(ti, yi)
    assert np.allclose(rls.theta, weighted_fit(t, y, FREQS, 0.99, p0=50.0), atol=1e-8)


def test_batch_fit_recovers_the_lines_beside_a_slow_trend():
    rng = np.random.default_rng(5)
    t = np.arange(3.0, 13.0, 1 / 200)
    y = _signal(t, rng)[:, 0] + 2.0 * np.sin(2 * np.pi * 0.1 * t)
    ph, rms = fit(t, y, FREQS)
    amp, phase = _amp_phase(ph)
    assert np.allclose(amp, AMP[0], atol=0.005)
    assert np.allclose(_wrapped(phase - PHASE[0]), 0.0, atol=0.05)


@pytest.mark.parametrize("ahead_s", [1 / 200, 0.012])
def test_prediction_ahead_matches_the_analytic_signal(ahead_s):
    rng = np.random.default_rng(6)
    t = np.arange(0, 3.0, 1 / 200)
    y = _signal(t, rng, noise=0.0, offset=(0.0, 0.0))
    rls = RecursiveHarmonicFit(FREQS, 2, forgetting=0.995)
    for ti, yi in zip(t, y):
        rls.update(ti, yi)
    t_next = t[-1] + ahead_s
    predicted = harmonic_values(rls.phasors, FREQS, t_next).sum(axis=1)
    analytic = np.einsum("mk,mk->m", AMP, np.sin(2 * np.pi * FREQS[None, :] * t_next + PHASE))
    assert np.allclose(predicted, analytic, atol=1e-6)
