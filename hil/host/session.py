"""Bench session runner: drive a trajectory, stream the sensors, record everything.

`run_session(SessionConfig(...))` opens the device (a serial port or any pyserial URL: a pty,
`socket://`, or an emulated device, `emu://` or `vboard://`, registered by hil.devices.urls),
shakes hands, configures sampling, sends inverse-kinematics setpoints along the trajectory and
records into a crash-safe MCAP (`hil.host.recording`): raw wire bytes both ways, decoded samples
per IMU and actuator, commands, status, simulation truth, camera frames and metadata. Setpoints
and the session clock follow the *device* clock (the samples' t_us), so a session against an
emulator running faster than real time keeps every timing relation.

This module is the runner: the session's life from opening the port to the shutdown (handshake,
configuration, the streaming loop and its watchdog, a device reboot, stop signals). The rest is
each in a module of its own: what is done with each received frame (hil.host.session_frames),
the per-sample JSON topics (hil.host.session_topics, formatted from the recording layout), the
setpoint schedule (hil.host.setpoints), stop signals (hil.host.signals), the counters and
summary rows (hil.host.session_stats), the live estimates (hil.host.live_estimates), the camera
feed (hil.host.camera_feed) and the live panel (hil.host.session_display).
"""

from __future__ import annotations

import queue
import signal
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from firmware_proto import messages as m
from firmware_proto.codec import message_fields
from firmware_proto.samples import imu_valid_mask
from hil import __version__
from hil.core.estimation.config import EstimatorConfig
from hil.core.rig import Rig
from hil.core.trajectory import Trajectory
from hil.devices.urls import is_simulated
from hil.errors import HilError
from hil.host.camera_feed import CameraFeedError, SyntheticCameraFeed
from hil.host.device import DeviceClient, DeviceDisconnected, DeviceError, info_fields, info_rig_id
from hil.host.live_estimates import LiveEstimates
from hil.host.recording import Recorder, RecordingError
from hil.host.session_display import LiveDisplay
from hil.host.session_frames import FrameHandler
from hil.host.session_stats import SessionStats
from hil.host.signals import StopRequested, StopSignals, signal_name

# The host's watchdog on the stream: a device that sends no SAMPLE for this many sample periods
# (and at least MIN_SAMPLE_TIMEOUT_S, which covers the host's own scheduling hiccups and the
# latency of a USB-serial adapter) has stopped sampling, whether or not it still answers PING.
SAMPLE_TIMEOUT_PERIODS = 20
MIN_SAMPLE_TIMEOUT_S = 1.0
FINAL_STATUS_TIMEOUT_S = 2.0  # per attempt, for the STATUS after STOP


class SessionError(HilError):
    """A session that could not complete; the recording holds everything up to the fault."""


class SessionInterrupted(HilError):
    """Ctrl-C or SIGTERM: the session stopped early, its recording is finished and renamed."""


@dataclass
class SessionConfig:
    rig: Rig
    trajectory: Trajectory
    out: Path
    port: str  # a serial port or pyserial URL; emulated devices are emu:// and vboard:// URLs (hil.devices.urls)
    rate_hz: float = 200.0
    work_mode: int = 4
    watchdog_ms: int = 500
    # wall seconds without a SAMPLE that end the session (None: max(1 s, 20 sample periods))
    sample_timeout_s: float | None = None
    camera: str | None = None
    live_estimates: bool = True
    trajectory_spec: str = ""
    estimator: Any = None  # hil.core.estimation.config.EstimatorConfig for the live estimates (default: paper's)
    force: bool = False  # replace an existing recording at `out` (kept as OUT.bak until complete)
    live: Any = None  # hil.host.live.LiveServer: every recorded message is also offered to it (never blocks)
    # a setpoint source in place of the trajectory's (hil.host.stabilizer.StabilizerSchedule):
    # fed every decoded sample (`observe`), its state recorded (`topic`, `state`)
    setpoints: Any = None

    @property
    def period_us(self) -> int:
        return int(round(1e6 / self.rate_hz))

    @property
    def sample_timeout(self) -> float:
        if self.sample_timeout_s is not None:
            return float(self.sample_timeout_s)
        return max(MIN_SAMPLE_TIMEOUT_S, SAMPLE_TIMEOUT_PERIODS * self.period_us * 1e-6)

    def describe(self) -> dict[str, Any]:
        return {
            "rate_hz": self.rate_hz, "period_us": self.period_us, "port": self.port,
            "work_mode": self.work_mode, "watchdog_ms": self.watchdog_ms, "camera": self.camera,
            "trajectory": self.trajectory_spec or self.trajectory.kind,
            **({} if self.setpoints is None else {"setpoints": self.setpoints.describe()}),
        }


