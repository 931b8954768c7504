"""Crash-safe MCAP recording of bench sessions, and salvage of interrupted files.

Every message is JSON with a jsonschema schema (`TOPIC_SCHEMAS`, the one description of the
recording layout that `hil.host.replay` reads), so Foxglove can plot a file and any MCAP reader can
verify it. Camera frames use Foxglove's well-known `foxglove.CompressedImage` schema.

Crash safety: a `Recorder` writes to `FILE.mcap.part`, created exclusively and held with an
flock while recording, so a second recorder to the same name fails at once and a leftover
`.part` is never truncated. Chunks are closed and flushed to the operating system at least every
`flush_interval_s`, so a killed process loses at most that much. `close()` (called on a normal
end, on Ctrl-C and on SIGTERM through the context manager) writes the summary and renames the
file to `FILE.mcap`; an existing `FILE.mcap` is refused unless `force`, and then kept as
`FILE.mcap.bak` until the new recording is complete. A write error (a full disk) stops the
recording and keeps the `.part` for `hil recover` (`hil.host.recovery`).

Integrity: every metadata record carries `sha256`, a digest of its other keys and values
(`metadata_digest`), which replay verifies before it trusts the rig text or the configuration.

Log time is host time in ns; publish time is the device time in ns where there is one.
"""

from __future__ import annotations

import base64
import errno
import fcntl
import hashlib
import json
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from mcap.writer import CompressionType

from hil import __version__
from hil.errors import HilError
from hil.host.mcap_writer import compact_writer
from hil.host.outputs import check_output_file

PART_SUFFIX = ".part"
BACKUP_SUFFIX = ".bak"
SAMPLE_TOPIC = "/device/sample"  # a recording with none of these holds no session data
DIGEST_KEY = "sha256"
IMU_TOPICS = ("/imu/leg1", "/imu/leg2", "/imu/leg3", "/imu/platform")
ACTUATOR_TOPICS = ("/actuator/leg1", "/actuator/leg2", "/actuator/leg3")


class RecordingError(HilError):
    """A recording cannot be written or recovered; the message names the file."""


def _obj(properties: dict[str, Any], required: list[str] | None = None) -> dict[str, Any]:
    return {
        "type": "object",
        "properties": properties,
        "required": list(properties) if required is None else required,
    }


_INT = {"type": "integer"}
_NUM = {"type": ["number", "null"]}  # null: NaN has no JSON form; see `finite_or_none`
_STR = {"type": "string"}
_BOOL = {"type": "boolean"}


def _arr(item: dict[str, Any], n: int) -> dict[str, Any]:
    return {"type": "array", "items": item, "minItems": n, "maxItems": n}


def _sized(item: dict[str, Any], count: str) -> dict[str, Any]:
    """An array whose length is the rig's (protocol 2.0: the wire's counts follow the rig);
    `count` says which: the session's rig_source metadata gives its value."""
    return {"type": "array", "items": item, "description": f"{count} values (from the rig)"}


# the pose keys of every kind (each kind's pose coordinates with their edge units)
_POSE_KEYS = {k: _NUM for k in ("x_mm", "y_mm", "z_mm", "gamma_deg", "roll_deg", "pitch_deg", "yaw_deg")}


_WIRE = _obj({"data_b64": {"type": "string", "contentEncoding": "base64"}})
_IMU = _obj({"t_us": _INT, "accel_mps2": _arr(_NUM, 3), "gyro_dps": _arr(_NUM, 3), "valid": _BOOL})
_ACTUATOR = _obj({"t_us": _INT, "pot_raw": _INT, "length_mm": _NUM, "drive": _INT})

