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

Q and R are per step and per IMU (eq. (23) defaults in ``hil.core.estimation.config``).

Variants of the a-priori covariance (``variant``; their sources are documented with
``KALMAN_VARIANTS`` in hil.core.estimation.config, which picks one):

    "project"  P⁻ = F P⁺ Fᵀ + Q        (the reading above; the default)
    "literal"  P⁻ = P⁺ + Q             (eq. (6) as printed: no F propagation)
    "arduino"  P⁻ = F P⁺ Fᵀ + Q·Δt     (TKJ Electronics' KalmanFilter library: Q per second)

The state prediction and the update are the same in all three.
The filter starts at x = [phi_acc(0), 0] with covariance P0. A non-finite sample is
skipped (the state holds) so that one corrupt value cannot poison a whole recording.

Wrap-around: the innovation phi_acc − phi⁻ is wrapped to [−180, 180) (the measurement
is handed to filterpy as phi⁻ + wrap(phi_acc − phi⁻)), and the angle state is wrapped
after each update.

Three forms, tested equal. ``kalman_batch`` runs filterpy's ``KalmanFilter`` (the
reference). One filterpy predict+update costs about 70 µs, too slow for the live chain
(four filters and the LLS within 50 µs per sample) and for replaying and tuning long
recordings, so the streaming ``KalmanAngleFilter`` writes the same 2×2 algebra out in
plain floats, and ``kalman_batch_vectorised`` (what the batch pipeline uses) evaluates
the state recursion for a whole recording at once.
"""

from __future__ import annotations

import math

import numpy as np

from hil.core.estimation.accel import unwrap_turns
from hil.core.estimation.config import DEFAULT_KALMAN_VARIANT, KALMAN_VARIANTS
from hil.core.kinematics.interface import wrap_deg

_INF = math.inf


def make_filterpy(phi0_deg: float, q_diag, r: float, p0_diag):
    """filterpy's KalmanFilter set up as eqs. (5)-(6) (the reference form)."""
    from filterpy.kalman import KalmanFilter  # filterpy imports scipy (~1 s): only the reference pays

    kf = KalmanFilter(dim_x=2, dim_z=1, dim_u=1)
    kf.x = np.array([[float(phi0_deg)], [0.0]])
    kf.P = np.diag(np.asarray(p0_diag, dtype=float))
    kf.Q = np.diag(np.asarray(q_diag, dtype=float))
    kf.R = np.array([[float(r)]])
    kf.H = np.array([[1.0, 0.0]])
    return kf


def _check_variant(variant: str) -> str:
    if variant not in KALMAN_VARIANTS:
        raise ValueError(f"Kalman variant {variant!r}: expected one of {', '.join(KALMAN_VARIANTS)}")
    return variant


def kalman_batch(phi_acc_deg, omega_dps, dt_s, q_diag, r: float, p0_diag, variant: str = DEFAULT_KALMAN_VARIANT):
    """Filtered angle (N,) in degrees through filterpy; ``dt_s[0]`` is unused.

    Any number of angles at once: angles and rates (N, M), with ``q_diag`` (2,) or (M, 2) and
    ``r`` a float or (M,), each column filtered on its own (so does `kalman_batch_vectorised`)."""
    if np.ndim(phi_acc_deg) == 2:
        return _per_column(kalman_batch, phi_acc_deg, omega_dps, dt_s, q_diag, r, p0_diag, variant)
    _check_variant(variant)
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
    q_step = kf.Q.copy()
    out[first] = acc[first]
    F = np.eye(2)
    B = np.zeros((2, 1))
    for i in range(first + 1, len(acc)):
        if not finite[i]:  # skipped, the state holds (as in the streaming form)
            out[i] = kf.x[0, 0]
            continue
        F[0, 1] = -dt[i]
        B[0, 0] = dt[i]
        if variant == "arduino":
            kf.Q = q_step * dt[i]
        posterior = kf.P.copy()
        kf.predict(u=omega[i], B=B, F=F)
        if variant == "literal":
            kf.P = posterior + kf.Q
        prior = kf.x[0, 0]
        kf.update(prior + wrap_deg(acc[i] - prior))
        kf.x[0, 0] = wrap_deg(kf.x[0, 0])
        out[i] = kf.x[0, 0]
    return out


