"""When a session sends setpoints and status requests, and which: the schedule runs on the
*device* clock (the samples' t_us), so a session against an emulator faster than real time keeps
every timing relation, and the trajectory's time continues across a device reboot."""

from __future__ import annotations

import numpy as np

SETPOINT_PERIOD_US = 20_000  # 50 Hz setpoints, as a host-side pose controller would send
STATUS_PERIOD_US = 1_000_000
SETPOINT_LEAD_S = 0.0


class SetpointSchedule:
    """Setpoints along `trajectory` every SETPOINT_PERIOD_US, GET_STATUS every STATUS_PERIOD_US,
    both counted from the first sample of a boot (`restart`)."""

    def __init__(self, trajectory):
        self.trajectory = trajectory
        self._t0_us = 0
        self._next_setpoint_us = 0
        self._next_status_us = 0

    def restart(self, t_us: int, t0_us: int) -> None:
        """At the first sample of a boot, at device time `t_us`; `t0_us` is the device time the
        session started at on this boot's clock (earlier than `t_us` after a reboot)."""
        self._t0_us = t0_us
        self._next_setpoint_us = t_us
        self._next_status_us = t_us + STATUS_PERIOD_US

    def setpoint_due(self, t_us: int) -> np.ndarray | None:
        """The actuator lengths (mm) to send at the sample of device time `t_us`, if one is due.
        A late host skips the setpoints it missed rather than sending a burst."""
        if t_us < self._next_setpoint_us:
            return None
        lengths = self.trajectory.lengths_at((t_us - self._t0_us) * 1e-6 + SETPOINT_LEAD_S)
        self._next_setpoint_us += SETPOINT_PERIOD_US
        if self._next_setpoint_us <= t_us:
            self._next_setpoint_us = t_us + SETPOINT_PERIOD_US
        return lengths

    def status_due(self, t_us: int) -> bool:
        if t_us < self._next_status_us:
            return False
        self._next_status_us += STATUS_PERIOD_US
        return True