# Schema name -> (jsonschema, topics using it). Names are what Foxglove shows as the type.
TOPIC_SCHEMAS: dict[str, tuple[dict[str, Any], tuple[str, ...]]] = {
    "hil.WireBytes": (_WIRE, ("/wire/rx", "/wire/tx")),
    "hil.DeviceSample": (
        _obj({
            "t_us": _INT, "t_device_us": _INT, "seq": _INT, "imu": _sized(_INT, "6 per IMU"),
            "pot": _sized(_INT, "one per actuator"), "drive": _sized(_INT, "one per actuator"), "state": _INT,
        }),
        ("/device/sample",),
    ),
    "hil.ImuSample": (_IMU, IMU_TOPICS),
    "hil.ActuatorSample": (_ACTUATOR, ACTUATOR_TOPICS),
    "hil.DeviceCommand": (
        _obj({"seq": _INT, "name": _STR, "fields": {"type": "object"}, "result": _STR}),
        ("/device/command",),
    ),
    "hil.DeviceStatus": (
        _obj({"device": {"type": "object"}, "host": {"type": "object"}}), ("/device/status",),
    ),
    "hil.DeviceInfo": (_obj({"fields": {"type": "object"}}), ("/device/info",)),
    "hil.DeviceLog": (_obj({"level": _INT, "text": _STR}), ("/device/log",)),
    "hil.Onboard": (
        _obj({
            "t_us": _INT, "work_mode": _INT, "angle_deg": _sized(_NUM, "one per body angle"),
            "pose": _sized(_NUM, "one per pose coordinate"), "compute_us": _INT,
        }),
        ("/device/onboard",),
    ),
    "hil.SimTruth": (
        _obj({
            "t_us": _INT, **_POSE_KEYS,
            "length_mm": _sized(_NUM, "one per actuator"), "angle_deg": _sized(_NUM, "one per body angle"),
        }, ["t_us", "length_mm", "angle_deg"]),  # and the pose keys of the rig's kind
        ("/sim/truth",),
    ),
    # SIM_DYNAMICS of an emulated bench whose plant has a force limit: per actuator the force (N,
    # a prismatic leg) or torque (N·m, a rotary crank: the kind's actuator type, as the rig's
    # limit) the motion needed and the one it got; `saturated` the Saturation bits (bit k:
    # actuator k+1 held at ±limit)
    "hil.SimDynamics": (
        _obj({
            "t_us": _INT, "force_needed": _sized(_NUM, "one per actuator"),
            "force_got": _sized(_NUM, "one per actuator"), "saturated": _INT,
        }),
        ("/sim/dynamics",),
    ),
    # SIM_BASE of an emulated bench on a moving base (`--disturbance uav`): the mount's world
    # roll, pitch, yaw (ZYX, deg) and position (mm), and the platform's world roll, pitch, yaw
    "hil.SimBase": (
        _obj({
            "t_us": _INT, "base_rpy_deg": _sized(_NUM, "roll, pitch, yaw"),
            "base_mm": _sized(_NUM, "x, y, z"), "platform_rpy_deg": _sized(_NUM, "roll, pitch, yaw"),
        }),
        ("/sim/base",),
    ),
    "hil.PoseEstimate": (
        # status: the estimator's hil.core.estimation.chain STATUS_* bits for this method (NR: not
        # converged, lengths out of range); absent in recordings made before issue 15.
        # residual_mm: NR only, its length residual after its last iteration (max over actuators
        # of |L(pose) - l|, mm; null for an invalid count); absent before issue 15's item 8
        _obj({"t_us": _INT, "method": _STR, "x_mm": _NUM, "y_mm": _NUM, "gamma_deg": _NUM, "status": _INT,
              "residual_mm": _NUM},
             ["t_us", "method", "x_mm", "y_mm", "gamma_deg"]),
        ("/estimate/live",),
    ),
    # the actuator targets the host sent (SET_TARGETS), at the device time of the sample that
    # triggered them; /wire/tx holds the same bytes, this is them decoded for plots and the live view
    "hil.Setpoint": (
        _obj({"t_us": _INT, "target_mm": _sized(_NUM, "one per actuator")}),
        ("/setpoint",),
    ),
    # the stabiliser's state after each of its setpoints (hil.host.stabilizer): the device time
    # it predicted for, the base's and the platform's harmonic amplitudes (deg, [roll, pitch] x
    # order), the trim, and the cumulative counts of setpoints clipped to stroke or speed
    "hil.Stabilizer": (
        _obj({
            "t_us": _INT, "apply_us": _INT, "mode": _STR, "active": {"type": "boolean"},
            "base_roll_deg": _NUM, "base_pitch_deg": _NUM, "base_line_deg": {"type": "array"},
            "platform_line_deg": {"type": "array"}, "trim_gain": {"type": "array"},
            "trim_phase_deg": {"type": "array"}, "stroke_clips": _INT, "speed_clips": _INT, "setpoints": _INT,
            "trim_resets": _INT,
        }, ["t_us", "apply_us", "mode", "active", "stroke_clips", "speed_clips", "setpoints"]),
        ("/stabilizer",),
    ),
    "foxglove.CompressedImage": (
        _obj(
            {
                "timestamp": _obj({"sec": _INT, "nsec": _INT}),
                "frame_id": _STR,
                "data": {"type": "string", "contentEncoding": "base64"},
                "format": _STR,
            }
        ),
        ("/camera/image",),
    ),
    "hil.CameraTruth": (
        _obj({"t_us": _INT, "frame": _INT, "points": {"type": "array"}}, ["t_us", "frame"]),
        ("/camera/truth",),
    ),
}

