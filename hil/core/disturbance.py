"""The moving base of a gimbal on a UAV (issue 13, item 3): the mount's world attitude and
position over time, with exact first and second time derivatives, so the IMU model gets a
gyro and a specific force consistent with it. Pure: no clocks, no I/O; every random draw from
the generator given to `realise`.

The motion is the sum of three parts, each per axis (roll, pitch, yaw in rad as world ZYX angles
of the mount, R = Rz(yaw)·Ry(pitch)·Rx(roll), the spatial pose convention of
hil.core.kinematics.interface; heave in mm along world z):

- harmonics of the propeller: the blade-pass frequency f1 = blades · rpm / 60 and its orders
  k·f1, each order with its amplitude and phase per axis, A·sin(2π·k·f1·t + φ);
- broadband noise: a sum of `BROADBAND_LINES` sines per axis (roll, pitch) at frequencies drawn
  uniformly in the band [f_lo, f_hi] with random phases, each of amplitude rms·√(2/M), so the
  sum has the given rms and, being band-limited, exact derivatives;
- slow manoeuvres: roll A·sin(2π·f_m·t + φ_r) and pitch A·sin(2π·0.77·f_m·t + φ_p) (two
  incommensurate frequencies, so the attitude wanders instead of tracing one ellipse; phases
  drawn).

Defaults are the shipped tripod gimbal's (rigs/tripod_gimbal.toml, `[disturbance.uav]`): a
two-blade rotor at 360 rpm (f1 = 12 Hz), orders 1-3 with roll and pitch amplitudes 0.5, 0.2,
0.08 deg, broadband 0.05 deg rms in 2-40 Hz, manoeuvres 2 deg at 0.1 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from hil.core.kinematics.interface import pose_frame_motion

DISTURBANCES = ("none", "uav")
BROADBAND_LINES = 48  # sines per axis: a flat-looking band at a few µs per sample
PITCH_MANOEUVRE_RATIO = 0.77  # pitch's manoeuvre frequency over roll's (incommensurate)


class DisturbanceError(ValueError):
    """Parameters of a disturbance that are not physical (the rig loader and the CLI name them)."""

    def __init__(self, key: str, problem: str):
        super().__init__(f"{key}: {problem}")
        self.key = key
        self.problem = problem


@dataclass(frozen=True)
class UavParams:
    """A UAV mount's vibration and manoeuvres (units in the names; amplitudes per order)."""

    rpm: float = 360.0
    blades: int = 2
    orders: tuple[int, ...] = (1, 2, 3)
    roll_deg: tuple[float, ...] = (0.5, 0.2, 0.08)
    pitch_deg: tuple[float, ...] = (0.5, 0.2, 0.08)
    yaw_deg: tuple[float, ...] = (0.0, 0.0, 0.0)
    heave_mm: tuple[float, ...] = (0.0, 0.0, 0.0)
    roll_phase_deg: tuple[float, ...] = (0.0, 40.0, 80.0)
    pitch_phase_deg: tuple[float, ...] = (90.0, 150.0, 210.0)
    yaw_phase_deg: tuple[float, ...] = (0.0, 0.0, 0.0)
    heave_phase_deg: tuple[float, ...] = (0.0, 0.0, 0.0)
    broadband_rms_deg: float = 0.05
    broadband_band_hz: tuple[float, float] = (2.0, 40.0)
    manoeuvre_deg: float = 2.0
    manoeuvre_hz: float = 0.1

    @property
    def f1_hz(self) -> float:
        """The blade-pass frequency: blades · rpm / 60."""
        return self.blades * self.rpm / 60.0

    @property
    def frequencies_hz(self) -> tuple[float, ...]:
        return tuple(k * self.f1_hz for k in self.orders)

    def checked(self) -> "UavParams":
        """Self, or DisturbanceError naming the first unphysical parameter."""
        def finite(key, values, lo=None, what=""):
            for v in np.atleast_1d(np.asarray(values, dtype=float)):
                if not math.isfinite(v):
                    raise DisturbanceError(key, f"{v} is not a finite number{what}")
                if lo is not None and v < lo:
                    raise DisturbanceError(key, f"{v:g} is negative{what}")

        finite("rpm", self.rpm, 0.0, " (rev/min)")
        if not 0.0 < self.rpm <= 100000.0:
            raise DisturbanceError("rpm", f"{self.rpm:g} rev/min not in (0, 100000]")
        if isinstance(self.blades, bool) or not isinstance(self.blades, int) or not 1 <= self.blades <= 12:
            raise DisturbanceError("blades", f"{self.blades!r} is not a blade count in 1..12")
        n = len(self.orders)
        if not n or any(isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= 50 for k in self.orders) \
                or len(set(self.orders)) != n:
            raise DisturbanceError("orders", f"{list(self.orders)}: need distinct integer orders in 1..50")
        for key in ("roll_deg", "pitch_deg", "yaw_deg", "heave_mm", "roll_phase_deg", "pitch_phase_deg",
                    "yaw_phase_deg", "heave_phase_deg"):
            values = getattr(self, key)
            if len(values) != n:
                raise DisturbanceError(key, f"need one value per order ({n}: orders {list(self.orders)}), "
                                       f"got {len(values)}")
            finite(key, values, 0.0 if not key.endswith("phase_deg") else None,
                   " (deg)" if key.endswith("deg") else " (mm)")
        for key in ("roll_deg", "pitch_deg", "yaw_deg"):
            if any(v > 30.0 for v in getattr(self, key)):
                raise DisturbanceError(key, f"{max(getattr(self, key)):g} deg exceeds 30 deg: not a vibration")
        finite("broadband_rms_deg", self.broadband_rms_deg, 0.0, " (deg)")
        lo, hi = self.broadband_band_hz
        finite("broadband_band_hz", (lo, hi), 0.0, " (Hz)")
        if not lo < hi:
            raise DisturbanceError("broadband_band_hz", f"[{lo:g}, {hi:g}] Hz: the band's low edge must be "
                                   "below its high edge")
        finite("manoeuvre_deg", self.manoeuvre_deg, 0.0, " (deg)")
        if self.manoeuvre_deg > 45.0:
            raise DisturbanceError("manoeuvre_deg", f"{self.manoeuvre_deg:g} deg exceeds 45 deg")
        finite("manoeuvre_hz", self.manoeuvre_hz, 0.0, " (Hz)")
        return self


