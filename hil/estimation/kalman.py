"""Kalman filter of eqs. (5)–(6) on filterpy, with state [angle, gyro bias].

Interpretation of eqs. (5)–(6) (the printed text lost its signs and matrix layout):

    x = [phi, omega_err]ᵀ (deg, deg/s); the input is the gyro rate omega_x (deg/s)
    a priori:   x⁻ = F x⁺ + B omega,   F = [[1, −dt], [0, 1]],   B = [dt, 0]ᵀ
                (the angle advances by the bias-corrected rate omega − omega_err)
                P⁻ = F P⁺ Fᵀ + Q        (printed as P⁺ + Q; the F propagation is the
                                          standard form filterpy implements)
    H = [1, 0]: the accelerometer angle measures the angle, so the innovation is
                phi_acc − phi⁻ as printed in eq. (5) (the printed H = [0 1] would
                measure the bias and contradict that innovation)
    S = H P⁻ Hᵀ + R,  K = P⁻ Hᵀ S⁻¹,  x⁺ = x⁻ + K (phi_acc − phi⁻),  P⁺ = P⁻ − K S Kᵀ

Q and R are per step and per IMU (eq. (23) defaults in ``hil.estimation.config``).
The filter starts at x = [phi_acc(0), 0] with covariance P0. A non-finite sample is
skipped (the state holds) so that one corrupt value cannot poison a whole recording.

Wrap-around: the innovation phi_acc − phi⁻ is wrapped to [−180, 180) (the measurement
is handed to filterpy as phi⁻ + wrap(phi_acc − phi⁻)), and the angle state is wrapped
after each update.

Two forms. ``kalman_batch`` runs filterpy's ``KalmanFilter`` (the reference). The
streaming ``KalmanAngleFilter`` writes the same 2×2 algebra out in plain floats,
because one filterpy predict+update costs tens of µs and the live chain (four
filters and the LLS) must stay under 50 µs per sample; a test proves both give the
same numbers.
"""

from __future__ import annotations

import math

import numpy as np
from filterpy.kalman import KalmanFilter

from hil.estimation.accel import wrap_deg


def make_filterpy(phi0_deg: float, q_diag, r: float, p0_diag) -> KalmanFilter:
    kf = KalmanFilter(dim_x=2, dim_z=1, dim_u=1)
    kf.x = np.array([[float(phi0_deg)], [0.0]])
    kf.P = np.diag(np.asarray(p0_diag, dtype=float))
    kf.Q = np.diag(np.asarray(q_diag, dtype=float))
    kf.R = np.array([[float(r)]])
    kf.H = np.array([[1.0, 0.0]])
    return kf


def kalman_batch(phi_acc_deg, omega_dps, dt_s, q_diag, r: float, p0_diag):
    """Filtered angle (N,) in degrees through filterpy; ``dt_s[0]`` is unused."""
    acc = wrap_deg(np.asarray(phi_acc_deg, dtype=float))
    if acc.shape[0] == 0:
        return acc.copy()
    omega = np.asarray(omega_dps, dtype=float)
    dt = np.asarray(dt_s, dtype=float)
    out = np.full_like(acc, np.nan)
    finite = np.isfinite(acc) & np.isfinite(omega) & np.isfinite(dt)
    if not finite.any():
        return out
    first = int(np.argmax(finite))
    kf = make_filterpy(acc[first], q_diag, r, p0_diag)
    out[first] = acc[first]
    F = np.eye(2)
    B = np.zeros((2, 1))
    for i in range(first + 1, len(acc)):
        if not finite[i]:  # skipped, the state holds (as in the streaming form)
            out[i] = kf.x[0, 0]
            continue
        F[0, 1] = -dt[i]
        B[0, 0] = dt[i]
        kf.predict(u=omega[i], B=B, F=F)
        prior = kf.x[0, 0]
        kf.update(prior + wrap_deg(acc[i] - prior))
        kf.x[0, 0] = wrap_deg(kf.x[0, 0])
        out[i] = kf.x[0, 0]
    return out


class KalmanAngleFilter:
    """Streaming eqs. (5)–(6) for one body in plain floats (same algebra as filterpy)."""

    __slots__ = ("q0", "q1", "r", "p0", "x0", "x1", "p00", "p01", "p11")

    def __init__(self, q_diag, r: float, p0_diag):
        self.q0, self.q1 = float(q_diag[0]), float(q_diag[1])
        self.r = float(r)
        self.p0 = (float(p0_diag[0]), float(p0_diag[1]))
        self.x0 = None

    def update(self, phi_acc_deg: float, omega_dps: float, dt_s: float) -> float:
        if not (abs(phi_acc_deg) < math.inf and abs(omega_dps) < math.inf and abs(dt_s) < math.inf):
            return math.nan if self.x0 is None else self.x0  # skipped: the state holds
        if self.x0 is None:
            self.x0, self.x1 = (phi_acc_deg + 180.0) % 360.0 - 180.0, 0.0
            self.p00, self.p01, self.p11 = self.p0[0], 0.0, self.p0[1]
            return self.x0
        # a priori: x⁻ = F x + B omega; P⁻ = F P Fᵀ + Q with F = [[1, −dt], [0, 1]]
        x0 = self.x0 - dt_s * self.x1 + dt_s * omega_dps
        x1 = self.x1
        p01 = self.p01 - dt_s * self.p11
        p00 = self.p00 - dt_s * self.p01 - dt_s * p01 + self.q0
        p11 = self.p11 + self.q1
        # update with H = [1, 0]: S = P⁻00 + R, K = P⁻[:, 0] / S
        s = p00 + self.r
        k0, k1 = p00 / s, p01 / s
        y = (phi_acc_deg - x0 + 180.0) % 360.0 - 180.0  # wrapped innovation
        self.x0, self.x1 = (x0 + k0 * y + 180.0) % 360.0 - 180.0, x1 + k1 * y
        # P⁺ = P⁻ − K S Kᵀ
        self.p00 = p00 - k0 * s * k0
        self.p01 = p01 - k0 * s * k1
        self.p11 = p11 - k1 * s * k1
        return self.x0