def _per_column(batch, phi_acc_deg, omega_dps, dt_s, q_diag, r, p0_diag, variant):
    """A batch filter run on each column of (N, M) angles with that column's Q and R."""
    acc = np.asarray(phi_acc_deg, dtype=float)
    omega = np.asarray(omega_dps, dtype=float)
    m = acc.shape[1]
    qs = np.broadcast_to(np.asarray(q_diag, dtype=float), (m, 2))
    rs = np.broadcast_to(np.asarray(r, dtype=float), (m,))
    out = np.empty_like(acc)
    for j in range(m):
        out[:, j] = batch(acc[:, j], omega[:, j], dt_s, qs[j], float(rs[j]), p0_diag, variant)
    return out


class KalmanAngleFilter:
    """Streaming eqs. (5)–(6) for one body in plain floats (same algebra as filterpy)."""

    __slots__ = ("q0", "q1", "r", "p0", "x0", "x1", "p00", "p01", "p11", "variant")

    def __init__(self, q_diag, r: float, p0_diag, variant: str = DEFAULT_KALMAN_VARIANT):
        self.variant = _check_variant(variant)
        self.q0, self.q1 = float(q_diag[0]), float(q_diag[1])
        self.r = float(r)
        self.p0 = (float(p0_diag[0]), float(p0_diag[1]))
        self.x0 = None

    def reset(self) -> None:
        """Forget the state: the next finite sample restarts at [phi_acc, 0] with covariance P0."""
        self.x0 = None

    def update(self, phi_acc_deg: float, omega_dps: float, dt_s: float) -> float:
        if not (abs(phi_acc_deg) < _INF and abs(omega_dps) < _INF and abs(dt_s) < _INF):
            return math.nan if self.x0 is None else self.x0  # skipped: the state holds
        if self.x0 is None:
            self.x0, self.x1 = (phi_acc_deg + 180.0) % 360.0 - 180.0, 0.0
            self.p00, self.p01, self.p11 = self.p0[0], 0.0, self.p0[1]
            return self.x0
        bias, p01_old, p11_old = self.x1, self.p01, self.p11
        # a priori: x⁻ = F x + B omega; P⁻ = F P Fᵀ + Q with F = [[1, −dt], [0, 1]]
        x0 = self.x0 - dt_s * bias + dt_s * omega_dps
        if self.variant == "project":
            p01 = p01_old - dt_s * p11_old
            p00 = self.p00 - dt_s * p01_old - dt_s * p01 + self.q0
            p11 = p11_old + self.q1
        elif self.variant == "literal":  # P⁻ = P⁺ + Q
            p01 = p01_old
            p00 = self.p00 + self.q0
            p11 = p11_old + self.q1
        else:  # "arduino": P⁻ = F P Fᵀ + Q·Δt
            p01 = p01_old - dt_s * p11_old
            p00 = self.p00 - dt_s * p01_old - dt_s * p01 + self.q0 * dt_s
            p11 = p11_old + self.q1 * dt_s
        # update with H = [1, 0]: S = P⁻00 + R, K = P⁻[:, 0] / S
        s = p00 + self.r
        k0, k1 = p00 / s, p01 / s
        y = (phi_acc_deg - x0 + 180.0) % 360.0 - 180.0  # wrapped innovation
        x0 = (x0 + k0 * y + 180.0) % 360.0 - 180.0
        self.x0, self.x1 = x0, bias + k1 * y
        # P⁺ = P⁻ − K S Kᵀ
        self.p00 = p00 - k0 * s * k0
        self.p01 = p01 - k0 * s * k1
        self.p11 = p11 - k1 * s * k1
        return x0


def _affine_prefix(A, g):
    """All prefix compositions of x ↦ A_i x + g_i (Hillis–Steele doubling, log2 N passes).

    Returns (A', g') with x_i = A'_i x_0 + g'_i for the recursion x_i = A_i x_{i−1} + g_i.
    """
    A = A.copy()
    g = g.copy()
    shift = 1
    n = len(g)
    while shift < n:
        A_prev, g_prev = A[:-shift], g[:-shift]
        g[shift:] = np.einsum("nij,nj->ni", A[shift:], g_prev) + g[shift:]
        A[shift:] = A[shift:] @ A_prev
        shift *= 2
    return A, g


