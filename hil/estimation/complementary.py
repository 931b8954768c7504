"""Complementary filter, eq. (4):

    phi(i) = tau · (phi(i−1) + omega(i) · dt) + (1 − tau) · phi_acc(i),   phi(0) = phi_acc(0)

Wrap-around: the filter runs on the continuous (unwrapped) accelerometer angle,
``phi_acc + 360·K`` (see ``accel.unwrap_turns``), so a body turning through ±180°
is tracked without a jump; the output is wrapped to [−180, 180).

Batch form: eq. (4) is a first-order linear recursion, y(i) = tau·y(i−1) + u(i) with
u(i) = tau·omega(i)·dt(i) + (1 − tau)·phi_acc(i), run by ``scipy.signal.lfilter``
(one vectorised pass over the recording). Streaming form: the same u and the same
recursion in floats, one sample at a time.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

from hil.estimation.accel import UnwrapState, unwrap_turns, wrap_deg


def eq4_input(tau, omega_dps, dt_s, phi_acc_deg):
    """u(i) of eq. (4) expanded: tau·omega·dt + (1 − tau)·phi_acc (floats or arrays)."""
    return tau * omega_dps * dt_s + (1.0 - tau) * phi_acc_deg


def complementary_batch(phi_acc_deg, omega_dps, dt_s, tau: float):
    """Filtered angle (N,) in degrees from accelerometer angles, body rates and dt (N,).

    ``dt_s[0]`` is unused (the filter starts at phi_acc(0)).
    """
    acc = np.asarray(phi_acc_deg, dtype=float)
    if acc.shape[0] == 0:
        return acc.copy()
    cont = acc + 360.0 * unwrap_turns(acc)
    u = eq4_input(tau, np.asarray(omega_dps, dtype=float)[1:], np.asarray(dt_s, dtype=float)[1:], cont[1:])
    out = np.empty_like(cont)
    out[0] = cont[0]
    if len(u):
        out[1:], _ = lfilter([1.0], [1.0, -tau], u, zi=[tau * cont[0]])
    return wrap_deg(out)


class ComplementaryFilter:
    """Streaming eq. (4) for one body; ``update`` returns the filtered angle (deg)."""

    __slots__ = ("tau", "state", "_unwrap")

    def __init__(self, tau: float):
        self.tau = float(tau)
        self.state = None
        self._unwrap = UnwrapState()

    def update(self, phi_acc_deg: float, omega_dps: float, dt_s: float) -> float:
        cont = self._unwrap.update(phi_acc_deg)
        if self.state is None:
            self.state = cont
        else:
            self.state = self.tau * self.state + eq4_input(self.tau, omega_dps, dt_s, cont)
        return (self.state + 180.0) % 360.0 - 180.0
