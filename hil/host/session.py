"""Bench session runner: drive a trajectory, stream the sensors, record everything.

`run_session(SessionConfig(...))` opens the device (a serial port or any pyserial URL: a pty,
`socket://`, or an emulated device, `emu://` or `vboard://`, registered by hil.devices.urls), shakes
hands, configures sampling, sends inverse-kinematics setpoints along the trajectory and records into a crash-safe MCAP (`hil.host.recording`): raw wire bytes both ways,
decoded samples per IMU and actuator, commands, status, simulation truth, camera frames and
metadata. Setpoints and the session clock follow the *device* clock (the samples' t_us), so a
session against an emulator running faster than real time keeps every timing relation.

The shell here is thin: conversions come from hil.core.rig, setpoints from hil.core.trajectory and
hil.core.kinematics, decoding from firmware_proto.
"""

from __future__ import annotations

import queue
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from firmware_proto import messages as m
from firmware_proto.codec import message_fields
from firmware_proto.samples import IMU_VALID_BITS, SAMPLE_TYPES, as_sample, imu_valid_mask
from hil import __version__
from hil.host.camera_feed import CameraFeedError, SyntheticCameraFeed
from hil.host.device import DeviceClient, DeviceDisconnected, DeviceError, ReceivedFrame, info_fields, info_rig_id
from hil.host.device_time import U32Unwrap
from hil.errors import HilError
from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.pipeline import StreamingEstimator
from hil.host.recording import Recorder, RecordingError, finite_or_none
from hil.core.rig import Rig, accel_raw_to_mps2, gyro_raw_to_dps, pot_to_length_mm
from hil.host.session_display import LiveDisplay, summary_table  # noqa: F401 - summary_table is hil run's
from hil.core.trajectory import Trajectory
from hil.devices.urls import is_simulated

SETPOINT_PERIOD_US = 20_000  # 50 Hz setpoints, as a host-side pose controller would send
STATUS_PERIOD_US = 1_000_000
SETPOINT_LEAD_S = 0.0
# The host's watchdog on the stream: a device that sends no SAMPLE for this many sample periods
# (and at least MIN_SAMPLE_TIMEOUT_S, which covers the host's own scheduling hiccups and the
# latency of a USB-serial adapter) has stopped sampling, whether or not it still answers PING.
SAMPLE_TIMEOUT_PERIODS = 20
MIN_SAMPLE_TIMEOUT_S = 1.0
# Ctrl-C, SIGTERM and SIGHUP (the terminal went away) all finish the recording.
STOP_SIGNALS = {signal.SIGINT: "Ctrl-C", signal.SIGTERM: "SIGTERM", signal.SIGHUP: "SIGHUP"}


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
        }


@dataclass
class SessionStats:
    samples: int = 0
    first_t_us: int | None = None
    last_t_us: int | None = None
    overruns_flagged: int = 0
    invalid_imu_samples: int = 0
    watchdog_samples: int = 0
    sim_truth: int = 0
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


def _json_number(value) -> str:
    """A float as json.dumps writes it; None (a missing value) as null."""
    return "null" if value is None else repr(float(value))


class _Terminate(Exception):
    pass


class _LiveEstimates:
    """Streaming estimator → /estimate/live messages, one per LLS leg set and one for NR."""

    def __init__(self, estimator, n_imus: int):
        self.estimator = estimator
        self._n = n_imus

    def update(self, t_us: int, sample: m.Sample | m.SamplePots) -> list[dict[str, Any]]:
        sample = as_sample(sample, self._n)
        raw = sample.imu
        imu = [raw[6 * i: 6 * i + 6] for i in range(self._n)]
        est = self.estimator.update(t_us, imu, sample.pot)
        out = [{"t_us": t_us, "method": name, "x_mm": finite_or_none(v[0]), "y_mm": finite_or_none(v[1]),
                "gamma_deg": finite_or_none(v[2])} for name, v in est.lls.items()]
        if est.nr is not None:
            out.append({"t_us": t_us, "method": "nr", "x_mm": finite_or_none(est.nr[0]),
                        "y_mm": finite_or_none(est.nr[1]), "gamma_deg": finite_or_none(est.nr[2])})
        return out


