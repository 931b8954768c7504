"""What a session counts: the received samples, their timing and flags (`SessionStats`, and the
summary rows `hil run` prints), and the device's own SAMPLE count across its reboots
(`DeviceSampleCount`), against which the host's losses are measured."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


@dataclass
class SessionStats:
    samples: int = 0
    first_t_us: int | None = None
    last_t_us: int | None = None
    overruns_flagged: int = 0
    invalid_imu_samples: int = 0
    watchdog_samples: int = 0
    sim_truth: int = 0
    sim_dynamics: int = 0
    sim_base: int = 0
    setpoints: int = 0
    camera_frames: int = 0
    estimates: int = 0
    wall_start: float = field(default_factory=time.monotonic)
    dt_sum_us: int = 0
    dt_count: int = 0
    first_sample_wall: float | None = None  # host clock when the first sample was handled
    last_sample_wall: float | None = None
    wall_end: float | None = None
    device_status: dict[str, int] = field(default_factory=dict)
    link: dict[str, Any] = field(default_factory=dict)
    reboots: int = 0
    # SAMPLEs the device sent in this session, summed over its boots (its own counter restarts
    # at a reboot): each boot's last STATUS count plus the samples received after that STATUS
    device_samples_sent: int | None = None
    device_count_note: str = ""  # why the count is only a lower bound, if it is
    error: str | None = None
    out: Path | None = None

    @property
    def device_elapsed_s(self) -> float:
        if self.first_t_us is None or self.last_t_us is None:
            return 0.0
        return (self.last_t_us - self.first_t_us) * 1e-6

    @property
    def achieved_rate_hz(self) -> float:
        """The device's sampling rate: inverse mean time between consecutive received samples
        (pairs around a lost sample are left out, so loss does not bias it)."""
        if self.dt_count:
            return 1e6 * self.dt_count / self.dt_sum_us
        return 0.0

    @property
    def streaming_wall_s(self) -> float:
        """Host time from handling the first sample to handling the last."""
        if self.first_sample_wall is None or self.last_sample_wall is None:
            return 0.0
        return self.last_sample_wall - self.first_sample_wall

    @property
    def wall_s(self) -> float:
        return (self.wall_end or time.monotonic()) - self.wall_start

    def rows(self) -> list[tuple[str, str]]:
        dec = self.link.get("decoder", {})
        errors = {k: v for k, v in dec.items() if k not in ("frames", "bytes") and v}
        return [
            ("device time", f"{self.device_elapsed_s:.2f} s"),
            ("wall time", f"{self.wall_s:.2f} s"),
            ("samples", f"{self.samples} received" + (
                f" of {self.device_samples_sent} sent" if self.device_samples_sent is not None else "")
             + (f" ({self.device_count_note})" if self.device_count_note else "")),
            ("samples lost", "-" if self.device_samples_sent is None
             else f"{max(0, self.device_samples_sent - self.samples)}"),
            ("achieved rate", f"{self.achieved_rate_hz:.2f} Hz"),
            ("frames lost (seq gaps)", f"{self.link.get('frames_lost', 0)}"),
            ("CRC errors", f"{dec.get('crc', 0)}"),
            ("other decode errors", ", ".join(f"{k}={v}" for k, v in errors.items() if k != "crc") or "0"),
            ("loop overruns", f"{self.overruns_flagged}"),
            ("reboots", f"{self.reboots}"),
            ("setpoints sent", f"{self.setpoints}"),
            ("camera frames", f"{self.camera_frames}"),
            ("live estimates", f"{self.estimates}"),
            ("device counters" + (" (since its last boot)" if self.reboots else ""),
             ", ".join(f"{k}={v}" for k, v in self.device_status.items()) or "-"),
        ]



class DeviceSampleCount:
    """SAMPLEs the device sent in this session, summed over its boots: its own counter (in
    STATUS) restarts at a reboot, so each boot that ended counts its last STATUS count plus the
    samples received after that STATUS (frames arrive in order)."""

    def __init__(self):
        self._earlier_boots = 0
        self._status_sent = 0
        self._received_since_status = 0
        self._boot_rolled = False  # a STATUS of the new boot already closed the old one

    @property
    def at_last_status(self) -> int:
        """The count as of the last STATUS (or reboot)."""
        return self._earlier_boots + self._status_sent

    @property
    def last_known(self) -> int:
        """At least this many were sent: the count as of the last STATUS plus what came since
        (once the link is lost)."""
        return self._earlier_boots + self._status_sent + self._received_since_status

    def sample_received(self) -> None:
        self._received_since_status += 1

    def status(self, samples_sent: int) -> None:
        """A STATUS with the device's count; a smaller count than the last is of a new boot,
        arrived before the host saw the reboot."""
        if samples_sent < self._status_sent:
            self.rebooted()
            self._boot_rolled = True
        self._status_sent = samples_sent
        self._received_since_status = 0

    def rebooted(self) -> None:
        """The device's counters restart."""
        if self._boot_rolled:  # already done when a STATUS of the new boot arrived first
            self._boot_rolled = False
            return
        self._earlier_boots += self._status_sent + self._received_since_status
        self._status_sent = 0
        self._received_since_status = 0
