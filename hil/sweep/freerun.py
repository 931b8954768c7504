"""A free-running emulated session: the emulator driven through its endpoint interface
(`receive` / `advance`) with no pty, no threads and no wall clock, recorded in the layout
`hil.host.recording` defines, so that `hil.host.replay` evaluates it like any session.

The host side is what `hil run` sends, on the device clock: CONFIGURE, the trajectory's first
setpoint, START, then a setpoint every `SETPOINT_PERIOD_US` (the session's schedule) until the
trajectory ends, STOP. Log times are device times (µs → ns): nothing here reads a clock, so the
same parameters give the same recording byte for byte, as fast as the emulator goes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from firmware_proto import FLAG_ACK_REQUESTED, StreamDecoder, encode_frame
from firmware_proto import messages as m
from firmware_proto.samples import imu_valid_mask
from hil import __version__
from hil.core.estimation.config import EstimatorConfig
from hil.core.trajectory import Trajectory
from hil.devices.emulator.device import EmulatedDevice, EmulatorConfig
from hil.host.camera_feed import SyntheticCameraFeed
from hil.host.device import info_fields
from hil.host.device_time import U32Unwrap
from hil.host.recording import Recorder
from hil.host.setpoints import SETPOINT_PERIOD_US

# Before START the device only answers: a few ms of device time carry every reply.
HANDSHAKE_US = 5_000


@dataclass
class FreeRunResult:
    path: Path
    samples: int
    frames: int
    camera_frames: int


class _Host:
    """The host end of the link: sequence numbers, the recorder's /wire topics, the decoder."""

    def __init__(self, device: EmulatedDevice, recorder: Recorder, camera: SyntheticCameraFeed | None):
        self.device, self.recorder, self.camera = device, recorder, camera
        self.seq = 0
        self.decoder = StreamDecoder()
        self.samples = 0
        self.frames = 0
        self.info: m.Info | None = None
        self._unwrap = U32Unwrap()

    def send(self, msg, t_us: float, flags: int = 0) -> None:
        data = encode_frame(msg, self.seq, flags)
        self.seq += 1
        self.recorder.write_wire("/wire/tx", data, int(t_us * 1000))
        self.device.receive(data)

    def run_until(self, t_us: float) -> None:
        for data in self.device.advance(t_us):
            self.recorder.write_wire("/wire/rx", data, int(t_us * 1000))
            for frame in self.decoder.feed(data):
                self.frames += 1
                msg = frame.msg
                if isinstance(msg, (m.Sample, m.SamplePots)):
                    self.samples += 1
                elif isinstance(msg, m.Info):
                    self.info = msg
                elif isinstance(msg, m.SimTruth) and self.camera is not None:
                    self.camera.on_truth(self._unwrap(msg.t_us), msg.pose)


def record_free_run(rig, trajectory: Trajectory, out: Path, *, emulator: EmulatorConfig, rate_hz: float,
                    work_mode: int, estimator: EstimatorConfig, camera: bool = False,
                    describe: dict | None = None) -> FreeRunResult:
    """Run the emulated bench along `trajectory` and record it to `out` (written as OUT.part,
    renamed when complete; an existing `out` is refused by the recorder). `estimator` is recorded
    as the session's configuration (replay uses it unless given another)."""
    period_us = int(round(1e6 / rate_hz))
    device = EmulatedDevice(rig, emulator)
    with Recorder(out) as rec:
        rec.metadata("rig", {"toml": rig.source_text, "path": str(rig.source_path)})
        rec.metadata("session", {
            "software": f"parallel-hil {__version__}",
            "configuration": {"rate_hz": rate_hz, "period_us": period_us, "port": "free-running emulator",
                              "work_mode": work_mode, "watchdog_ms": 0, "camera": "synthetic" if camera else None,
                              "trajectory": trajectory.kind, **(describe or {})},
            "trajectory": trajectory.describe(),
        })
        rec.metadata("estimator", {"toml": estimator.to_toml()})
        # one render thread: the sweep's parallelism is its workers, one point each
        feed = SyntheticCameraFeed(rig, rec, workers=1) if camera else None
        host = _Host(device, rec, feed)
        try:
            host.send(m.GetInfo(), 0.0)
            sensors = imu_valid_mask(len(rig.imus)) | m.SensorMask.POTS
            host.send(m.Configure(period_us=period_us, sensor_mask=sensors, work_mode=work_mode, watchdog_ms=0),
                      0.0, FLAG_ACK_REQUESTED)
            host.send(m.SetTargets(length_um=tuple(int(round(v * 1000)) for v in trajectory.lengths_at(0.0))),
                      0.0, FLAG_ACK_REQUESTED)
            host.run_until(HANDSHAKE_US)
            if host.info is not None:
                rec.metadata("device", info_fields(host.info))
            host.send(m.Start(), HANDSHAKE_US, FLAG_ACK_REQUESTED)
            t0 = HANDSHAKE_US
            end_us = t0 + trajectory.duration_s * 1e6
            t_us = float(t0)
            while t_us < end_us:
                lengths = trajectory.lengths_at((t_us - t0) * 1e-6)
                host.send(m.SetTargets(length_um=tuple(int(round(v * 1000)) for v in lengths)), t_us)
                t_us = min(end_us, t_us + SETPOINT_PERIOD_US)
                host.run_until(t_us)
            host.send(m.Stop(), t_us, FLAG_ACK_REQUESTED)
            host.run_until(t_us + HANDSHAKE_US)
        finally:
            camera_frames = feed.close(progress=False) if feed is not None else 0
        rec.metadata("summary", {
            "samples": host.samples, "achieved_rate_hz": host.samples / max(trajectory.duration_s, 1e-9),
            "device_samples_sent": device.counters.samples_sent, "reboots": 0, "error": "",
            "free_running": True,
        })
    return FreeRunResult(Path(out), host.samples, host.frames, camera_frames)
