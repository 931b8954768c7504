"""Crash-safe MCAP recording of bench sessions, and salvage of interrupted files.

Every message is JSON with a jsonschema schema (`TOPIC_SCHEMAS`, the one description of the
recording layout that `hil.replay` reads), so Foxglove can plot a file and any MCAP reader can
verify it. Camera frames use Foxglove's well-known `foxglove.CompressedImage` schema.

Crash safety: a `Recorder` writes to `FILE.mcap.part`. Chunks are closed and flushed to the
operating system at least every `flush_interval_s`, so a killed process loses at most that much.
`close()` (called on a normal end, on Ctrl-C and on SIGTERM through the context manager) writes
the summary and renames the file to `FILE.mcap`. `recover(FILE.mcap.part)` reads an interrupted
file record by record, keeps everything up to the last complete chunk, and writes a finished
MCAP.

Log time is host time in ns; publish time is the device time in ns where there is one.
"""

from __future__ import annotations

import base64
import json
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from hil import __version__
from hil.errors import HilError

PART_SUFFIX = ".part"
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


_WIRE = _obj({"data_b64": {"type": "string", "contentEncoding": "base64"}})
_IMU = _obj({"t_us": _INT, "accel_mps2": _arr(_NUM, 3), "gyro_dps": _arr(_NUM, 3), "valid": _BOOL})
_ACTUATOR = _obj({"t_us": _INT, "pot_raw": _INT, "length_mm": _NUM, "drive": _INT})