SCHEMA_OF_TOPIC: dict[str, str] = {
    topic: name for name, (_, topics) in TOPIC_SCHEMAS.items() for topic in topics
}
# Rigs name their IMUs and actuators; any /imu/NAME and /actuator/NAME use these schemas.
SCHEMA_OF_PREFIX = {"/imu/": "hil.ImuSample", "/actuator/": "hil.ActuatorSample"}


def schema_of_topic(topic: str) -> str | None:
    name = SCHEMA_OF_TOPIC.get(topic)
    if name is None:
        for prefix, schema in SCHEMA_OF_PREFIX.items():
            if topic.startswith(prefix) and len(topic) > len(prefix):
                return schema
    return name


def schema_data(schema_name: str) -> bytes:
    """The jsonschema text of a TOPIC_SCHEMAS entry as recorded (and served live by hil.host.live)."""
    return json.dumps({"title": schema_name, **TOPIC_SCHEMAS[schema_name][0]}).encode()


def finite_or_none(value: float) -> float | None:
    """JSON has no NaN; a missing value is recorded as null."""
    value = float(value)
    return value if value == value and abs(value) != float("inf") else None


def metadata_digest(name: str, values: dict[str, str]) -> str:
    """sha256 of a metadata record's canonical form: its name and its string map (without the
    digest itself), as sorted, compact UTF-8 JSON."""
    body = {k: v for k, v in values.items() if k != DIGEST_KEY}
    canonical = json.dumps({"name": name, "metadata": body}, sort_keys=True, separators=(",", ":"),
                           ensure_ascii=False)
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()


def check_metadata(name: str, values: dict[str, str]) -> str:
    """'ok', 'missing' (a recording made before the digests) or 'altered'."""
    recorded = values.get(DIGEST_KEY)
    if recorded is None:
        return "missing"
    return "ok" if recorded == metadata_digest(name, values) else "altered"


def part_path_of(path: Path) -> Path:
    return path.with_name(path.name + PART_SUFFIX)


def part_in_use(part: Path) -> bool:
    """True while another process holds the recorder's flock on `part`."""
    try:
        fd = os.open(part, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False
    finally:
        os.close(fd)  # closing releases a lock we may have taken
    return False


def _part_conflict(part: Path) -> RecordingError:
    if part_in_use(part):
        return RecordingError(f"{part}: another hil process is recording to it; give another --out")
    return RecordingError(f"{part}: left by an interrupted recording; salvage it first with "
                          f"`hil recover {part}` (or move it away)")


def check_recording_path(path: str | os.PathLike[str], *, force: bool = False) -> Path:
    """Everything a session's `--out` must pass before any device is opened: a usable folder,
    no existing recording unless `force`, no `.part` of another or an interrupted run."""
    path = Path(path)
    check_output_file(path, replace=force, hint=(
        f"give --force to replace it (the old file is kept as {path.name}{BACKUP_SUFFIX} "
        "until the new recording is complete)"))
    part = part_path_of(path)
    if os.path.lexists(part):
        raise _part_conflict(part)
    backup = path.with_name(path.name + BACKUP_SUFFIX)
    if force and path.exists() and os.path.lexists(backup):
        raise RecordingError(f"{backup}: the backup of an earlier --force run is still there; move it away first")
    return path


def _link_no_replace(src: Path, dst: Path) -> None:
    """Rename src to dst, failing (FileExistsError) rather than replacing a dst that appeared."""
    try:
        os.link(src, dst)
    except FileExistsError:
        raise
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EXDEV, errno.EMLINK):
            raise
        if os.path.lexists(dst):  # a file system without hard links: check, then rename
            raise FileExistsError(errno.EEXIST, "exists", str(dst)) from None
        os.rename(src, dst)
        return
    os.unlink(src)


