"""`hil run --stabilize harmonic|feedforward|none`: the setpoint source that keeps the camera
platform level on a vibrating base, with the interface of `hil.host.setpoints.SetpointSchedule`
(`restart`, `setpoint_due`, `status_due`) plus `observe`, which the session calls with every
decoded sample before asking for a setpoint.

A setpoint is sent at every sample (the device's length controller updates once a sample, so
the harmonics are commanded at that rate). It is computed for the device time at which it will
act (`ApplyClock`): the emulator and the firmware apply a SET_TARGETS at their next loop
iteration, i.e. from the latest sample instant when it arrives. The host maps its own clock to
the device's from the samples' arrival times (`stamped`, the default), so a setpoint that leaves
a period after its sample is predicted for the instant a period later; `sample` predicts for the
answered sample's instant. At real time the stamped clock put a third of the setpoints a period
after the answered sample and kept every seed above the issue's figure, where the sample clock
lost one (BENCHMARKS.md, "Issue 13: stabilisation in the loop").

Modes: `none` holds the platform at home (the open-loop baseline); `feedforward` levels the
platform from the base IMU alone (`hil.core.stabilization`); `harmonic` adds the trim from the
platform's IMU. The controller's state goes to the recording as /stabilizer.
"""

from __future__ import annotations

import math
import time

import numpy as np

from hil.core.kinematics.interface import pose_from_edge, pose_names
from hil.core.stabilization import HarmonicStabilizer, LengthLoop, StabilizerConfig
from hil.errors import HilError
from hil.host.setpoints import STATUS_PERIOD_US

STABILIZE_MODES = ("none", "feedforward", "harmonic")
TOPIC = "/stabilizer"
BASE_BODY = "base"
TRIM_GAIN = 0.002  # per platform sample: a time constant of ~2.5 s at 200 Hz


class StabilizeError(HilError):
    """A stabilised session that cannot run on this rig or with these options."""


def _imu_index(rig, body: str) -> int | None:
    for i, imu in enumerate(rig.imus):
        if imu.body == body:
            return i
    return None


def check_stabilizable(rig, rig_option: str, mode: str, disturbance: str | None) -> None:
    """Refuse, in one line, a --stabilize that cannot work: before anything is opened."""
    names = [c.name for c in rig.mechanism.pose_coordinates]
    if names[3:5] != ["roll", "pitch"]:
        raise StabilizeError(f"--stabilize {mode}: rig {rig_option!r} is not a spatial mechanism "
                             f"(its pose is {' '.join(names)}); levelling needs roll and pitch")
    if mode != "none" and disturbance in (None, "none"):
        raise StabilizeError(f"--stabilize {mode} needs --disturbance uav: without a moving base there is "
                             "nothing to stabilise")
    if rig.uav is None:
        raise StabilizeError(f"--stabilize {mode}: rig {rig_option!r} has no [disturbance.uav] table "
                             "(the rotor whose harmonics the controller estimates)")
    if mode != "none" and _imu_index(rig, BASE_BODY) is None:
        raise StabilizeError(f"--stabilize {mode}: rig {rig_option!r} has no [[imus]] entry with body = "
                             f"\"{BASE_BODY}\" (the base IMU the controller reads)")
    length_loops(rig, rig_option, 1.0)


def length_loops(rig, rig_option: str, period_s: float) -> list[LengthLoop]:
    """The device's length loop per actuator, from the rig's [[actuators]] servo keys
    (`motor_tau_s`, `full_speed_error_mm`): the response the stabiliser inverts."""
    loops = []
    for a in rig.actuators:
        if a.motor_tau_s is None or a.full_speed_error_mm is None:
            raise StabilizeError(f"--stabilize: rig {rig_option!r} actuator {a.name!r} gives no motor_tau_s and "
                                 "full_speed_error_mm (the length servo the stabiliser inverts; rigs/README.md)")
        loops.append(LengthLoop(a.max_speed_mm_s / a.full_speed_error_mm, a.motor_tau_s, period_s,
                                a.max_speed_mm_s, a.min_length_mm, a.max_length_mm))
    return loops