@dataclass(frozen=True)
class BaseMotion:
    """The mount's motion at N instants. World frame: the base frame at rest (z up for the
    shipped rigs: the rig's `gravity_base` is the world's gravity).

    `rpy` (N, 3) rad world ZYX angles, `position_mm` (N, 3) world; `rotation` (N, 3, 3) R_WB;
    in the base's own frame: `omega` (N, 3) rad/s and `alpha` (N, 3) rad/s² its angular
    velocity and acceleration, `accel_mm_s2` (N, 3) its origin's acceleration."""

    t_s: np.ndarray
    rpy: np.ndarray
    position_mm: np.ndarray
    rotation: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    accel_mm_s2: np.ndarray


@dataclass(frozen=True)
class UavDisturbance:
    """A realised disturbance: the parameters and the random draws (broadband lines, manoeuvre
    phases), evaluated at any times by `at` (a pure function of t)."""

    params: UavParams
    # (axis 0..3 = roll, pitch, yaw, heave; line): amplitude (rad or mm), angular frequency
    # (rad/s) and phase (rad) of every sine
    amplitude: np.ndarray = field(repr=False)
    omega_rad_s: np.ndarray = field(repr=False)
    phase_rad: np.ndarray = field(repr=False)

    def angles(self, t_s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(roll, pitch, yaw, heave) (N, 4) and their first and second derivatives: rad (mm)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        arg = t[:, None, None] * self.omega_rad_s + self.phase_rad  # (N, 4, M)
        s, c = np.sin(arg), np.cos(arg)
        a, w = self.amplitude, self.omega_rad_s
        return (np.sum(a * s, axis=-1), np.sum(a * w * c, axis=-1), -np.sum(a * w * w * s, axis=-1))

    def at(self, t_s) -> BaseMotion:
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        q, qd, qdd = self.angles(t)
        zero = np.zeros((len(t), 2))
        # the mount as a spatial pose (x, y, z, roll, pitch, yaw): its frame's motion by the
        # pose convention, then its rates in its own frame
        pose = np.column_stack([zero, q[:, 3], q[:, :3]])
        pose_dot = np.column_stack([zero, qd[:, 3], qd[:, :3]])
        pose_ddot = np.column_stack([zero, qdd[:, 3], qdd[:, :3]])
        rot, omega, alpha, position, _, accel = pose_frame_motion(False, pose, pose_dot, pose_ddot)
        own = lambda v: np.einsum("nji,nj->ni", rot, v)  # noqa: E731  Rᵀ·v
        return BaseMotion(t, q[:, :3], position, rot, own(omega), own(alpha), own(accel))


def realise(params: UavParams, rng: np.random.Generator) -> UavDisturbance:
    """Draw the broadband lines and the manoeuvre phases; the harmonics are as given."""
    p = params.checked()
    lines = [[], [], [], []]  # per axis: (amplitude, angular frequency, phase)
    for k, order in enumerate(p.orders):
        w = 2.0 * math.pi * order * p.f1_hz
        for axis, (amps, phases, scale) in enumerate(((p.roll_deg, p.roll_phase_deg, math.pi / 180),
                                                       (p.pitch_deg, p.pitch_phase_deg, math.pi / 180),
                                                       (p.yaw_deg, p.yaw_phase_deg, math.pi / 180),
                                                       (p.heave_mm, p.heave_phase_deg, 1.0))):
            lines[axis].append((amps[k] * scale, w, math.radians(phases[k])))
    lo, hi = p.broadband_band_hz
    each = math.radians(p.broadband_rms_deg) * math.sqrt(2.0 / BROADBAND_LINES)
    for axis in (0, 1):
        freqs = rng.uniform(lo, hi, BROADBAND_LINES)
        phases = rng.uniform(0.0, 2.0 * math.pi, BROADBAND_LINES)
        lines[axis] += [(each, 2.0 * math.pi * f, ph) for f, ph in zip(freqs, phases)]
    man = rng.uniform(0.0, 2.0 * math.pi, 2)
    for axis, ratio in ((0, 1.0), (1, PITCH_MANOEUVRE_RATIO)):
        lines[axis].append((math.radians(p.manoeuvre_deg), 2.0 * math.pi * p.manoeuvre_hz * ratio, float(man[axis])))
    width = max(len(v) for v in lines)
    table = np.zeros((3, 4, width))  # unused slots: zero amplitude
    for axis, entries in enumerate(lines):
        for j, entry in enumerate(entries):
            table[:, axis, j] = entry
    return UavDisturbance(p, table[0], table[1], table[2])


# --- the rig file's [disturbance.uav] table ------------------------------------------------

_LIST_KEYS = ("roll_deg", "pitch_deg", "yaw_deg", "heave_mm", "roll_phase_deg", "pitch_phase_deg",
              "yaw_phase_deg", "heave_phase_deg")


def uav_from_table(reader) -> UavParams:
    """`[disturbance.uav]` through the rig loader's TableReader (which names file and key in its
    errors). Missing keys take `UavParams`' defaults; a missing yaw, heave or phase list is zeros
    of the orders' length."""
    d = UavParams()
    rpm = reader.number("rpm", lo=0.0, hi=100000.0, lo_open=True, default=d.rpm)
    blades = reader.integer("blades", lo=1, hi=12, default=d.blades)
    orders = d.orders
    if reader.has("orders"):
        raw = reader._get("orders", None, True)
        if not isinstance(raw, list) or not raw or not all(isinstance(v, int) and not isinstance(v, bool) for v in raw):
            reader.fail("orders", f"expected a list of integer orders of f1, e.g. [1, 2, 3], got {raw!r}")
        orders = tuple(raw)
    n = len(orders)
    values = {}
    for key in _LIST_KEYS:
        if reader.has(key):
            values[key] = tuple(float(v) for v in reader.matrix(key, (n,)))
        elif n == len(d.orders) and key in ("roll_deg", "pitch_deg", "roll_phase_deg", "pitch_phase_deg"):
            values[key] = getattr(d, key)
        else:
            values[key] = (0.0,) * n
    band = reader.range("broadband_band_hz", lo=0.0, hi=10000.0) if reader.has("broadband_band_hz") \
        else d.broadband_band_hz
    params = UavParams(
        rpm=rpm, blades=blades, orders=orders, **values,
        broadband_rms_deg=reader.number("broadband_rms_deg", lo=0.0, hi=30.0, default=d.broadband_rms_deg),
        broadband_band_hz=tuple(band),
        manoeuvre_deg=reader.number("manoeuvre_deg", lo=0.0, hi=45.0, default=d.manoeuvre_deg),
        manoeuvre_hz=reader.number("manoeuvre_hz", lo=0.0, hi=100.0, default=d.manoeuvre_hz),
    )
    try:
        params.checked()
    except DisturbanceError as exc:
        reader.fail(exc.key, exc.problem)
    reader.finish()
    return params


def with_rpm(params: UavParams, rpm: float) -> UavParams:
    """The same disturbance at another engine speed (a session option over the rig's)."""
    return replace(params, rpm=float(rpm)).checked()
