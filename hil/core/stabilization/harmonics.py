"""Harmonics of a known fundamental: the least-squares fit over a record (the reference, and
what the evaluation uses) and its recursive form with forgetting (what the controller runs
sample by sample).

A signal is modelled as y(t) = c0 + Σ_k (a_k·sin(ω_k t) + b_k·cos(ω_k t)), ω_k = 2π·f_k. Its
harmonic k is carried as the complex phasor Z_k = b_k − j·a_k, so that the harmonic's value is
Re(Z_k·e^{jω_k t}), its amplitude |Z_k| and its derivative the phasor j·ω_k·Z_k: a delay,
a gain or an integration of one harmonic is one complex product.
"""

from __future__ import annotations

import numpy as np


def regressors(t_s, freqs_hz) -> np.ndarray:
    """(..., 1 + 2K) rows [1, sin ω_1 t, cos ω_1 t, ..., sin ω_K t, cos ω_K t]."""
    t = np.asarray(t_s, dtype=float)[..., None]
    w = 2.0 * np.pi * np.asarray(freqs_hz, dtype=float)
    out = np.empty(t.shape[:-1] + (1 + 2 * w.size,))
    out[..., 0] = 1.0
    out[..., 1::2] = np.sin(w * t)
    out[..., 2::2] = np.cos(w * t)
    return out


def phasors_of(theta) -> np.ndarray:
    """(..., K) complex phasors Z_k = b_k − j·a_k from coefficients (..., 1 + 2K)."""
    theta = np.asarray(theta, dtype=float)
    return theta[..., 2::2] - 1j * theta[..., 1::2]


def harmonic_values(phasors, freqs_hz, t_s) -> np.ndarray:
    """(..., K) each harmonic's value Re(Z_k·e^{jω_k t}) at time t_s (a scalar)."""
    w = 2.0 * np.pi * np.asarray(freqs_hz, dtype=float)
    return np.real(np.asarray(phasors) * np.exp(1j * w * float(t_s)))


def fit(t_s, y, freqs_hz, trend: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares fit of the harmonics to a record: `t_s` (N,), `y` (N,) or (N, M).
    Returns (phasors (K,) or (M, K), residual RMS () or (M,)). With `trend`, a straight line
    is fitted beside them, so a slow drift over the record does not leak into the lines."""
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    A = regressors(t - t[0], freqs_hz)
    if trend:
        A = np.column_stack([A, (t - t.mean()) / max(np.ptp(t), 1e-12)])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ coef
    # the phasors refer to t = 0 of the record's own time, not t[0]: rotate them back
    w = 2.0 * np.pi * np.asarray(freqs_hz, dtype=float)
    ph = phasors_of(coef[: 1 + 2 * w.size].T) * np.exp(-1j * w * t[0])
    return ph, np.sqrt(np.mean(resid ** 2, axis=0))


class RecursiveHarmonicFit:
    """Recursive least squares of the harmonic coefficients with exponential forgetting, for
    M signals that share the regressors (one covariance P for all of them): after samples
    (t_i, y_i) it holds the minimiser of Σ_i λ^{n−i}·|y_i − θ·φ(t_i)|² + λ^n·|θ|²/p0, the
    weighted least squares `weighted_fit` computes in one batch (the equality is tested).

    `forgetting` λ sets the memory, about 1/(1 − λ) samples; `p0` the initial covariance."""

    def __init__(self, freqs_hz, n_signals: int, forgetting: float, p0: float = 1e3):
        if not 0.0 < forgetting <= 1.0:
            raise ValueError(f"forgetting factor {forgetting} is not in (0, 1]")
        self.freqs_hz = np.asarray(freqs_hz, dtype=float)
        self.forgetting = float(forgetting)
        n = 1 + 2 * self.freqs_hz.size
        self.theta = np.zeros((n_signals, n))
        self.P = np.eye(n) * p0
        self.samples = 0

    def update(self, t_s: float, y) -> None:
        phi = regressors(t_s, self.freqs_hz)
        lam = self.forgetting
        Pphi = self.P @ phi
        k = Pphi / (lam + phi @ Pphi)
        err = np.asarray(y, dtype=float) - self.theta @ phi
        self.theta += np.outer(err, k)
        self.P = (self.P - np.outer(k, Pphi)) / lam
        self.samples += 1

    @property
    def phasors(self) -> np.ndarray:
        """(M, K) the current harmonic phasors."""
        return phasors_of(self.theta)

    @property
    def offsets(self) -> np.ndarray:
        """(M,) the constant term (the slow part's mean over the memory)."""
        return self.theta[:, 0].copy()


def weighted_fit(t_s, y, freqs_hz, forgetting: float, p0: float = 1e3) -> np.ndarray:
    """The batch form of `RecursiveHarmonicFit` after the samples (t_s (N,), y (N, M)): the
    coefficients (M, 1 + 2K) of the exponentially weighted, p0-regularised least squares."""
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float).reshape(t.size, -1)
    A = regressors(t, freqs_hz)
    w = forgetting ** np.arange(t.size - 1, -1, -1, dtype=float)
    reg = forgetting ** t.size / p0
    lhs = (A * w[:, None]).T @ A + reg * np.eye(A.shape[1])
    rhs = (A * w[:, None]).T @ y
    return np.linalg.solve(lhs, rhs).T
