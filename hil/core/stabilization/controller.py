"""The harmonic stabiliser: keep the camera platform level on a vibrating base.

Per base-IMU sample (`observe_base`):
1. the base's world roll and pitch by a complementary filter (`attitude.ComplementaryAttitude`);
2. the Euler rates of that attitude fitted by recursive least squares on sin/cos of the known
   orders k·f1 (`harmonics.RecursiveHarmonicFit`, one covariance for both axes): the rate
   phasors, divided by j·ω_k, are the harmonic attitude's phasors B_k;
3. the slow part (manoeuvres) = the filter's attitude minus the harmonics now, low-passed.

Per setpoint (`targets`), for the device time `t_apply_s` at which it will act:
- the slow part through the kind's inverse kinematics of `attitude.levelling_pose`;
- each harmonic as a length phasor: the levelling pose's change −B_k (roll, pitch) advanced by
  the gyro's own delay, mapped by the Jacobian at home (small: 0.5° is 0.05 mm of slide), divided
  by each actuator's loop response at k·f1 (`length_loop.LengthLoop.response`) and evaluated at
  t_apply_s: prediction and inversion of the known lag in one complex product;
- clipped to stroke and speed (`length_loop.limit_setpoint`), the clipping counted.

Optional trim from the platform's own IMU (`observe_platform`): the platform's residual
harmonic phasors R_k over the base's B_k give the loop's remaining complex error, integrated
into a per-axis, per-order correction (1 + c_k): c_k += μ·R_k/B_k, which converges while the
model's phase error is under 90° and absorbs what the model leaves out (the true geometry's
joint errors, the mean transport delay, the MPU-9250's filters: the ratio of two phasors seen
through the same sensor filter does not depend on it).

Pure: no clock, no I/O; times are the device's, in seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hil.core.stabilization.attitude import ComplementaryAttitude, levelling_pose
from hil.core.stabilization.harmonics import RecursiveHarmonicFit
from hil.core.stabilization.length_loop import limit_setpoint

ROLL, PITCH = 3, 4  # the spatial pose's angle columns
SLOW_REFRESH_RAD = math.radians(0.1)
TRIM_GAIN_RANGE = (0.5, 2.0)
TRIM_PHASE_LIMIT_RAD = math.radians(60.0)


@dataclass(frozen=True)
class StabilizerConfig:
    """`f1_hz` the fundamental (blade passing), `orders` the harmonics estimated; `attitude_tau_s`
    the complementary filter's time constant; `forgetting` the base fit's λ (memory ≈ 1/(1−λ)
    samples); `warmup_samples` before the harmonic command starts; `slow_cutoff_hz` of the slow
    part's low-pass; `sensor_delay_s` the gyro's known delay (its DLPF); `trim_gain` μ per
    platform sample (0: no trim), `trim_forgetting` the platform fit's λ, `trim_start_samples` platform samples before the
    trim starts."""

    f1_hz: float
    orders: tuple[int, ...] = (1, 2, 3)
    attitude_tau_s: float = 1.0
    forgetting: float = 0.995
    warmup_samples: int = 100
    slow_cutoff_hz: float = 2.0
    sensor_delay_s: float = 0.0
    trim_gain: float = 0.0
    trim_forgetting: float = 0.99
    trim_start_samples: int = 600

    @property
    def freqs_hz(self) -> np.ndarray:
        return self.f1_hz * np.asarray(self.orders, dtype=float)


class HarmonicStabilizer:
    """`mechanism` (the rig's kind, spatial pose), `home_pose` (n_pose,) mm + rad relative to the
    base, `loops` one `LengthLoop` per actuator, `config` a StabilizerConfig. `harmonic=False`
    levels only the slow part (the feedforward of the harmonics off)."""

    def __init__(self, mechanism, home_pose, loops, config: StabilizerConfig, harmonic: bool = True):
        self.mechanism = mechanism
        self.home = np.asarray(home_pose, dtype=float)
        self.loops = tuple(loops)
        self.config = config
        self.harmonic = harmonic
        f = config.freqs_hz
        self._w = 2.0 * np.pi * f
        self.base_att = ComplementaryAttitude(config.attitude_tau_s)
        self.base_fit = RecursiveHarmonicFit(f, 2, config.forgetting)
        self.platform_fit = RecursiveHarmonicFit(f, 2, config.trim_forgetting)
        self.trim = np.zeros((2, f.size), dtype=complex)
        self.trim_resets = 0
        jac = mechanism.jacobian(self.home)
        # d(lengths)/d(roll, pitch) at home, and each actuator's loop response per order
        self._j_angles = jac[:, [ROLL, PITCH]]
        self._inv_loop = 1.0 / np.array([lp.response(f) for lp in self.loops])  # (n_act, K)
        self.slow = np.zeros(2)
        self._slow_solved: np.ndarray | None = None
        self._slow_lengths: np.ndarray | None = None
        self._slow_t: float | None = None
        self._previous: np.ndarray | None = None
        self._previous_t: float | None = None
        self.stroke_clips = 0
        self.speed_clips = 0
        self.setpoints = 0
        self.unreachable = 0

    # --- estimation ------------------------------------------------------------------

    @property
    def base_phasors(self) -> np.ndarray:
        """(2, K) the base's harmonic roll and pitch phasors (rad), as the gyro sees them."""
        return self.base_fit.phasors / (1j * self._w)

    @property
    def platform_phasors(self) -> np.ndarray:
        return self.platform_fit.phasors / (1j * self._w)

    @property
    def active(self) -> bool:
        return self.harmonic and self.base_fit.samples >= self.config.warmup_samples

    def observe_base(self, t_s: float, w_body, f_body) -> None:
        roll, pitch = self.base_att.update(t_s, w_body, f_body)
        self.base_fit.update(t_s, self.base_att.rates)
        harmonic_now = np.real(self.base_phasors * np.exp(1j * self._w * t_s)).sum(axis=1)
        raw = np.array([roll, pitch]) - (harmonic_now if self.base_fit.samples >= self.config.warmup_samples else 0.0)
        if self._slow_t is None:
            self.slow = raw
        else:
            dt = max(0.0, t_s - self._slow_t)
            a = 1.0 - math.exp(-2.0 * math.pi * self.config.slow_cutoff_hz * dt)
            self.slow = self.slow + a * (raw - self.slow)
        self._slow_t = t_s

    def observe_platform(self, t_s: float, w_body, f_body) -> None:
        """The platform IMU's sample: its residual harmonics, and the trim step. The platform is
        held within a fraction of a degree of level, where its world roll and pitch rates are
        its body rates to second order; its accelerometer's tilt is not used (a camera above the
        mount feels the lever arm's transport acceleration, metres per second squared, and a
        filter pulled by it mixes the axes through the Euler kinematics)."""
        self.platform_fit.update(t_s, (float(w_body[0]), float(w_body[1])))
        if not (self.active and self.config.trim_gain > 0):
            return
        # the trim starts once the feedforward's own transient (the slow part catching up with
        # the manoeuvre, the lines' first estimates) has left the platform's fit
        if self.platform_fit.samples < self.config.trim_start_samples:
            return
        b = self.base_phasors
        ok = np.abs(b) > 1e-6  # 0.2 mdeg: a line too weak to divide by
        ratio = np.where(ok, self.platform_phasors / np.where(ok, b, 1.0), 0.0)
        # a residual larger than the open loop's line is not a model error the trim can fix
        # (the loop is off its model: late setpoints, clipping, or the trim itself gone
        # wrong): that line's trim goes back to the model's (0) rather than integrating it
        worse = np.abs(ratio) >= 1.0
        self.trim = np.where(worse, 0.0, self.trim)
        self.trim_resets += int(worse.sum())
        ratio = np.where(worse, 0.0, ratio)
        gain = 1.0 + self.trim + self.config.trim_gain * ratio
        # the correction stays within what the model can be wrong by: gain x0.5..x2, +-60 deg
        mag = np.clip(np.abs(gain), TRIM_GAIN_RANGE[0], TRIM_GAIN_RANGE[1])
        phase = np.clip(np.angle(gain), -TRIM_PHASE_LIMIT_RAD, TRIM_PHASE_LIMIT_RAD)
        self.trim = mag * np.exp(1j * phase) - 1.0

    # --- command ---------------------------------------------------------------------

    def harmonic_lengths(self, t_apply_s: float) -> np.ndarray:
        """(n_act,) the harmonic part of the length command for device time t_apply_s."""
        if not self.active:
            return np.zeros(len(self.loops))
        # the levelling pose's change is minus the base's attitude; the gyro saw it late by
        # sensor_delay_s, so its phasor is advanced by that
        pose_ph = -(1.0 + self.trim) * self.base_phasors * np.exp(1j * self._w * self.config.sensor_delay_s)
        length_ph = (self._j_angles @ pose_ph) * self._inv_loop  # (n_act, K)
        return np.real(length_ph * np.exp(1j * self._w * t_apply_s)).sum(axis=1)

    def slow_lengths(self) -> np.ndarray:
        """(n_act,) the lengths of the levelling pose of the slow part. The kind's inverse
        kinematics is solved again only when the slow part has moved SLOW_REFRESH_RAD from the
        last solve (an iterative loop solve costs more than the rest of a sample); in between,
        the last solve plus the Jacobian's first-order term (the levelling pose's roll and pitch
        are minus the slow part's, to first order; the error is second order in under 0.1°: below 0.1 µm)."""
        slow = self.slow
        if self._slow_solved is None or np.max(np.abs(slow - self._slow_solved)) > SLOW_REFRESH_RAD:
            inv = self.mechanism.inverse(levelling_pose(self.home, float(slow[0]), float(slow[1])))
            if not bool(np.all(inv.reachable)):
                self.unreachable += 1
                inv = self.mechanism.inverse(self.home)
            self._slow_solved = slow.copy()
            self._slow_lengths = np.asarray(inv.actuators, dtype=float)
        return self._slow_lengths - self._j_angles @ (slow - self._slow_solved)

    def targets(self, t_apply_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(targets mm (n_act,), stroke-clipped, speed-clipped) for device time t_apply_s."""
        lengths = self.slow_lengths() + self.harmonic_lengths(t_apply_s)
        dt = 0.0 if self._previous_t is None else t_apply_s - self._previous_t
        # a setpoint for the instant of the previous one (the host answered late, and the one
        # before it early; equal within the samples' jitter) replaces it: no time to move
        # between them, so no speed to check
        previous = self._previous if dt > 0.5 * self.loops[0].update_s else None
        out, stroke, speed = limit_setpoint(lengths, previous, dt, self.loops)
        self._previous, self._previous_t = out, t_apply_s
        self.stroke_clips += int(stroke.any())
        self.speed_clips += int(speed.any())
        self.setpoints += 1
        return out, stroke, speed

    def hold(self) -> np.ndarray:
        """The home pose's lengths (the open-loop baseline's setpoint)."""
        return np.asarray(self.mechanism.inverse(self.home).actuators, dtype=float)
