"""The device's length loop as the stabiliser sees it, and the setpoint limits.

The on-device controller (hil/devices/emulator/plant.py's actuator model, the firmware's) is a
proportional law into a first-order motor: v_cmd = vmax · clip(e / e_full, ±1), e = target − x,
τ·v̇ = v_cmd − v, ẋ = v, with a deadband and an integer drive. Below saturation it is linear
with K = vmax / e_full (1/s). The drive is recomputed once per controller update h and the
motor's lag solved exactly over it (a = e^(−h/τ), b = τ·(1 − a)), so the loop is the discrete
system on the state (x, v), with the target T held over each update:

    x' = (1 − K·(h − b))·x + b·v + K·(h − b)·T
    v' = −K·(1 − a)·x + a·v + K·(1 − a)·T

`response` is its transfer X/T at z = e^{jωh} (for K·h ≪ 1 it tends to the continuous
K / (τ·s² + s + K); at the stabiliser's gains it does not, K·h is near 1). The stabiliser
divides each harmonic of its length command by it, so the length it gets is the one it wanted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LengthLoop:
    """One actuator's loop: `gain_per_s` K = max_speed / full-speed error, `motor_tau_s`,
    `update_s` the controller's update period, `max_speed_mm_s` and the stroke."""

    gain_per_s: float
    motor_tau_s: float
    update_s: float
    max_speed_mm_s: float
    min_mm: float
    max_mm: float

    def response(self, freq_hz) -> np.ndarray:
        """Complex X/T of the discrete loop at the frequencies (Hz)."""
        h, tau, K = self.update_s, self.motor_tau_s, self.gain_per_s
        a = np.exp(-h / tau)
        b = tau * (1.0 - a)
        A = np.array([[1.0 - K * (h - b), b], [-K * (1.0 - a), a]])
        B = np.array([K * (h - b), K * (1.0 - a)])
        z = np.exp(2j * np.pi * np.asarray(freq_hz, dtype=float) * h)
        out = np.empty(z.shape, dtype=complex)
        for i, zi in np.ndenumerate(z):
            out[i] = np.linalg.solve(zi * np.eye(2) - A, B)[0]
        return out


def limit_setpoint(targets_mm, previous_mm, dt_s: float, loops) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Targets (n_act,) clipped to each actuator's stroke and to its speed from the previous
    targets over dt_s. Returns (targets, stroke-clipped (n_act,) bool, speed-clipped bool): the
    clipping is saturation, and the caller counts it."""
    t = np.asarray(targets_mm, dtype=float).copy()
    lo = np.array([lp.min_mm for lp in loops])
    hi = np.array([lp.max_mm for lp in loops])
    stroke = (t < lo) | (t > hi)
    t = np.clip(t, lo, hi)
    speed = np.zeros(t.shape, dtype=bool)
    if previous_mm is not None and dt_s > 0:
        step = np.array([lp.max_speed_mm_s for lp in loops]) * dt_s
        prev = np.asarray(previous_mm, dtype=float)
        speed = np.abs(t - prev) > step
        t = np.clip(t, prev - step, prev + step)
    return t, stroke, speed
