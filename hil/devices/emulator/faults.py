"""Fault injection for the emulated device: faults that really happen on benches.

`FaultConfig` holds every flag (all off by default). `ByteFaults` is a pure, seeded byte
channel that drops and corrupts bytes at given rates and counts exactly what it did, so tests can
compare the host's error counters with what was injected. Event faults (an IMU that stops
answering, a stall, a disconnect, a reboot) are times on the device clock that
`hil.devices.emulator.device.EmulatedDevice` acts on.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, fields

import numpy as np

from hil.commands import _args
from hil.errors import HilError

RATE = _args.number("", 0.0, 1.0, hi_open=True)  # per byte
IMU_INDEX = _args.integer("", 0, 3)
# Device seconds since boot; a fault later than a day of device time never happens in a session.
FAULT_TIME_S = _args.number("seconds", 0.0, 86400.0)
STALL_S = _args.number("seconds", 0.0, 3600.0, lo_open=True)


class FaultConfigError(HilError):
    """A fault flag out of its range; names the flag."""


@dataclass
class FaultConfig:
    """Fault flags. Rates are per byte; times are device seconds since boot (None = never)."""

    rx_drop_rate: float = 0.0  # host -> device bytes lost
    rx_corrupt_rate: float = 0.0  # host -> device bytes altered
    tx_drop_rate: float = 0.0  # device -> host bytes lost
    tx_corrupt_rate: float = 0.0  # device -> host bytes altered
    imu_dead: int | None = None  # IMU index 0-3 that stops answering ...
    imu_dead_at_s: float = 0.0  # ... from this time on
    stall_at_s: float | None = None  # the device loop freezes (no bytes either way) ...
    stall_s: float = 0.5  # ... for this long
    disconnect_at_s: float | None = None  # the link goes away for good
    reboot_at_s: float | None = None  # the device resets and comes back with a new boot id
    mute_samples_at_s: float | None = None  # no more SAMPLE/SIM_TRUTH, commands still answered

    def __post_init__(self) -> None:
        for name in ("rx_drop_rate", "rx_corrupt_rate", "tx_drop_rate", "tx_corrupt_rate"):
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:  # also false for NaN
                raise FaultConfigError(f"fault {name}={value}: a rate must be a finite number in [0, 1)")
        for way in ("rx", "tx"):
            total = getattr(self, f"{way}_drop_rate") + getattr(self, f"{way}_corrupt_rate")
            if total >= 1.0:  # ByteFaults draws one per-byte probability for both
                raise FaultConfigError(f"fault {way}_drop_rate + {way}_corrupt_rate = {total:g}: "
                                       "must stay below 1 per byte")
        if self.imu_dead is not None and (isinstance(self.imu_dead, bool) or self.imu_dead not in (0, 1, 2, 3)):
            raise FaultConfigError(f"fault imu_dead={self.imu_dead}: IMU index must be 0-3")
        for name in ("imu_dead_at_s", "stall_at_s", "disconnect_at_s", "reboot_at_s", "mute_samples_at_s"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0.0):
                raise FaultConfigError(f"fault {name}={value}: must be a finite number of seconds ≥ 0")
        if not (math.isfinite(self.stall_s) and self.stall_s > 0.0):
            raise FaultConfigError(f"fault stall_s={self.stall_s}: must be a finite number of seconds > 0")

    @property
    def any(self) -> bool:
        return self != FaultConfig()

    @staticmethod
    def add_arguments(parser: argparse.ArgumentParser) -> None:
        group = parser.add_argument_group("fault injection (emulator)")
        group.add_argument("--fault-rx-drop", type=RATE, default=0.0, metavar="RATE",
                           help="host->device byte drop rate")
        group.add_argument("--fault-rx-corrupt", type=RATE, default=0.0, metavar="RATE",
                           help="host->device byte corruption rate")
        group.add_argument("--fault-tx-drop", type=RATE, default=0.0, metavar="RATE",
                           help="device->host byte drop rate")
        group.add_argument("--fault-tx-corrupt", type=RATE, default=0.0, metavar="RATE",
                           help="device->host byte corruption rate")
        group.add_argument("--fault-imu-dead", type=IMU_INDEX, default=None, metavar="INDEX",
                           help="IMU 0-3 stops answering (at --fault-imu-dead-at)")
        group.add_argument("--fault-imu-dead-at", type=FAULT_TIME_S, default=None, metavar="S",
                           help="device time the IMU of --fault-imu-dead stops (default 0)")
        group.add_argument("--fault-stall-at", type=FAULT_TIME_S, default=None, metavar="S",
                           help="device loop freezes at this device time")
        group.add_argument("--fault-stall", type=STALL_S, default=None, metavar="S",
                           help="stall duration (default 0.5 s)")
        group.add_argument("--fault-disconnect-at", type=FAULT_TIME_S, default=None, metavar="S",
                           help="link disappears at this device time")
        group.add_argument("--fault-reboot-at", type=FAULT_TIME_S, default=None, metavar="S",
                           help="device reboots with a new boot id at this device time")
        group.add_argument("--fault-mute-samples-at", type=FAULT_TIME_S, default=None, metavar="S",
                           help="device stops sending samples at this device time, still answering commands")

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> FaultConfig:
        # a time or duration for a fault that is not asked for would be ignored without a word
        if args.fault_imu_dead_at is not None and args.fault_imu_dead is None:
            raise FaultConfigError("--fault-imu-dead-at needs --fault-imu-dead INDEX (the IMU that stops)")
        if args.fault_stall is not None and args.fault_stall_at is None:
            raise FaultConfigError("--fault-stall needs --fault-stall-at S (when the stall starts)")
        return cls(
            rx_drop_rate=args.fault_rx_drop,
            rx_corrupt_rate=args.fault_rx_corrupt,
            tx_drop_rate=args.fault_tx_drop,
            tx_corrupt_rate=args.fault_tx_corrupt,
            imu_dead=args.fault_imu_dead,
            imu_dead_at_s=args.fault_imu_dead_at or 0.0,
            stall_at_s=args.fault_stall_at,
            stall_s=0.5 if args.fault_stall is None else args.fault_stall,
            disconnect_at_s=args.fault_disconnect_at,
            reboot_at_s=args.fault_reboot_at,
            mute_samples_at_s=getattr(args, "fault_mute_samples_at", None),
        )

    def as_dict(self) -> dict[str, object]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass
class ByteFaultCounters:
    bytes_in: int = 0
    dropped: int = 0
    corrupted: int = 0
    frames_hit: int = 0  # frames with at least one dropped or corrupted byte


class ByteFaults:
    """Drops and corrupts bytes of whole frames at per-byte rates; pure apart from its RNG.

    Corruption XORs the byte with a random non-zero value, so it always changes the byte (and may
    turn it into the 0x00 delimiter, exactly as line noise can)."""

    def __init__(self, rng: np.random.Generator, drop_rate: float, corrupt_rate: float):
        self._rng = rng
        self.drop_rate = drop_rate
        self.corrupt_rate = corrupt_rate
        self.counters = ByteFaultCounters()

    @property
    def active(self) -> bool:
        return self.drop_rate > 0.0 or self.corrupt_rate > 0.0

    def apply(self, frame: bytes) -> bytes:
        n = len(frame)
        self.counters.bytes_in += n
        if not self.active or n == 0:
            return frame
        p = self.drop_rate + self.corrupt_rate
        # one binomial draw per frame keeps the clean path cheap; hits are then placed uniformly
        hits = int(self._rng.binomial(n, p))
        if hits == 0:
            return frame
        data = bytearray(frame)
        drop = []
        for i in sorted(self._rng.choice(n, size=min(hits, n), replace=False).tolist()):
            if self._rng.random() * p < self.drop_rate:
                drop.append(i)
                self.counters.dropped += 1
            else:
                data[i] ^= int(self._rng.integers(1, 256))
                self.counters.corrupted += 1
        self.counters.frames_hit += 1
        for i in reversed(drop):
            del data[i]
        return bytes(data)