def session_setpoints(rig, rig_option: str, mode: str, rate_hz: float, uav=None,
                      speed: float = 1.0, stamped: bool = True) -> StabilizerSchedule:
    """The setpoint source of `hil run --stabilize MODE` (checked by `check_stabilizable`): the
    harmonics of `uav` (hil.core.disturbance.UavParams; default the rig's [disturbance.uav]),
    the platform's home at the workspace centre; `speed` the device's pace (device seconds per
    host second: the emulator's --speed)."""
    uav = uav if uav is not None else rig.uav
    if uav is None:
        raise StabilizeError(f"--stabilize {mode}: rig {rig_option!r} has no [disturbance.uav] table "
                             "(the rotor whose harmonics the controller estimates)")
    period_s = 1.0 / rate_hz
    ws = rig.require("workspace", for_command="--stabilize (the platform's home is the workspace centre)")
    mech = rig.mechanism
    home = pose_from_edge(mech, [0.5 * (ws[k][0] + ws[k][1]) for k in pose_names(mech)])
    loops = length_loops(rig, rig_option, period_s)
    return StabilizerSchedule(rig, mode, home, loops, uav.f1_hz, uav.orders, period_s, stamped=stamped, speed=speed)


class ApplyClock:
    """Device time at which a setpoint sent now will act. `fixed_lead_s` is added to the
    sample's time when `stamped` is off. With it on: the device has gone on since the sample's
    stamp by the host's own delay since the sample arrived, plus how late the sample arrived
    against the earliest arrival seen (host clock scaled by `speed`, device seconds per host
    second, for an emulator paced slower or faster than real time), that lateness capped at
    one period: a device that keeps up sends every sample within its next loop iteration, so a
    later arrival means a device (or link) behind its own clock, not one ahead. The setpoint
    acts at the latest sample instant (on the grid of `period_s`) the device has reached."""

    def __init__(self, period_s: float, stamped: bool = True, fixed_lead_s: float = 0.0, speed: float = 1.0):
        self.period_s = period_s
        self.stamped = stamped
        self.fixed_lead_s = fixed_lead_s
        self.speed = speed
        self._offset_s = math.inf
        self._arrival_s = math.nan  # the latest sample's arrival, host clock
        self._lateness_s = 0.0

    def arrived(self, t_dev_s: float, t_host_s: float) -> None:
        offset = t_host_s * self.speed - t_dev_s
        self._offset_s = min(self._offset_s, offset)
        self._arrival_s = t_host_s
        self._lateness_s = min(offset - self._offset_s, self.period_s)

    def apply_time(self, t_dev_s: float, t_host_now_s: float) -> float:
        if not self.stamped or not math.isfinite(self._arrival_s):
            return t_dev_s + self.fixed_lead_s
        behind = max(0.0, (t_host_now_s - self._arrival_s) * self.speed) + self._lateness_s
        return t_dev_s + math.floor(behind / self.period_s + 1e-6) * self.period_s + self.fixed_lead_s


