"""Device client: talks to the bench controller (hardware, the emulator or the virtual board).

    client = DeviceClient("/dev/ttyACM0", on_wire=recorder_callback)
    client.connect()                  # optional: open the port only (fails early, reads nothing)
    info = client.open()              # PING, then GET_INFO; refuses an incompatible device
    client.configure(period_us=5000, watchdog_ms=500)
    client.start()
    frame = client.frames.get()       # every decoded frame, in order, with its host time
    client.set_targets([200.0, 220.0, 210.0])
    client.close()

A reader thread reads the port continuously (nothing is dropped between reads), hands every
byte chunk to `on_wire("rx", data, t_ns)` before decoding it, and decodes with firmware_proto's
StreamDecoder, whose per-class error counters it exposes. Sequence numbers of received frames
give the frames lost in gaps; a new boot id (checked when the sequence jumps backwards)
counts a reboot. Commands request an ACK and are retried a bounded number of times. A
heartbeat thread sends PING regularly, which feeds the device watchdog.

Neither thread ever ends in a traceback: a lost port, or an `on_wire` callback that raises a
HilError (a recording that cannot be written), becomes `client.error` and is put on `frames`,
so the one thread that consumes frames sees it as one error.
"""

from __future__ import annotations

import queue
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, NamedTuple

from firmware_proto import FLAG_ACK_REQUESTED, PROTO_MAJOR, SCHEMA_HASH, StreamDecoder, encode_frame
from firmware_proto import messages as m
from hil.errors import HilError
from hil.host.transport import Transport, TransportError

WireCallback = Callable[[str, bytes, int], None]
NACK_REASONS = {1: "unknown id", 2: "bad length", 3: "bad value", 4: "busy (streaming)", 5: "incompatible flags"}


class DeviceError(HilError):
    """The device misbehaved or refused; the message says which command or field."""


class IncompatibleDevice(DeviceError):
    """Protocol major version or schema hash differ between host and device."""


class CommandTimeout(DeviceError):
    pass


class DeviceDisconnected(DeviceError):
    pass


class ReceivedFrame(NamedTuple):
    msg: Any
    seq: int
    flags: int
    t_host_ns: int
    frames_lost: int = 0  # the link's cumulative frames_lost when this frame arrived

@dataclass
class LinkCounters:
    """Host-side accounting of the device-to-host stream."""

    frames_lost: int = 0  # sum of sequence gaps
    gaps: int = 0  # number of sequence gaps
    reboots: int = 0
    commands_sent: int = 0
    command_retries: int = 0
    nacks: int = 0
    heartbeats: int = 0
    last_rtt_us: float | None = None
    decoder: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {
            "frames_lost": self.frames_lost, "gaps": self.gaps, "reboots": self.reboots,
            "commands_sent": self.commands_sent, "command_retries": self.command_retries,
            "nacks": self.nacks, "heartbeats": self.heartbeats, "last_rtt_us": self.last_rtt_us,
            "decoder": dict(self.decoder),
        }


def info_rig_id(info: m.Info) -> str:
    return bytes(info.rig_id).rstrip(b"\0").decode("ascii", errors="replace")


def info_fields(info: m.Info) -> dict[str, Any]:
    return {
        "proto_major": info.proto_major, "proto_minor": info.proto_minor,
        "schema_hash": f"0x{info.schema_hash:08x}",
        "fw_version": ".".join(str(v) for v in info.fw_version),
        "boot_id": f"0x{info.boot_id:08x}", "rig_id": info_rig_id(info),
        "imu_count": info.imu_count, "act_count": info.act_count,
        "sensor_mask": info.sensor_mask, "device_kind": info.device_kind,
        "min_period_us": info.min_period_us,
    }


def rig_label(rig) -> str:
    """The rig as a user names it: its file's stem (`stewart_6ups_bench`), else its rig id."""
    path = getattr(rig, "source_path", None)
    return Path(path).stem if path else rig.rig_id