# Schema name -> (jsonschema, topics using it). Names are what Foxglove shows as the type.
TOPIC_SCHEMAS: dict[str, tuple[dict[str, Any], tuple[str, ...]]] = {
    "hil.WireBytes": (_WIRE, ("/wire/rx", "/wire/tx")),
    "hil.DeviceSample": (
        _obj({
            "t_us": _INT, "t_device_us": _INT, "seq": _INT, "imu": _arr(_INT, 24),
            "pot": _arr(_INT, 3), "drive": _arr(_INT, 3), "state": _INT,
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
            "t_us": _INT, "work_mode": _INT, "angle_deg": _arr(_NUM, 4),
            "pose": _arr(_NUM, 3), "compute_us": _INT,
        }),
        ("/device/onboard",),
    ),
    "hil.SimTruth": (
        _obj({
            "t_us": _INT, "x_mm": _NUM, "y_mm": _NUM, "gamma_deg": _NUM,
            "length_mm": _arr(_NUM, 3), "angle_deg": _arr(_NUM, 4),
        }),
        ("/sim/truth",),
    ),
    "hil.PoseEstimate": (
        _obj({"t_us": _INT, "method": _STR, "x_mm": _NUM, "y_mm": _NUM, "gamma_deg": _NUM}),
        ("/estimate/live",),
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


def finite_or_none(value: float) -> float | None:
    """JSON has no NaN; a missing value is recorded as null."""
    value = float(value)
    return value if value == value and abs(value) != float("inf") else None


class _FlushingFile:
    """File wrapper that hands every write to the operating system at once (no user-space
    buffer survives SIGKILL), while still supporting the tell() the MCAP writer needs."""

    def __init__(self, path: Path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = 0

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
        os.close(self._fd)


class Recorder:
    """Writes one session. Thread-safe: the reader thread and the session loop both write.

    Usage::

        with Recorder("s.mcap") as rec:
            rec.write("/imu/leg1", {...}, log_time_ns=time.time_ns(), publish_time_ns=t_ns)
        # s.mcap exists now; until then only s.mcap.part did
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        chunk_size: int = 256 * 1024,
        flush_interval_s: float = 0.5,
        compression: str = "zstd",
    ):
        self.path = Path(path)
        self.part_path = self.path.with_name(self.path.name + PART_SUFFIX)
        try:
            self._file = _FlushingFile(self.part_path)
        except OSError as exc:
            raise RecordingError(f"{self.part_path}: cannot create recording: {exc}") from exc
        kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=kind[compression])
        self._writer.start(profile="", library=f"parallel-hil {__version__}")
        self._lock = threading.Lock()
        self._channels: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}
        self._flush_interval_s = flush_interval_s
        self._last_flush = time.monotonic()
        self._closed = False
        self.message_count = 0

    def _channel(self, topic: str) -> int:
        channel_id = self._channels.get(topic)
        if channel_id is not None:
            return channel_id
        schema_name = schema_of_topic(topic)
        if schema_name is None:
            raise RecordingError(f"{self.part_path}: no schema for topic {topic!r}")
        schema_id = self._schema_ids.get(schema_name)
        if schema_id is None:
            schema = TOPIC_SCHEMAS[schema_name][0]
            schema_id = self._writer.register_schema(
                schema_name, "jsonschema", json.dumps({"title": schema_name, **schema}).encode()
            )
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
        with self._lock:
            if self._closed:
                raise RecordingError(f"{self.path}: write to {topic} after close")
            channel_id = self._channel(topic)
            self._writer.add_message(
                channel_id,
                log_time=log_time_ns,
                data=data,
                publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
                sequence=self.message_count & 0xFFFFFFFF,
            )
            self.message_count += 1
            now = time.monotonic()
            if now - self._last_flush >= self._flush_interval_s:
                self._writer.flush()
                self._last_flush = now

    def write_wire(self, topic: str, data: bytes, log_time_ns: int) -> None:
        self.write(topic, {"data_b64": base64.b64encode(data).decode()}, log_time_ns)

    def metadata(self, name: str, values: dict[str, Any]) -> None:
        """MCAP metadata maps strings to strings; non-string values are stored as JSON."""
        data = {k: v if isinstance(v, str) else json.dumps(v) for k, v in values.items()}
        with self._lock:
            self._writer.add_metadata(name, data)

    def flush(self) -> None:
        with self._lock:
            self._writer.flush()
            self._last_flush = time.monotonic()

    def close(self) -> Path:
        """Finish the file and give it its final name. Idempotent."""
        with self._lock:
            if self._closed:
                return self.path
            self._closed = True
            self._writer.finish()
            self._file.fsync()
            self._file.close()
            os.replace(self.part_path, self.path)
        return self.path

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


@dataclass
class RecoverReport:
    source: Path
    output: Path
    messages: int = 0
    chunks: int = 0
    metadata: int = 0
    bytes_salvaged: int = 0
    bytes_total: int = 0
    stopped_by: str = ""
    topics: dict[str, int] = field(default_factory=dict)


class _CountingReader:
    """Read-only file view that knows how far the MCAP reader has consumed."""

    def __init__(self, raw: Any):
        self._raw = raw
        self.position = 0

    def read(self, n: int = -1) -> bytes:
        data = self._raw.read(n)
        self.position += len(data)
        return data


def recover(source: str | os.PathLike[str], output: str | os.PathLike[str] | None = None,
            progress=None) -> RecoverReport:
    """Salvage an interrupted recording: every schema, channel, metadata record and every message
    of each chunk that was written completely (its CRC checked), into a finished MCAP.

    The output defaults to the source name without `.part`. `progress(bytes_read, messages)`
    is called as the file is read."""
    source = Path(source)
    if output is None:
        if not source.name.endswith(PART_SUFFIX):
            raise RecordingError(f"{source}: expected a {PART_SUFFIX} file (or give an output path)")
        output = source.with_name(source.name[: -len(PART_SUFFIX)])
    output = Path(output)
    if not source.is_file():
        raise RecordingError(f"{source}: no such file")
    report = RecoverReport(source=source, output=output, bytes_total=source.stat().st_size)

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    items: list[Message | Metadata] = []
    last_good = 0
    with open(source, "rb") as raw:
        counting = _CountingReader(raw)
        reader = StreamReader(counting, emit_chunks=True, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    inner = breakup_chunk(record, validate_crc=True)
                    report.chunks += 1
                    for rec in inner:
                        if isinstance(rec, Schema):
                            schemas[rec.id] = rec
                        elif isinstance(rec, Channel):
                            channels[rec.id] = rec
                        elif isinstance(rec, Message):
                            items.append(rec)
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    items.append(record)
                elif isinstance(record, Metadata):
                    items.append(record)
                    report.metadata += 1
                elif isinstance(record, Footer):
                    report.stopped_by = "complete file (footer found)"
                last_good = counting.position
                if progress is not None:
                    progress(last_good, len(items))
            if not report.stopped_by:
                report.stopped_by = "end of file"
        except (McapError, ValueError, EOFError, OSError, KeyError) as exc:
            # a truncated last record surfaces as one of these; everything before it is good
            if last_good == report.bytes_total:
                report.stopped_by = "end of the data at a record boundary (the writer never wrote its summary)"
            else:
                report.stopped_by = f"incomplete record after byte {last_good}: {type(exc).__name__}"
        except Exception as exc:  # noqa: BLE001 - any decode failure of a torn record ends salvage
            report.stopped_by = f"unreadable record after byte {last_good}: {type(exc).__name__}: {exc}"
    report.bytes_salvaged = last_good

    tmp = output.with_name(output.name + ".recovering")
    stream = _FlushingFile(tmp)
    writer = Writer(stream, chunk_size=1024 * 1024, compression=CompressionType.ZSTD)
    writer.start(profile="", library=f"parallel-hil {__version__} (recovered)")
    schema_map: dict[int, int] = {}
    channel_map: dict[int, int] = {}
    for sid, schema in sorted(schemas.items()):
        schema_map[sid] = writer.register_schema(schema.name, schema.encoding, schema.data)
    for cid, channel in sorted(channels.items()):
        channel_map[cid] = writer.register_channel(
            channel.topic, channel.message_encoding, schema_map.get(channel.schema_id, 0), channel.metadata
        )
    for item in items:
        if isinstance(item, Metadata):
            writer.add_metadata(item.name, item.metadata)
            continue
        if item.channel_id not in channel_map:
            continue
        topic = channels[item.channel_id].topic
        report.topics[topic] = report.topics.get(topic, 0) + 1
        writer.add_message(
            channel_map[item.channel_id], item.log_time, item.data, item.publish_time, item.sequence
        )
        report.messages += 1
    writer.add_metadata("recovery", {
        "source": source.name,
        "bytes_salvaged": str(report.bytes_salvaged),
        "bytes_total": str(report.bytes_total),
        "stopped_by": report.stopped_by,
    })
    writer.finish()
    stream.fsync()
    stream.close()
    os.replace(tmp, output)
    return report