class _FlushingFile:
    """File wrapper that hands every write to the operating system at once (no user-space
    buffer survives SIGKILL), while still supporting the tell() the MCAP writer needs.
    The file is created exclusively: an existing one is never truncated."""

    def __init__(self, path: Path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._pos = 0

    def lock(self) -> None:
        fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        self._pos += len(data)
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def fsync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            fd, self._fd = self._fd, -1
            os.close(fd)


class Recorder:
    """Writes one session. Thread-safe: the reader thread and the session loop both write.

    Usage::

        with Recorder("s.mcap") as rec:
            rec.write("/imu/leg1", {...}, log_time_ns=time.time_ns(), publish_time_ns=t_ns)
        # s.mcap exists now; until then only s.mcap.part did

    `force`: an existing `s.mcap` is renamed to `s.mcap.bak` and removed when the new recording
    is complete; if the new one holds no device sample (the session failed before streaming),
    the old file is put back and the empty new one discarded.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        force: bool = False,
        chunk_size: int = 256 * 1024,
        flush_interval_s: float = 0.5,
        compression: str = "zstd",
    ):
        self.path = check_recording_path(path, force=force)
        self.part_path = part_path_of(self.path)
        self.backup_path: Path | None = None
        try:
            self._file = _FlushingFile(self.part_path)
        except FileExistsError:
            raise _part_conflict(self.part_path) from None
        except OSError as exc:
            raise RecordingError(f"{self.part_path}: cannot create recording: {exc.strerror}") from None
        try:
            self._file.lock()
        except OSError:
            self._file.close()
            raise RecordingError(f"{self.part_path}: another hil process is recording to it; give another --out") from None
        self._lock = threading.Lock()
        self._failure: str | None = None
        self._closed = False
        kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        self._writer = compact_writer(self._file, chunk_size=chunk_size, compression=kind[compression])
        with self._lock, self._guard():
            self._writer.start(profile="", library=f"parallel-hil {__version__}")
        if force and self.path.exists():
            self.backup_path = self.path.with_name(self.path.name + BACKUP_SUFFIX)
            os.rename(self.path, self.backup_path)
        self._channels: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}
        self._flush_interval_s = flush_interval_s
        self._last_flush = time.monotonic()
        self.message_count = 0
        self.sample_count = 0
        self._listeners: list[Callable[[str, bytes, int, int], None]] = []

    def add_listener(self, listener: Callable[[str, bytes, int, int], None]) -> None:
        """`listener(topic, data, log_time_ns, publish_time_ns)` is called after every message
        is written (the live view's tee). It runs in the writing thread, so it must not block."""
        self._listeners.append(listener)

    # --- write errors ----------------------------------------------------------------

    def _guard(self):
        return _WriteGuard(self)

    def _fail(self, exc: OSError) -> RecordingError:
        """First write error: the file is kept as it is, every later write fails the same way."""
        if self._failure is None:
            reason = exc.strerror or str(exc)
            name = errno.errorcode.get(exc.errno, "") if exc.errno else ""
            self._failure = (
                f"{self.part_path}: cannot write the recording: {reason}{f' ({name})' if name else ''}; "
                f"the recording up to the last flushed chunk is kept and can be salvaged with "
                f"`hil recover {self.part_path}`")
            self._abandon()
        return RecordingError(self._failure)

    def _check_usable(self, topic: str) -> None:
        if self._failure is not None:
            raise RecordingError(self._failure)
        if self._closed:
            raise RecordingError(f"{self.path}: write to {topic} after close")

    def _abandon(self) -> None:
        """After a write error: release the file (and its lock), keep it, put a backup back."""
        self._closed = True
        try:
            self._file.close()
        except OSError:
            pass
        self._restore_backup()

    def _restore_backup(self) -> None:
        if self.backup_path is not None and not os.path.lexists(self.path):
            os.rename(self.backup_path, self.path)
            self.backup_path = None

    # --- writing ---------------------------------------------------------------------

    def _channel(self, topic: str) -> int:
        channel_id = self._channels.get(topic)
        if channel_id is not None:
            return channel_id
        schema_name = schema_of_topic(topic)
        if schema_name is None:
            raise RecordingError(f"{self.part_path}: no schema for topic {topic!r}")
        schema_id = self._schema_ids.get(schema_name)
        if schema_id is None:
            schema_id = self._writer.register_schema(schema_name, "jsonschema", schema_data(schema_name))
            self._schema_ids[schema_name] = schema_id
        channel_id = self._writer.register_channel(topic, "json", schema_id)
        self._channels[topic] = channel_id
        return channel_id

    def write(
        self, topic: str, message: dict[str, Any], log_time_ns: int, publish_time_ns: int | None = None
    ) -> None:
        self.write_json(topic, json.dumps(message, separators=(",", ":")).encode(), log_time_ns, publish_time_ns)

    def write_json(
        self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None
    ) -> None:
        if publish_time_ns is None:
            publish_time_ns = log_time_ns
        with self._lock:
            self._check_usable(topic)
            with self._guard():
                channel_id = self._channel(topic)
                self._writer.add_message(
                    channel_id,
                    log_time=log_time_ns,
                    data=data,
                    publish_time=publish_time_ns,
                    sequence=self.message_count & 0xFFFFFFFF,
                )
                self.message_count += 1
                if topic == SAMPLE_TOPIC:
                    self.sample_count += 1
                now = time.monotonic()
                if now - self._last_flush >= self._flush_interval_s:
                    self._writer.flush()
                    self._last_flush = now
        for listener in self._listeners:  # only what was recorded is offered, outside the lock
            listener(topic, data, log_time_ns, publish_time_ns)

    def write_wire(self, topic: str, data: bytes, log_time_ns: int) -> None:
        self.write(topic, {"data_b64": base64.b64encode(data).decode()}, log_time_ns)

    def metadata(self, name: str, values: dict[str, Any]) -> None:
        """MCAP metadata maps strings to strings; non-string values are stored as JSON. The record
        gets its digest (`sha256`) so that replay can tell an altered one."""
        data = {k: v if isinstance(v, str) else json.dumps(v) for k, v in values.items()}
        if DIGEST_KEY in data:
            raise RecordingError(f"{self.part_path}: metadata {name!r}: the key {DIGEST_KEY!r} is reserved")
        data[DIGEST_KEY] = metadata_digest(name, data)
        with self._lock:
            self._check_usable(f"metadata {name}")
            with self._guard():
                self._writer.add_metadata(name, data)

    def flush(self) -> None:
        with self._lock:
            self._check_usable("flush")
            with self._guard():
                self._writer.flush()
                self._last_flush = time.monotonic()

    def close(self) -> Path:
        """Finish the file and give it its final name. Idempotent. After a write error the
        `.part` stays as it is (the error was raised to the writer) and its path is returned."""
        with self._lock:
            if self._failure is not None:
                return self.part_path
            if self._closed:
                return self.path
            with self._guard():
                self._writer.finish()
                self._file.fsync()
            self._closed = True
            try:
                if self.backup_path is not None and self.sample_count == 0:
                    # the session never streamed: the old recording is worth more than this one
                    os.unlink(self.part_path)
                    self._restore_backup()
                    return self.path
                try:
                    _link_no_replace(self.part_path, self.path)
                except FileExistsError:
                    raise RecordingError(f"{self.path}: appeared during the recording and is not replaced; "
                                         f"the new recording is kept as {self.part_path}") from None
            finally:
                self._file.close()  # releases the lock only once the final name exists
            if self.backup_path is not None:
                os.unlink(self.backup_path)
                self.backup_path = None
        return self.path

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


class _WriteGuard:
    """Turns an OSError of the file (ENOSPC, EIO, ...) into the recorder's one RecordingError."""

    def __init__(self, recorder: Recorder):
        self._recorder = recorder

    def __enter__(self) -> None:
        return None

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc is not None and isinstance(exc, OSError):
            raise self._recorder._fail(exc) from None
        return False