class SessionRunner:
    def __init__(self, config: SessionConfig, *, progress: bool = True,
                 on_sample: Callable[[SessionStats], None] | None = None):
        self.config = config
        self.progress = progress
        self.stats = SessionStats()
        self.recorder: Recorder | None = None
        self.client: DeviceClient | None = None
        self.link = None
        self.frames: FrameHandler | None = None  # from the handshake on
        self._estimators = None
        self._camera = None
        self._signals = StopSignals()
        self._recording_error: RecordingError | None = None
        self._streaming_since: float | None = None  # host clock of the last START
        self.on_sample = on_sample

    # --- recording helpers -----------------------------------------------------------

    def _on_wire(self, direction: str, data: bytes, t_ns: int) -> None:
        # Called from the device client's reader and heartbeat threads: a recording error is
        # kept for the session loop (which stops on it), never raised in those threads.
        if self._recording_error is not None:
            return
        try:
            self.recorder.write_wire("/wire/rx" if direction == "rx" else "/wire/tx", data, t_ns)
        except RecordingError as exc:
            self._recording_failed(exc)

    def _recording_failed(self, exc: RecordingError) -> None:
        if self._recording_error is None:
            self._recording_error = exc

    def _record_command(self, seq: int | None, msg, result: str) -> None:
        self.recorder.write("/device/command", {
            "seq": -1 if seq is None else seq, "name": msg.NAME, "fields": message_fields(msg), "result": result,
        }, time.time_ns())

    def _command(self, fn: Callable[[], Any], msg) -> None:
        try:
            fn()
        except DeviceError as exc:
            self._record_command(None, msg, f"failed: {exc}")
            raise
        self._record_command(None, msg, "acked")

    # --- setup -----------------------------------------------------------------------

    def _connect(self) -> None:
        """Open the port (an emulated device's URL builds it) before any file is created: a port
        that cannot be opened refuses the session and leaves nothing behind. Nothing is read yet."""
        self.client = DeviceClient(self.config.port, on_wire=self._on_wire, rig=self.config.rig)
        self.client.connect()
        # an emu:// or vboard:// device runs in this process: its loop's failure explains a lost link
        self.link = self.client.transport.link

    def _setup_estimators(self) -> None:
        """The streaming estimators, on every sample: replay must reproduce them exactly, so the
        configuration is recorded beside them."""
        if not self.config.live_estimates:
            return

        est_config = self.config.estimator or EstimatorConfig.for_rig(self.config.rig)
        self.recorder.metadata("estimator", {"toml": est_config.to_toml()})
        self._estimators = LiveEstimates(self.config.rig, est_config)

    def _setup_camera(self) -> None:
        if self.config.camera is None:
            return
        if self.config.camera != "synthetic":
            raise SessionError(f"--camera {self.config.camera!r}: the available camera source is 'synthetic'")
        if not is_simulated(self.config.port):
            raise SessionError("--camera synthetic films an emulated device's simulated motion: use it with "
                               "--emulate or an emu:// or vboard:// --port")
        self._camera = SyntheticCameraFeed(self.config.rig, self.recorder, on_record_error=self._recording_failed)

    def run(self) -> SessionStats:
        cfg = self.config
        # a stop signal only sets a flag, from the very start to the end of the shutdown
        with self._signals:
            try:
                self._check_signal()
                self._connect()
                self._check_signal()
                cfg.out.parent.mkdir(parents=True, exist_ok=True)
                self.recorder = Recorder(cfg.out, force=cfg.force)
                if cfg.live is not None:
                    self.recorder.add_listener(cfg.live.offer)
                self.stats.out = cfg.out
                self._run_recorded()
                self._check_signal()
            except (KeyboardInterrupt, StopRequested) as exc:
                signum = exc.args[0] if isinstance(exc, StopRequested) else signal.SIGINT
                when = "" if self._streaming_since is not None else " during start-up"
                self.stats.error = f"interrupted ({signal_name(signum)}){when}"
                self._stop_device_quietly()
                kept = f"recording kept: {cfg.out}" if self.recorder is not None else "nothing was recorded"
                raise SessionInterrupted(f"session {self.stats.error}; {kept}") from None
            except RecordingError as exc:
                if self.recorder is None:
                    raise  # the recording could not even be created
                self._recording_failed(exc)
                self.stats.error = str(self._recording_error)
                self._stop_device_quietly()
                raise SessionError(f"session stopped after {self.stats.samples} samples: "
                                   f"{self._recording_error}") from None
            finally:
                self._shutdown()
        return self.stats

    def _stop_device_quietly(self) -> None:
        """On an interruption or a failure: ask the device to stop streaming (and so its actuators)."""
        if self.client is None or self.client.error is not None or self.client.info is None:
            return
        try:
            self.client.stop()
            if self._recording_error is None:
                self._record_command(None, m.Stop(), "acked")
        except (DeviceError, RecordingError):
            pass

    def _check_signal(self) -> None:
        """Between steps: a recording error from another thread, or a stop signal, ends the session."""
        if self._recording_error is not None:
            raise self._recording_error
        self._signals.check()

    def _shutdown(self) -> None:
        if self._camera is not None:
            try:
                self.stats.camera_frames = self._camera.close(progress=self.progress)
            except CameraFeedError as exc:
                self.stats.error = str(exc)
                if self._recording_error is None:
                    self.recorder.write("/device/log", {"level": 3, "text": f"host: {exc}"}, time.time_ns())
        if self.client is not None:
            self.stats.link = self.client.counters.as_dict()
            self.client.close()
        if self.link is not None:
            self.link.stop()
        self.stats.wall_end = time.monotonic()
        if self.recorder is not None:
            try:
                if self._recording_error is not None:
                    return  # the .part stays as written, for `hil recover`
                self.recorder.metadata("summary", {
                    "samples": self.stats.samples, "achieved_rate_hz": self.stats.achieved_rate_hz,
                    "link": self.stats.link, "device_status": self.stats.device_status,
                    "device_samples_sent": self.stats.device_samples_sent, "reboots": self.stats.reboots,
                    "error": self.stats.error or "",
                })
            finally:
                self.recorder.close()

    def _run_recorded(self) -> None:
        cfg = self.config
        rec = self.recorder
        rec.metadata("rig", {"toml": cfg.rig.source_text, "path": str(cfg.rig.source_path)})
        rec.metadata("session", {
            "software": f"parallel-hil {__version__}", "configuration": cfg.describe(),
            "trajectory": cfg.trajectory.describe(), "started_unix_s": time.time(),
        })
        self._setup_estimators()  # before the handshake: loading the estimators takes a while
        self._check_signal()
        self._setup_camera()
        self._check_signal()
        if self.link is not None and not self.link.started:
            # the device's clock (and its fault times) starts here, not while the estimators load
            self.link.start()
        self.frames = FrameHandler(cfg, rec, self.client, self.stats, estimators=self._estimators,
                                   camera=self._camera, on_sample=self.on_sample)
        try:
            info = self.client.open()
        except DeviceError as exc:
            self._check_signal()  # a signal during the handshake is what the user asked about
            self.stats.error = str(exc)
            raise
        self._record_info(info)
        if info_rig_id(info) != cfg.rig.rig_id:
            rec.write("/device/log", {"level": 2, "text": (
                f"host: device reports rig id {info_rig_id(info)!r}, the session's rig is {cfg.rig.rig_id!r}")},
                time.time_ns())
        self._check_signal()
        self._start_streaming()
        self.client.start_heartbeat()
        try:
            self._stream()
        except DeviceDisconnected as exc:
            self._record_remaining()
            if self.link is not None and self.link.error is not None:
                exc = f"{exc} (emulator failed: {type(self.link.error).__name__}: {self.link.error})"
            self.stats.error = str(exc)
            self.stats.device_samples_sent = self.frames.device_count.last_known
            self.stats.device_count_note = "the device's count as last known: the link was lost"
            raise SessionError(
                f"device link lost after {self.stats.samples} samples ({self.stats.device_elapsed_s:.2f} s): {exc}; "
                f"the recording {cfg.out} holds everything received up to the fault"
            ) from None
        self._finish_streaming()

    def _record_remaining(self) -> None:
        """After the link is lost: record every frame already received, sending nothing more."""
        self.frames.sending = False
        while True:
            try:
                item = self.client.frames.get_nowait()
            except queue.Empty:
                return
            if not isinstance(item, BaseException):
                self.frames.handle(item)

    def _record_info(self, info: m.Info) -> None:
        fields_ = info_fields(info)
        self.recorder.write("/device/info", {"fields": fields_}, time.time_ns())
        self.recorder.metadata("device", fields_)

    def _start_streaming(self) -> None:
        cfg = self.config
        c = self.client
        start_lengths = cfg.trajectory.lengths_at(0.0)
        sensors = imu_valid_mask(len(cfg.rig.imus)) | m.SensorMask.POTS  # every sensor of the rig
        configure = m.Configure(period_us=cfg.period_us, sensor_mask=sensors, work_mode=cfg.work_mode,
                                watchdog_ms=cfg.watchdog_ms)
        self._command(lambda: c.command(configure), configure)
        targets = m.SetTargets(length_um=tuple(int(round(v * 1000)) for v in start_lengths))
        self._command(lambda: c.command(targets), targets)
        self._command(c.start, m.Start())
        self._streaming_since = time.monotonic()

    def _finish_streaming(self) -> None:
        c = self.client
        try:
            self._command(c.stop, m.Stop())
            # a STATUS still queued is older than the one asked for now: handled after it, its
            # smaller count would look like a reboot and double the device's count
            while self._drain(block=False):
                pass
            # the final counters: a stopped device has no deadline, and on a loaded host (the
            # synthetic camera's renderers on every core) its answer may take seconds
            status = c.status(timeout_s=FINAL_STATUS_TIMEOUT_S)
            self.frames.record_status(status, time.time_ns())
        except DeviceError as exc:
            self.stats.error = f"while stopping: {exc}"
            raise SessionError(f"device did not stop cleanly: {exc}; recording kept: {self.config.out}") from None
        # frames still queued after STOP belong to the recording too
        while self._drain(block=False):
            pass

    # --- streaming loop --------------------------------------------------------------

    def _stream(self) -> None:
        cfg = self.config
        duration_us = int(cfg.trajectory.duration_s * 1e6)
        live = LiveDisplay(self) if self.progress else None
        try:
            if live:
                live.start()
            timeout_s = cfg.sample_timeout
            last_frame = time.monotonic()
            while True:
                got = self._drain(block=True)
                now = time.monotonic()
                if got:
                    last_frame = now
                # The watchdog counts samples, not frames: PONG, STATUS and LOG keep coming from
                # a device whose sampling has hung.
                last_sample = max(self.stats.last_sample_wall or 0.0, self._streaming_since)
                if now - last_sample > timeout_s:
                    self._stop_device_quietly()
                    raise SessionError(self._no_samples_message(timeout_s, answering=now - last_frame < timeout_s))
                self._check_signal()
                if self.client.reboot_suspected:
                    self._handle_reboot()
                if live:
                    live.update()
                elapsed_us = self.frames.elapsed_us
                if elapsed_us is not None and elapsed_us >= duration_us:
                    break
        finally:
            if live:
                live.stop()

    def _no_samples_message(self, timeout_s: float, answering: bool) -> str:
        n = self.stats.samples
        when = "after START" if n == 0 else f"after {n} samples"
        why = "although it still answers" if answering else "and no data at all"
        limit = (f"{timeout_s:.1f} s" if self.config.sample_timeout_s is not None else
                 f"{timeout_s:.1f} s, {SAMPLE_TIMEOUT_PERIODS} sample periods and at least {MIN_SAMPLE_TIMEOUT_S:g} s")
        self.stats.error = f"device sent no sample for {timeout_s:.1f} s {when}"
        return (f"device stopped streaming: no sample for {limit} {when}, {why}; "
                f"the recording {self.config.out} holds everything up to now")

    def _handle_reboot(self) -> None:
        # The reader flags a reboot at the first frame of the new boot; every frame of the old boot
        # is queued before it. Handle those first, or the samples still queued from the old boot
        # would be counted against the new one (a lagging host at 500 Hz had 161 of them).
        while self._drain(block=False):
            pass
        if self.client.check_reboot():
            self.frames.new_boot()
            self.stats.reboots += 1
            self.recorder.write("/device/log", {"level": 2, "text": (
                f"host: device rebooted (new boot id 0x{self.client.info.boot_id:08x}); reconfiguring")},
                time.time_ns())
            self._record_info(self.client.info)
            self._start_streaming()

    def _drain(self, block: bool, limit: int = 256) -> int:
        """Handle queued frames (at most `limit`, so the loop's checks run between batches)."""
        n = 0
        try:
            item = self.client.frames.get(timeout=0.05) if block else self.client.frames.get_nowait()
        except queue.Empty:
            return 0
        while True:
            if isinstance(item, BaseException):
                raise item
            self.frames.handle(item)
            n += 1
            if n >= limit:
                return n
            try:
                item = self.client.frames.get_nowait()
            except queue.Empty:
                return n


def run_session(config: SessionConfig, *, progress: bool = True) -> SessionStats:
    return SessionRunner(config, progress=progress).run()