def kalman_batch_vectorised(phi_acc_deg, omega_dps, dt_s, q_diag, r: float, p0_diag,
                            variant: str = DEFAULT_KALMAN_VARIANT):
    """``kalman_batch`` without filterpy's per-step cost; tested equal to it.

    The gains depend only on dt, Q, R and P0, so they come from the 2×2 covariance
    recursion in plain floats; given the gains, the state recursion is affine,
    x_i = (I − K_i H)(F_i x_{i−1} + B_i omega_i) + K_i z_i, and is evaluated for the whole
    recording at once by prefix composition. A skipped (non-finite) sample is the
    identity map. This holds on the continuous accelerometer angle while every
    innovation stays within ±179°; otherwise the filterpy form runs.
    """
    if np.ndim(phi_acc_deg) == 2:
        return _per_column(kalman_batch_vectorised, phi_acc_deg, omega_dps, dt_s, q_diag, r, p0_diag, variant)
    _check_variant(variant)
    acc_all = wrap_deg(np.asarray(phi_acc_deg, dtype=float))
    omega_all = np.asarray(omega_dps, dtype=float)
    dt_all = np.asarray(dt_s, dtype=float)
    out = np.full(acc_all.shape, np.nan)
    finite_all = np.isfinite(acc_all) & np.isfinite(omega_all) & np.isfinite(dt_all)
    if not finite_all.any():
        return out
    first = int(np.argmax(finite_all))
    acc, omega, dt, finite = acc_all[first:], omega_all[first:], dt_all[first:], finite_all[first:]
    n = acc.shape[0]
    z = acc.copy()
    z[finite] = acc[finite] + 360.0 * unwrap_turns(acc[finite])
    if n == 1:
        out[first] = acc[0]
        return out
    q0, q1, r = float(q_diag[0]), float(q_diag[1]), float(r)
    p00, p01, p11 = float(p0_diag[0]), 0.0, float(p0_diag[1])
    k = np.zeros((n, 2))
    for i, (d, ok) in enumerate(zip(dt.tolist(), finite.tolist())):
        if i == 0 or not ok:
            continue  # a skipped sample leaves the covariance as it is
        if variant == "project":
            m01 = p01 - d * p11
            m00 = p00 - d * p01 - d * m01 + q0
            m11 = p11 + q1
        elif variant == "literal":  # P⁻ = P⁺ + Q
            m01, m00, m11 = p01, p00 + q0, p11 + q1
        else:  # "arduino": P⁻ = F P Fᵀ + Q·Δt
            m01 = p01 - d * p11
            m00 = p00 - d * p01 - d * m01 + q0 * d
            m11 = p11 + q1 * d
        s = m00 + r
        k0, k1 = m00 / s, m01 / s
        p00, p01, p11 = m00 - k0 * s * k0, m01 - k0 * s * k1, m11 - k1 * s * k1
        k[i] = k0, k1
    fin = finite[1:]
    k0, k1 = k[1:, 0], k[1:, 1]
    d = np.where(fin, dt[1:], 0.0)
    w = np.where(fin, omega[1:], 0.0)
    zz = np.where(fin, z[1:], 0.0)
    A = np.empty((n - 1, 2, 2))
    A[:, 0, 0] = 1.0 - k0
    A[:, 0, 1] = -(1.0 - k0) * d
    A[:, 1, 0] = -k1
    A[:, 1, 1] = 1.0 + k1 * d
    g = np.stack([(1.0 - k0) * d * w + k0 * zz, -k1 * d * w + k1 * zz], axis=-1)
    A[~fin] = np.eye(2)
    g[~fin] = 0.0
    Ap, gp = _affine_prefix(A, g)
    states = np.einsum("nij,j->ni", Ap, np.array([z[0], 0.0])) + gp
    prev = np.concatenate([[[z[0], 0.0]], states[:-1]])
    prior = prev[:, 0] + d * (w - prev[:, 1])
    if not np.all(np.abs(zz - prior)[fin] < 179.0):
        return kalman_batch(phi_acc_deg, omega_dps, dt_s, q_diag, r, p0_diag, variant)
    out[first] = z[0]
    out[first + 1 :] = states[:, 0]
    return wrap_deg(out)