class SessionRunner:
    def __init__(self, config: SessionConfig, *, progress: bool = True,
                 on_sample: Callable[[SessionStats], None] | None = None):
        self.config = config
        self.progress = progress
        self.stats = SessionStats()
        self.recorder: Recorder | None = None
        self.client: DeviceClient | None = None
        self.link = None
        self._unwrap = U32Unwrap()
        self._next_setpoint_us: int | None = None
        self._next_status_us: int | None = None
        self._t0_us: int | None = None
        self._elapsed_before_us = 0  # session time already run before the last reboot
        self._lost_at_last = 0
        self._estimators = None
        self._camera = None
        self._sending = True
        self._stop_signal: int | None = None
        self._recording_error: RecordingError | None = None
        self._streaming_since: float | None = None  # host clock of the last START
        # device sample counter across reboots (see SessionStats.device_samples_sent)
        self._sent_earlier_boots = 0
        self._status_sent = 0
        self._received_since_status = 0
        self._boot_rolled = False
        self.on_sample = on_sample
        rig = config.rig
        self._imu_topics = [f"/imu/{imu.name}" for imu in rig.imus]
        self._act_topics = [f"/actuator/{a.name}" for a in rig.actuators]
        self._accel_lsb = [imu.accel_lsb_mps2 for imu in rig.imus]
        self._gyro_lsb = [imu.gyro_lsb_dps for imu in rig.imus]
        # protocol 2.0: the sample arrays are sized by the rig (the handshake checked the
        # device's counts against it)
        self._no_imu = (0,) * (6 * len(rig.imus))
        self._all_imus_valid = imu_valid_mask(len(rig.imus))
        self._truth_pose_keys = [c.edge_name for c in rig.mechanism.pose_coordinates]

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
        self._estimators = _LiveEstimates(StreamingEstimator(self.config.rig, est_config), len(self.config.rig.imus))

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
        # Ctrl-C, SIGTERM and SIGHUP only set a flag, from the very start to the end of the
        # shutdown; the session stops at its next check (between start-up steps, or in the
        # streaming loop), so no exception ever lands in the middle of writing a record.
        previous = {}
        if threading.current_thread() is threading.main_thread():
            def _on_signal(signum, frame):
                self._stop_signal = signum
            for sig in STOP_SIGNALS:
                previous[sig] = signal.signal(sig, _on_signal)
        try:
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
            except (KeyboardInterrupt, _Terminate) as exc:
                signum = exc.args[0] if isinstance(exc, _Terminate) else signal.SIGINT
                when = "" if self._streaming_since is not None else " during start-up"
                self.stats.error = f"interrupted ({STOP_SIGNALS.get(signum, signum)}){when}"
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
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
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
        if self._stop_signal is not None:
            raise _Terminate(self._stop_signal)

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
            self.stats.device_samples_sent = (self._sent_earlier_boots + self._status_sent
                                              + self._received_since_status)
            self.stats.device_count_note = "the device's count as last known: the link was lost"
            raise SessionError(
                f"device link lost after {self.stats.samples} samples ({self.stats.device_elapsed_s:.2f} s): {exc}; "
                f"the recording {cfg.out} holds everything received up to the fault"
            ) from None
        self._finish_streaming()

    def _record_remaining(self) -> None:
        """After the link is lost: record every frame already received, sending nothing more."""
        self._sending = False
        while True:
            try:
                item = self.client.frames.get_nowait()
            except queue.Empty:
                return
            if not isinstance(item, BaseException):
                self._handle(item)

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
            status = c.status()
            self._record_status(status, time.time_ns())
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
                if self._t0_us is not None and self.stats.last_t_us is not None:
                    if self.stats.last_t_us - self._t0_us >= duration_us:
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
            self._device_rebooted()
            # the device clock restarted: session time continues from where it was
            if self._t0_us is not None and self.stats.last_t_us is not None:
                self._elapsed_before_us = self.stats.last_t_us - self._t0_us
            self._unwrap = U32Unwrap()
            self._t0_us = None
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
            self._handle(item)
            n += 1
            if n >= limit:
                return n
            try:
                item = self.client.frames.get_nowait()
            except queue.Empty:
                return n

    def _handle(self, frame: ReceivedFrame) -> None:
        msg = frame.msg
        if isinstance(msg, SAMPLE_TYPES):
            self._handle_sample(frame)
        elif isinstance(msg, m.SimTruth):
            t = self._unwrap_peek(msg.t_us)
            n = _json_number
            p, lm, a = msg.pose, msg.length_mm, msg.angle_deg
            pose = ",".join(f'"{k}":{n(finite_or_none(v))}' for k, v in zip(self._truth_pose_keys, p))
            self.recorder.write_json("/sim/truth", (
                f'{{"t_us":{t},{pose},'
                f'"length_mm":[{",".join(n(finite_or_none(v)) for v in lm)}],'
                f'"angle_deg":[{",".join(n(finite_or_none(v)) for v in a)}]}}').encode(), frame.t_host_ns, t * 1000)
            self.stats.sim_truth += 1
            if self._camera is not None:
                self._camera.on_truth(t, msg.pose)
        elif isinstance(msg, m.Status):
            self._record_status(msg, frame.t_host_ns)
        elif isinstance(msg, m.Log):
            self.recorder.write("/device/log", {"level": msg.level, "text": bytes(msg.text).decode("utf-8", "replace")},
                                frame.t_host_ns)
        elif isinstance(msg, m.Info):
            self.recorder.write("/device/info", {"fields": info_fields(msg)}, frame.t_host_ns)
        elif isinstance(msg, m.Onboard):
            t = self._unwrap_peek(msg.t_us)
            self.recorder.write("/device/onboard", {
                "t_us": t, "work_mode": msg.work_mode, "angle_deg": [finite_or_none(v) for v in msg.angle_deg],
                "pose": [finite_or_none(v) for v in msg.pose], "compute_us": msg.compute_us,
            }, frame.t_host_ns, t * 1000)
        elif isinstance(msg, m.Nack):
            self.recorder.write("/device/log", {"level": 2, "text": (
                f"host: NACK for message 0x{msg.acked_id:02x} seq {msg.acked_seq}, reason {msg.reason}")},
                frame.t_host_ns)

    def _record_status(self, status: m.Status, t_ns: int) -> None:
        fields_ = message_fields(status)
        if status.samples_sent < self._status_sent:  # a STATUS of a new boot, before the host saw the reboot
            self._device_rebooted()
            self._boot_rolled = True
        self._status_sent = status.samples_sent
        self._received_since_status = 0
        self.stats.device_samples_sent = self._sent_earlier_boots + status.samples_sent
        self.stats.device_status = {k: v for k, v in fields_.items() if k != "uptime_us"}
        self.recorder.write("/device/status", {"device": fields_, "host": self.client.counters.as_dict()}, t_ns)

    def _device_rebooted(self) -> None:
        """The device's counters restart: what it sent in the boot that ended is at least its last
        STATUS count plus the samples received after that STATUS (frames are in order)."""
        if self._boot_rolled:  # already done when a STATUS of the new boot arrived first
            self._boot_rolled = False
            return
        self._sent_earlier_boots += self._status_sent + self._received_since_status
        self._status_sent = 0
        self._received_since_status = 0
        self.stats.device_samples_sent = self._sent_earlier_boots

    def _unwrap_peek(self, raw: int) -> int:
        return self._unwrap.peek(raw)

    def _handle_sample(self, frame: ReceivedFrame) -> None:
        msg = frame.msg
        rec = self.recorder
        st = self.stats
        t_us = self._unwrap(msg.t_us)
        t_ns = frame.t_host_ns
        pub = t_us * 1000
        now = time.monotonic()
        st.last_sample_wall = now
        if st.first_sample_wall is None:
            st.first_sample_wall = now
        if st.last_t_us is not None and self._t0_us is not None and frame.frames_lost == self._lost_at_last:
            dt = t_us - st.last_t_us
            if dt > 0:  # consecutive samples, nothing lost between them
                st.dt_sum_us += dt
                st.dt_count += 1
        self._lost_at_last = frame.frames_lost
        if self._t0_us is None:  # first sample, or first after a reboot
            self._t0_us = st.first_t_us = t_us - self._elapsed_before_us
            self._next_setpoint_us = t_us
            self._next_status_us = t_us + STATUS_PERIOD_US
        st.last_t_us = t_us
        st.samples += 1
        self._received_since_status += 1
        # SAMPLE_POTS (a stream that reads no IMU) is recorded as a SAMPLE with zero IMU registers
        # and its IMU valid bits clear, as PROTOCOL.md says receivers treat it; no /imu/* messages.
        has_imu = type(msg) is m.Sample
        state = msg.state if has_imu else msg.state & ~IMU_VALID_BITS
        if state & m.SampleState.OVERRUN:
            st.overruns_flagged += 1
        if state & m.SampleState.WATCHDOG:
            st.watchdog_samples += 1
        if state & self._all_imus_valid != self._all_imus_valid:
            st.invalid_imu_samples += 1
        # The per-sample topics are formatted directly (same JSON as json.dumps, checked by a
        # test): at 1 kHz they are ten messages a millisecond, and json.dumps costs 3x as much.
        write = rec.write_json
        imu = msg.imu if has_imu else self._no_imu
        write("/device/sample", (
            f'{{"t_us":{t_us},"t_device_us":{msg.t_us},"seq":{frame.seq},"imu":[{",".join(map(str, imu))}],'
            f'"pot":[{",".join(map(str, msg.pot))}],"drive":[{",".join(map(str, msg.drive))}],'
            f'"state":{state}}}').encode(), t_ns, pub)
        for i, topic in enumerate(self._imu_topics if has_imu else ()):
            a_lsb = self._accel_lsb[i]
            g_lsb = self._gyro_lsb[i]
            b = 6 * i
            write(topic, (
                f'{{"t_us":{t_us},"accel_mps2":[{imu[b] * a_lsb!r},{imu[b + 1] * a_lsb!r},{imu[b + 2] * a_lsb!r}],'
                f'"gyro_dps":[{imu[b + 3] * g_lsb!r},{imu[b + 4] * g_lsb!r},{imu[b + 5] * g_lsb!r}],'
                f'"valid":{"true" if state & (1 << i) else "false"}}}').encode(), t_ns, pub)
        lengths = pot_to_length_mm(self.config.rig, msg.pot).tolist()
        for k, topic in enumerate(self._act_topics):
            write(topic, (f'{{"t_us":{t_us},"pot_raw":{msg.pot[k]},"length_mm":{lengths[k]!r},'
                          f'"drive":{msg.drive[k]}}}').encode(), t_ns, pub)
        if self._estimators is not None:
            for est in self._estimators.update(t_us, msg):
                write("/estimate/live", (
                    f'{{"t_us":{t_us},"method":"{est["method"]}","x_mm":{_json_number(est["x_mm"])},'
                    f'"y_mm":{_json_number(est["y_mm"])},"gamma_deg":{_json_number(est["gamma_deg"])}}}').encode(),
                    t_ns, pub)
                st.estimates += 1
        # setpoints and status requests follow the device clock
        if self.on_sample is not None:
            self.on_sample(st)
        if not self._sending:
            return
        if t_us >= self._next_setpoint_us:
            t_traj = (t_us - self._t0_us) * 1e-6 + SETPOINT_LEAD_S
            self.client.set_targets(self.config.trajectory.lengths_at(t_traj))
            st.setpoints += 1
            self._next_setpoint_us += SETPOINT_PERIOD_US
            if self._next_setpoint_us <= t_us:
                self._next_setpoint_us = t_us + SETPOINT_PERIOD_US
        if t_us >= self._next_status_us:
            self.client.send(m.GetStatus())
            self._next_status_us += STATUS_PERIOD_US


# the camera feed's old name, which tests of the render workers use
_SyntheticCameraFeed = SyntheticCameraFeed


def run_session(config: SessionConfig, *, progress: bool = True) -> SessionStats:
    return SessionRunner(config, progress=progress).run()