def check_counts(port: str, info: m.Info, rig) -> None:
    """Protocol 2.0 sizes SAMPLE, SAMPLE_POTS and SET_TARGETS by the device's IMU and
    actuator counts (INFO); a device built or started for another rig is refused."""
    want = (len(rig.imus), len(rig.actuators))
    if (info.imu_count, info.act_count) != want:
        raise IncompatibleDevice(
            f"{port}: device reports {info.imu_count} IMUs and {info.act_count} actuators; "
            f"the rig {rig_label(rig)} has {want[0]} and {want[1]}"
        )


class DeviceClient:
    def __init__(self, port: str, *, on_wire: WireCallback | None = None, command_timeout_s: float = 0.3,
                 retries: int = 3, heartbeat_s: float = 0.1, baudrate: int | None = None, rig=None):
        self.port = port
        self.rig = rig  # when given, the handshake refuses a device whose IMU or actuator count differs
        self.on_wire = on_wire
        self.command_timeout_s = command_timeout_s
        self.retries = retries
        self.heartbeat_s = heartbeat_s
        self._baudrate = baudrate
        self.transport: Transport | None = None
        self.decoder = StreamDecoder()
        self.frames: queue.Queue[ReceivedFrame | BaseException] = queue.Queue()
        self.counters = LinkCounters()
        self.info: m.Info | None = None
        self.error: BaseException | None = None
        self._tx_seq = 0
        self._send_lock = threading.RLock()
        self._waiters: dict[tuple[int, int], list] = {}
        self._reply_waiters: dict[int, list[list]] = {}
        self._waiter_lock = threading.Lock()
        self._expected_seq: int | None = None
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None
        self._heartbeat: threading.Thread | None = None
        self._reboot_suspected = threading.Event()
        self._closed = False

    # --- lifecycle -------------------------------------------------------------------

    def connect(self) -> None:
        """Open the port (TransportError if it cannot be), without reading from it yet."""
        if self.transport is None:
            kwargs = {} if self._baudrate is None else {"baudrate": self._baudrate}
            self.transport = Transport(self.port, **kwargs)

    def open(self) -> m.Info:
        try:
            self.connect()
            self._reader = threading.Thread(target=self._read_loop, name="device-reader", daemon=True)
            self._reader.start()
            return self.handshake()
        except BaseException:
            self.close()
            raise

    def handshake(self) -> m.Info:
        self.ping()
        info = self.query(m.GetInfo(), m.Info)
        if info.proto_major != PROTO_MAJOR:
            raise IncompatibleDevice(
                f"{self.port}: device speaks protocol {info.proto_major}.{info.proto_minor}, "
                f"this host speaks {PROTO_MAJOR}.x; update the firmware or the host software"
            )
        if info.schema_hash != SCHEMA_HASH:
            raise IncompatibleDevice(
                f"{self.port}: device message schema hash 0x{info.schema_hash:08x} differs from the host's "
                f"0x{SCHEMA_HASH:08x} (firmware built from other message definitions); rebuild and reflash"
            )
        if self.rig is not None:
            check_counts(self.port, info, self.rig)
        self.info = info
        return info

    def start_heartbeat(self) -> None:
        if self._heartbeat is None:
            self._heartbeat = threading.Thread(target=self._heartbeat_loop, name="device-heartbeat", daemon=True)
            self._heartbeat.start()

    def close(self) -> None:
        # The heartbeat may be inside send(), even waiting for room in a full port buffer: it is
        # stopped and joined first, and the port is closed under the send lock, so no write ever
        # meets a port closing under it (pyserial then fails with TypeError on the dropped fd).
        self._stop.set()
        me = threading.current_thread()
        if self._heartbeat is not None and self._heartbeat is not me:
            self._heartbeat.join(timeout=5.0)
        with self._send_lock:
            self._closed = True
            if self.transport is not None:
                self.transport.close()
        if self._reader is not None and self._reader is not me:
            self._reader.join(timeout=2.0)

    def __enter__(self) -> DeviceClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- sending ---------------------------------------------------------------------

    def send(self, msg, flags: int = 0) -> int:
        """Send one frame; returns its sequence number."""
        if self.error is not None:
            raise DeviceDisconnected(str(self.error))
        with self._send_lock:
            if self._closed or self.transport is None:
                state = "closed" if self._closed else "not open"
                raise DeviceError(f"{self.port}: cannot send {msg.NAME}: the client is {state}")
            seq = self._tx_seq
            self._tx_seq = (seq + 1) & 0xFFFF
            frame = encode_frame(msg, seq, flags)
            if self.on_wire is not None:
                self.on_wire("tx", frame, time.time_ns())
            try:
                self.transport.write(frame)
            except TransportError as exc:
                self._fail(DeviceDisconnected(str(exc)))
                raise DeviceDisconnected(str(exc)) from exc
        return seq

    def command(self, msg) -> None:
        """Send with ACK requested; wait for ACK, retrying on timeout. NACK raises."""
        last = None
        for attempt in range(self.retries + 1):
            slot: list = [threading.Event(), None]
            with self._send_lock:  # reentrant: the waiter is keyed by the seq send() will use
                with self._waiter_lock:
                    self._waiters[(msg.MSG_ID, self._tx_seq)] = slot
                sent_seq = self.send(msg, FLAG_ACK_REQUESTED)
            self.counters.commands_sent += 1
            ok = slot[0].wait(self.command_timeout_s)
            with self._waiter_lock:
                self._waiters.pop((msg.MSG_ID, sent_seq), None)
            if self.error is not None:
                raise DeviceDisconnected(str(self.error))
            if ok:
                reply = slot[1]
                if isinstance(reply, m.Nack):
                    self.counters.nacks += 1
                    reason = NACK_REASONS.get(reply.reason, f"reason {reply.reason}")
                    raise DeviceError(f"{self.port}: device refused {msg.NAME} {_brief(msg)}: {reason}")
                return
            last = attempt
            self.counters.command_retries += 1
        raise CommandTimeout(
            f"{self.port}: no ACK for {msg.NAME} after {last + 1} attempts of {self.command_timeout_s:.2f} s"
        )

    def query(self, msg, reply_type: type, *, timeout_s: float | None = None):
        """Send `msg` and return the first `reply_type` frame that follows, with retries, each
        attempt waiting `timeout_s` (default `command_timeout_s`)."""
        wait_s = self.command_timeout_s if timeout_s is None else timeout_s
        for _ in range(self.retries + 1):
            slot: list = [threading.Event(), None]
            with self._waiter_lock:
                self._reply_waiters.setdefault(reply_type.MSG_ID, []).append(slot)
            self.send(msg)
            ok = slot[0].wait(wait_s)
            with self._waiter_lock:
                lst = self._reply_waiters.get(reply_type.MSG_ID, [])
                if slot in lst:
                    lst.remove(slot)
            if self.error is not None:
                raise DeviceDisconnected(str(self.error))
            if ok:
                return slot[1]
            self.counters.command_retries += 1
        raise CommandTimeout(
            f"{self.port}: no {reply_type.NAME} answer to {msg.NAME} after {self.retries + 1} attempts "
            f"of {wait_s:.2f} s (is a bench controller on this port?)"
        )

    def ping(self) -> m.Pong:
        return self.query(m.Ping(host_time_us=int(time.monotonic() * 1e6) & 0xFFFFFFFF), m.Pong)

    def configure(self, period_us: int, *, sensor_mask: int | None = None, work_mode: int = 4,
                  watchdog_ms: int = 500) -> None:
        """sensor_mask None: every sensor the device reported present (INFO.sensor_mask)."""
        if sensor_mask is None:
            sensor_mask = self.info.sensor_mask if self.info is not None else int(m.SensorMask.IMUS | m.SensorMask.POTS)
        self.command(m.Configure(period_us=period_us, sensor_mask=sensor_mask, work_mode=work_mode,
                                 watchdog_ms=watchdog_ms))

    def start(self) -> None:
        self.command(m.Start())

    def stop(self) -> None:
        self.command(m.Stop())

    def status(self, *, timeout_s: float | None = None) -> m.Status:
        return self.query(m.GetStatus(), m.Status, timeout_s=timeout_s)

    def set_targets(self, lengths_mm, *, wait_ack: bool = False) -> int | None:
        msg = m.SetTargets(length_um=tuple(int(round(v * 1000.0)) for v in lengths_mm))
        if wait_ack:
            self.command(msg)
            return None
        return self.send(msg, FLAG_ACK_REQUESTED)

    def check_reboot(self) -> bool:
        """After a backwards sequence jump: ask INFO and count a reboot if the boot id changed."""
        if not self._reboot_suspected.is_set():
            return False
        self._reboot_suspected.clear()
        info = self.query(m.GetInfo(), m.Info)
        rebooted = self.info is not None and info.boot_id != self.info.boot_id
        self.info = info
        if rebooted:
            self.counters.reboots += 1
        return rebooted

    @property
    def reboot_suspected(self) -> bool:
        return self._reboot_suspected.is_set()

    # --- receiving -------------------------------------------------------------------

    def _fail(self, exc: BaseException) -> None:
        if self.error is None:
            self.error = exc
            self.frames.put(exc)
            with self._waiter_lock:
                for slot in self._waiters.values():
                    slot[0].set()
                for lst in self._reply_waiters.values():
                    for slot in lst:
                        slot[0].set()

    def _read_loop(self) -> None:
        transport = self.transport
        decoder = self.decoder
        while not self._stop.is_set():
            try:
                data = transport.read()
            except TransportError as exc:
                if not self._stop.is_set():
                    self._fail(DeviceDisconnected(str(exc)))
                return
            if not data:
                continue
            t_ns = time.time_ns()
            if self.on_wire is not None:
                try:
                    self.on_wire("rx", data, t_ns)
                except HilError as exc:
                    self._fail(exc)
                    return
            for frame in decoder.feed(data):
                self._account_seq(frame.seq, frame.msg)
                self._dispatch(frame.msg, frame.seq)
                self.frames.put(ReceivedFrame(frame.msg, frame.seq, frame.flags, t_ns, self.counters.frames_lost))
            self.counters.decoder = decoder.counters.as_dict()

    def _account_seq(self, seq: int, msg) -> None:
        expected = self._expected_seq
        self._expected_seq = (seq + 1) & 0xFFFF
        if expected is None or seq == expected:
            return
        gap = (seq - expected) & 0xFFFF
        if gap >= 0x8000 or (seq < 4 and isinstance(msg, m.Log)):
            # backwards: the device restarted its counter (a reboot) or frames were reordered
            self._reboot_suspected.set()
            return
        self.counters.gaps += 1
        self.counters.frames_lost += gap

    def _dispatch(self, msg, seq: int) -> None:
        if isinstance(msg, (m.Ack, m.Nack)):
            with self._waiter_lock:
                slot = self._waiters.get((msg.acked_id, msg.acked_seq))
            if slot is not None:
                slot[1] = msg
                slot[0].set()
            elif isinstance(msg, m.Nack):
                self.counters.nacks += 1
            return
        if isinstance(msg, m.Pong):
            now = int(time.monotonic() * 1e6) & 0xFFFFFFFF
            self.counters.last_rtt_us = float((now - msg.host_time_us) & 0xFFFFFFFF)
        waiters = self._reply_waiters.get(msg.MSG_ID)
        if waiters:
            with self._waiter_lock:
                if waiters:
                    slot = waiters.pop(0)
                    slot[1] = msg
                    slot[0].set()

    def _heartbeat_loop(self) -> None:
        while not self._stop.wait(self.heartbeat_s):
            try:
                self.send(m.Ping(host_time_us=int(time.monotonic() * 1e6) & 0xFFFFFFFF))
                self.counters.heartbeats += 1
            except DeviceError:
                return
            except HilError as exc:  # from on_wire: the session loop reports it
                self._fail(exc)
                return


def _brief(msg) -> str:
    return "(" + ", ".join(f"{name}={getattr(msg, name)}" for name, _, _ in msg.FIELDS) + ")"
