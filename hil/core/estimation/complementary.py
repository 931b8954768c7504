"""Complementary filter, eq. (4):

    phi(i) = tau · (phi(i−1) + omega(i) · dt) + (1 − tau) · phi_acc(i),   phi(0) = phi_acc(0)

Wrap-around: written with the prediction p = phi(i−1) + omega·dt, eq. (4) is
phi(i) = p + (1 − tau) · (phi_acc(i) − p); the innovation phi_acc − p is wrapped to
[−180, 180) and so is the state, so a body turning through ±180° is tracked without
a jump (``ComplementaryFilter``, the streaming form).

Batch form: while no innovation reaches ±180°, eq. (4) on the continuous
(unwrapped) accelerometer angle is a first-order linear recursion
y(i) = tau·y(i−1) + u(i), u(i) = tau·omega(i)·dt(i) + (1 − tau)·phi_acc(i), which
``scipy.signal.lfilter`` runs in one vectorised pass. The batch checks that premise
on its own output and runs the streaming form over the recording where it fails
(innovations of 179° or more, or non-finite input, which the streaming form skips),
so both forms always agree.
"""

from __future__ import annotations

import math

import numpy as np

from hil.core.estimation.accel import unwrap_turns
from hil.core.kinematics.interface import wrap_deg

_LINEAR_LIMIT_DEG = 179.0
_INF = math.inf


def eq4_input(tau, omega_dps, dt_s, phi_acc_deg):
    """u(i) of eq. (4) expanded: tau·omega·dt + (1 − tau)·phi_acc (floats or arrays)."""
    return tau * omega_dps * dt_s + (1.0 - tau) * phi_acc_deg


def complementary_batch(phi_acc_deg, omega_dps, dt_s, tau):
    """Filtered angle (N,) in degrees from accelerometer angles, body rates and dt (N,).

    ``dt_s[0]`` is unused (the filter starts at phi_acc(0)). Any number of angles at once:
    angles and rates (N, M) (a joint angle per column: a planar leg's phi, a U joint's u1 and
    u2, ...) with ``tau`` a float or (M,), each column filtered on its own.
    """
    acc = np.asarray(phi_acc_deg, dtype=float)
    omega = np.asarray(omega_dps, dtype=float)
    dt = np.asarray(dt_s, dtype=float)
    if acc.ndim == 2:
        taus = np.broadcast_to(np.asarray(tau, dtype=float), acc.shape[1:])
        out = np.empty_like(acc)
        for j in range(acc.shape[1]):
            out[:, j] = complementary_batch(acc[:, j], omega[:, j], dt, float(taus[j]))
        return out
    if acc.shape[0] == 0:
        return acc.copy()
    cont = acc + 360.0 * unwrap_turns(acc)
    out = np.empty_like(cont)
    out[0] = cont[0]
    if len(cont) > 1:
        u = eq4_input(tau, omega[1:], dt[1:], cont[1:])
        from scipy.signal import lfilter  # scipy takes ~1 s to import: only its callers pay, not `hil --help`

        out[1:], _ = lfilter([1.0], [1.0, -tau], u, zi=[tau * cont[0]])
        innovation = cont[1:] - (out[:-1] + omega[1:] * dt[1:])
        if not np.all(np.abs(innovation) < _LINEAR_LIMIT_DEG):
            f = ComplementaryFilter(tau)
            return np.array([f.update(a, w, d) for a, w, d in zip(acc.tolist(), omega.tolist(), dt.tolist())])
    return wrap_deg(out)


class ComplementaryFilter:
    """Streaming eq. (4) for one body with wrapped innovation and state (degrees)."""

    __slots__ = ("tau", "state")

    def __init__(self, tau: float):
        self.tau = float(tau)
        self.state = None

    def reset(self) -> None:
        """Forget the state: the next finite sample restarts the filter at its phi_acc (eq. 4, i = 0)."""
        self.state = None

    def update(self, phi_acc_deg: float, omega_dps: float, dt_s: float) -> float:
        # A non-finite sample (flagged by the pipeline) is skipped: the state holds, so
        # one corrupt value cannot poison the rest of the recording.
        if not (abs(phi_acc_deg) < _INF and abs(omega_dps) < _INF and abs(dt_s) < _INF):
            return math.nan if self.state is None else self.state
        if self.state is None:
            self.state = (phi_acc_deg + 180.0) % 360.0 - 180.0
            return self.state
        p = self.state + omega_dps * dt_s
        innovation = (phi_acc_deg - p + 180.0) % 360.0 - 180.0
        self.state = (p + (1.0 - self.tau) * innovation + 180.0) % 360.0 - 180.0
        return self.state