class StabilizerSchedule:
    """Setpoints from the stabiliser every sample, GET_STATUS every STATUS_PERIOD_US."""

    topic = TOPIC

    def __init__(self, rig, mode: str, home_pose, loops, f1_hz: float, orders, period_s: float,
                 stamped: bool = True, sensor_delay_s: float = 0.0, speed: float = 1.0):
        if mode not in STABILIZE_MODES:
            raise StabilizeError(f"--stabilize: unknown mode {mode!r} (choose from {', '.join(STABILIZE_MODES)})")
        self.mode = mode
        self.rig = rig
        config = StabilizerConfig(f1_hz=f1_hz, orders=tuple(orders), sensor_delay_s=sensor_delay_s,
                                  trim_gain=TRIM_GAIN if mode == "harmonic" else 0.0)
        self.controller = HarmonicStabilizer(rig.mechanism, home_pose, loops, config, harmonic=mode != "none")
        self.clock = ApplyClock(period_s, stamped=stamped, speed=speed)
        self._base = _imu_index(rig, BASE_BODY)
        self._platform = next((i for i, imu in enumerate(rig.imus) if imu.body == "platform"), None)
        self._next_status_us = 0
        self._t_us: int | None = None
        self._t_host_s = 0.0
        self.last_apply_us: int | None = None

    def describe(self) -> dict:
        """The session metadata's record of the controller (what produced the setpoints)."""
        c = self.controller.config
        return {"stabilize": self.mode, "f1_hz": c.f1_hz, "orders": list(c.orders), "stamped": self.clock.stamped,
                "trim_gain": c.trim_gain, "trim_start_samples": c.trim_start_samples, "forgetting": c.forgetting, "attitude_tau_s": c.attitude_tau_s,
                "sensor_delay_s": c.sensor_delay_s, "setpoint_every": "sample", "speed": self.clock.speed}

    def restart(self, t_us: int, t0_us: int) -> None:
        self._next_status_us = t_us + STATUS_PERIOD_US

    def _imu_si(self, imu_raw, state: int, k: int):
        """(gyro rad/s, specific force m/s²) in the body frame of IMU k, None if not valid."""
        if not state & (1 << k):
            return None
        imu = self.rig.imus[k]
        raw = imu_raw[6 * k: 6 * k + 6]
        f = imu.R_body_sensor @ (np.asarray(raw[:3], dtype=float) * imu.accel_lsb_mps2)
        w = imu.R_body_sensor @ (np.radians(np.asarray(raw[3:], dtype=float) * imu.gyro_lsb_dps))
        return w, f

    def observe(self, t_us: int, imu_raw, state: int, t_host_ns: int) -> None:
        """A decoded sample: its device time (unwrapped µs), the raw IMU registers (6 per IMU),
        the state bits and the host's arrival time (ns, wall clock: ReceivedFrame.t_host_ns)."""
        t_s = t_us * 1e-6
        self._t_us = t_us
        self._t_host_s = t_host_ns * 1e-9
        self.clock.arrived(t_s, self._t_host_s)
        if self._base is not None:
            got = self._imu_si(imu_raw, state, self._base)
            if got is not None:
                self.controller.observe_base(t_s, *got)
        if self._platform is not None and self.mode == "harmonic":
            got = self._imu_si(imu_raw, state, self._platform)
            if got is not None:
                self.controller.observe_platform(t_s, *got)

    def setpoint_due(self, t_us: int) -> np.ndarray | None:
        if self.mode == "none":
            self.last_apply_us = t_us
            return self.controller.hold()
        t_apply = self.clock.apply_time(t_us * 1e-6, time.time_ns() * 1e-9)
        self.last_apply_us = int(round(t_apply * 1e6))
        return self.controller.targets(t_apply)[0]

    def status_due(self, t_us: int) -> bool:
        if t_us < self._next_status_us:
            return False
        self._next_status_us += STATUS_PERIOD_US
        return True

    def state(self, t_us: int) -> dict:
        """The /stabilizer message after the setpoint of the sample at t_us."""
        c = self.controller
        def deg(ph):
            return np.round(np.degrees(np.abs(ph)), 5).tolist()
        return {
            "t_us": int(t_us), "apply_us": int(self.last_apply_us if self.last_apply_us is not None else t_us),
            "mode": self.mode, "active": bool(c.active),
            "base_roll_deg": round(math.degrees(float(c.base_att.roll)), 5),
            "base_pitch_deg": round(math.degrees(float(c.base_att.pitch)), 5),
            "base_line_deg": deg(c.base_phasors), "platform_line_deg": deg(c.platform_phasors),
            "trim_gain": np.round(np.abs(1.0 + c.trim), 4).tolist(),
            "trim_phase_deg": np.round(np.degrees(np.angle(1.0 + c.trim)), 3).tolist(),
            "stroke_clips": c.stroke_clips, "speed_clips": c.speed_clips, "setpoints": c.setpoints,
            "trim_resets": c.trim_resets,
        }
