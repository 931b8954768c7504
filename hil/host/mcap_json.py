"""Reading the JSON topics of a recording, refusing what cannot be trusted in one line.

Replay and `hil proto decode` read recordings that may be cut short (a killed session),
damaged (a flipped byte in a zstd chunk) or foreign (another tool's MCAP, or ours with
messages another program wrote). Each case is a ``RecordingReadError`` naming the file and
what is wrong: a truncated file or a damaged chunk with the `hil recover` command to run
(it keeps every intact chunk) and, for a chunk, the span of recording time it held; a
message whose JSON does not match what we write with its topic and index in that topic.

Chunks are read one at a time, in file order (the order they were written), with their
CRCs checked, so a damaged chunk is caught where it is instead of decoding as garbage.
"""

from __future__ import annotations

import base64
import binascii
import io
import json
from dataclasses import dataclass
from pathlib import Path

import orjson

from hil.errors import HilError

MCAP_MAGIC = b"\x89MCAP0\r\n"


class RecordingReadError(HilError):
    """A recording that cannot be read or trusted; names the file and the problem."""


def _number_or_null(value) -> bool:
    return value is None or (isinstance(value, (int, float)) and not isinstance(value, bool))


def _integer(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _base64_text(value) -> bool:
    if not isinstance(value, str):
        return False
    try:
        base64.b64decode(value, validate=True)
    except (binascii.Error, ValueError):
        return False
    return True


# The keys replay and `proto decode` read from each topic, and what their values must be.
TOPIC_KEYS = {
    "/wire/rx": {"data_b64": (_base64_text, "base64 text")},
    "/wire/tx": {"data_b64": (_base64_text, "base64 text")},
    "/device/sample": {"t_us": (_integer, "an integer")},
    "/estimate/live": {"t_us": (_integer, "an integer"), "method": (lambda v: isinstance(v, str), "a string"),
                       "x_mm": (_number_or_null, "a number or null"), "y_mm": (_number_or_null, "a number or null"),
                       "gamma_deg": (_number_or_null, "a number or null")},
    # the pose keys follow the rig's kind (planar: x_mm, y_mm, gamma_deg; 6-UPS: x_mm ... yaw_deg) and
    # angle_deg has one value per body angle (protocol 2.0 sizes SIM_TRUTH by the rig)
    "/sim/truth": {"t_us": (_integer, "an integer"), "x_mm": (_number_or_null, "a number or null"),
                   "y_mm": (_number_or_null, "a number or null"),
                   "angle_deg": (lambda v: isinstance(v, list) and 0 < len(v) <= 15 and all(map(_number_or_null, v)),
                                 "a list of 1 to 15 numbers")},
    "/sim/dynamics": {"t_us": (_integer, "an integer"),
                      "force_needed": (lambda v: isinstance(v, list) and 0 < len(v) <= 8 and all(map(_number_or_null, v)),
                                       "a list of 1 to 8 numbers"),
                      "force_got": (lambda v: isinstance(v, list) and 0 < len(v) <= 8 and all(map(_number_or_null, v)),
                                    "a list of 1 to 8 numbers"),
                      "saturated": (lambda v: _integer(v) and 0 <= v <= 0xFF, "an integer 0 to 255")},
    "/sim/base": {"t_us": (_integer, "an integer"),
                  **{key: (lambda v: isinstance(v, list) and len(v) == 3 and all(map(_number_or_null, v)),
                           "a list of 3 numbers") for key in ("base_rpy_deg", "base_mm", "platform_rpy_deg")}},
    "/camera/image": {"data": (_base64_text, "base64 text"),
                      "timestamp": (lambda v: isinstance(v, dict) and all(_number_or_null(v.get(k, 0)) for k in ("sec", "nsec")),
                                    "an object {sec, nsec}")},
    "/camera/truth": {},
}
# Keys replay reads where a message has them (recordings made before them have not).
OPTIONAL_TOPIC_KEYS = {
    "/estimate/live": {"status": (_integer, "an integer"), "residual_mm": (_number_or_null, "a number or null")},
}


def recover_hint(path) -> str:
    return f"run `hil recover {path}` to keep its intact chunks"


def check_magic(path: Path, head: bytes) -> None:
    if not head.startswith(MCAP_MAGIC):
        raise RecordingReadError(f"{path}: not an MCAP recording (it does not start with the MCAP magic)")


@dataclass
class TopicMessage:
    topic: str
    index: int  # position among this topic's messages, 0-based
    log_time_ns: int
    data: dict  # the parsed JSON object, checked against TOPIC_KEYS


def _parse(path, topic: str, index: int, raw: bytes) -> dict:
    def bad(problem):
        return RecordingReadError(f"{path}: topic {topic} message {index}: {problem} (not what hil records: "
                                  "a foreign or damaged recording)")

    try:
        data = orjson.loads(raw)
    except orjson.JSONDecodeError:
        # what orjson refuses and json reads (NaN, integers past 64 bits) is read as ever
        try:
            data = json.loads(raw)
        except (ValueError, UnicodeDecodeError):
            raise bad("not JSON") from None
    if not isinstance(data, dict):
        raise bad(f"expected a JSON object, got {type(data).__name__}")
    for key, (ok, what) in TOPIC_KEYS.get(topic, {}).items():
        if key not in data:
            raise bad(f"missing key {key!r}")
        if not ok(data[key]):
            raise bad(f"key {key!r} must be {what}, got {json.dumps(data[key])[:40]}")
    for key, (ok, what) in OPTIONAL_TOPIC_KEYS.get(topic, {}).items():
        if key in data and not ok(data[key]):
            raise bad(f"key {key!r} must be {what}, got {json.dumps(data[key])[:40]}")
    return data


def _chunk_damage(exc: Exception) -> str:
    name = type(exc).__name__
    if "CRC" in name.upper():
        return "CRC mismatch"
    if "zstd" in name.lower() or "zstd" in type(exc).__module__.lower():
        return "zstd decompression failed"
    return f"unreadable records: {name}"


def _open_reader(path: Path, stream):
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    stream.seek(0)
    check_magic(path, stream.read(len(MCAP_MAGIC)))
    stream.seek(-len(MCAP_MAGIC), io.SEEK_END)
    if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise RecordingReadError(f"{path}: truncated MCAP recording (no summary or end magic: the session did not "
                                 f"finish writing it); {recover_hint(path)}")
    stream.seek(0)
    try:
        reader = make_reader(stream, validate_crcs=True)
        summary = reader.get_summary()
    except (McapError, ValueError, KeyError, EOFError, OSError) as exc:
        raise RecordingReadError(f"{path}: damaged MCAP summary ({type(exc).__name__}: {exc}); "
                                 f"{recover_hint(path)}") from None
    if summary is None:
        raise RecordingReadError(f"{path}: MCAP recording without a summary section (not written by hil); "
                                 f"{recover_hint(path)}")
    return reader, summary


def read_topics(path, topics, *, stream=None, need: str | None = None):
    """(metadata {name: {key: value}}, [TopicMessage] in file order) of the given topics.

    ``need``: a topic the file must have (e.g. /wire/rx); its absence is a foreign recording.
    Holds every message: for a long recording iterate ``open_topics`` instead.
    """
    with open_topics(path, topics, stream=stream, need=need) as topic_reader:
        return topic_reader.metadata, list(topic_reader.messages())


class open_topics:
    """A recording's metadata and its messages of the given topics, one chunk at a time.

    ``with open_topics(path, topics, need=...) as r:`` reads the summary and the metadata
    (refusing what cannot be trusted, as ``read_topics``), then ``r.messages()`` yields
    TopicMessages in file order, decompressing one chunk at a time, so memory does not grow
    with the recording. ``damaged_tail="warn"``: a damaged last chunk (a session killed while
    writing it, a flipped byte at the end) ends the messages instead of raising, and
    ``r.lost`` holds the one-line description of what it held; any other damaged chunk raises.
    ``r.span_ns``: (first, last) log time of the recording; ``r.counts``: messages per topic
    in the summary's statistics (None when the file has none).
    """

    def __init__(self, path, topics, *, stream=None, need: str | None = None, damaged_tail: str = "raise"):
        self.path = Path(path)
        self.topics = list(topics)
        self.need = need
        self.damaged_tail = damaged_tail
        self._stream = stream
        self._own = stream is None
        self.lost: str | None = None

    def __enter__(self):
        path = self.path
        if self._own:
            try:
                self._stream = open(path, "rb")
            except OSError as exc:
                raise RecordingReadError(f"{path}: cannot read: {exc.strerror or exc}") from None
        try:
            self._open()
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc) -> None:
        if self._own and self._stream is not None:
            self._stream.close()
            self._stream = None

    def _open(self) -> None:
        path, stream = self.path, self._stream
        try:
            size = stream.seek(0, io.SEEK_END)
            if size < 2 * len(MCAP_MAGIC):
                stream.seek(0)
                check_magic(path, stream.read(len(MCAP_MAGIC)))
                raise RecordingReadError(f"{path}: truncated MCAP recording ({size} bytes); {recover_hint(path)}")
            reader, summary = _open_reader(path, stream)
            try:
                self.metadata = _metadata(path, reader.iter_metadata())
            except RecordingReadError:
                raise
            except Exception as exc:  # noqa: BLE001 - mcap raises several types for a damaged record
                raise RecordingReadError(f"{path}: damaged metadata record ({type(exc).__name__}); "
                                         f"{recover_hint(path)}") from None
        except OSError as exc:
            raise RecordingReadError(f"{path}: cannot read: {exc.strerror or exc}") from None
        wanted = set(self.topics)
        present = {ch.topic for ch in summary.channels.values()}
        if self.need is not None and self.need not in present:
            listed = ", ".join(sorted(present)[:6]) + (", ..." if len(present) > 6 else "")
            raise RecordingReadError(f"{path}: no {self.need} topic (a foreign recording? its topics: {listed or 'none'})")
        self._channel_topic = {cid: ch.topic for cid, ch in summary.channels.items() if ch.topic in wanted}
        self._chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        starts = [c.message_start_time for c in self._chunks]
        self.span_ns = (min(starts, default=0), max((c.message_end_time for c in self._chunks), default=0))
        stats = summary.statistics
        self.counts = None
        if stats is not None:
            self.counts = {topic: 0 for topic in wanted}
            for cid, n in stats.channel_message_counts.items():
                if cid in self._channel_topic:
                    self.counts[self._channel_topic[cid]] += int(n)

    def messages(self):
        from mcap.data_stream import ReadDataStream
        from mcap.records import Chunk
        from mcap.stream_reader import breakup_chunk

        path, stream, chunks = self.path, self._stream, self._chunks
        channel_topic = self._channel_topic
        start_ns = self.span_ns[0]
        counts = {t: 0 for t in self.topics}
        for number, ci in enumerate(chunks, start=1):
            if not any(cid in channel_topic for cid in ci.message_index_offsets) and ci.message_index_offsets:
                continue
            try:
                stream.seek(ci.chunk_start_offset + 1 + 8)
                records = breakup_chunk(Chunk.read(ReadDataStream(stream)), validate_crc=True)
            except Exception as exc:  # noqa: BLE001 - zstd, CRC and record errors all mean one lost chunk
                lo, hi = (ci.message_start_time - start_ns) * 1e-9, (ci.message_end_time - start_ns) * 1e-9
                reason = _chunk_damage(exc)
                if self.damaged_tail == "warn" and number == len(chunks):
                    self.lost = (f"{path}: damaged last chunk {number} of {len(chunks)} ({reason}): the messages "
                                 f"recorded from {lo:.3f} s to {hi:.3f} s are lost; replayed up to {lo:.3f} s")
                    return
                raise RecordingReadError(
                    f"{path}: damaged chunk {number} of {len(chunks)} ({reason}): the messages recorded from "
                    f"{lo:.3f} s to {hi:.3f} s are unreadable; {recover_hint(path)}") from None
            for record in records:
                topic = channel_topic.get(getattr(record, "channel_id", None))
                if topic is None or not hasattr(record, "log_time"):
                    continue
                yield TopicMessage(topic, counts[topic], int(record.log_time),
                                   _parse(path, topic, counts[topic], record.data))
                counts[topic] += 1


def _metadata(path: Path, records) -> dict[str, dict[str, str]]:
    """{name: {key: value}} of the metadata records; two different records of one name are two
    sessions in one file (recordings joined by concatenation), which no replay can trust."""
    out: dict[str, dict[str, str]] = {}
    for record in records:
        values = dict(record.metadata)
        if record.name in out and out[record.name] != values:
            # the digest differs whenever anything does: name what the user can compare
            differ = sorted(k for k in set(values) | set(out[record.name])
                            if k != "sha256" and values.get(k) != out[record.name].get(k))
            raise RecordingReadError(
                f"{path}: two different {record.name!r} metadata records (they differ in "
                f"{', '.join(differ[:3])}): a file of mixed rigs or sessions, e.g. recordings joined by "
                "concatenation; replay each session's own recording")
        out[record.name] = values
    return out


def wire_bytes(path, topic: str, *, stream=None) -> bytes:
    """The concatenated bytes of a recording's wire topic (/wire/rx or /wire/tx)."""
    _meta, messages = read_topics(path, [topic], stream=stream, need=topic)
    return b"".join(base64.b64decode(m.data["data_b64"]) for m in messages)


class WireStream(io.RawIOBase):
    """A readable stream of a recording's wire topic bytes, read one chunk of the recording at a
    time (`hil proto decode` of a long recording, in bounded memory); owns `stream` (closed with it)."""

    def __init__(self, path, topic: str, stream):
        super().__init__()
        self._reader = open_topics(path, [topic], stream=stream, need=topic)
        self._reader.__enter__()
        self._own_stream = stream
        self._messages = self._reader.messages()
        self._pending = b""

    def readable(self) -> bool:
        return True

    @property
    def file_position(self) -> int:
        """Bytes of the recording read so far (a progress bar's measure: the wire bytes' total is
        not known before the end)."""
        return self._own_stream.tell()

    def readinto(self, buffer) -> int:
        while not self._pending:
            message = next(self._messages, None)
            if message is None:
                return 0
            self._pending = base64.b64decode(message.data["data_b64"])
        n = min(len(buffer), len(self._pending))
        buffer[:n], self._pending = self._pending[:n], self._pending[n:]
        return n

    def close(self) -> None:
        if not self.closed:
            self._reader.__exit__(None, None, None)
            self._own_stream.close()
        super().close()


class StreamedWireStream(io.RawIOBase):
    """A readable stream of the wire topic bytes of a recording that arrives on a stream that
    cannot seek (`hil proto decode -`, a recording piped in), read record by record with mcap's
    StreamReader (chunks decompressed one at a time, CRCs checked), so memory stays that of one
    chunk. What cannot be read is refused in one line as `open_topics` refuses it; without the
    summary's channel list in advance, a missing topic or a second session's metadata is found
    where the stream shows it (the messages before it are decoded by then)."""

    def __init__(self, source: str, topic: str, stream):
        super().__init__()
        from mcap.stream_reader import StreamReader

        self._source, self._topic = source, topic
        self._records = iter(StreamReader(stream, validate_crcs=True).records)
        self._channels: set[int] = set()
        self._topics: set[str] = set()
        self._metadata: list = []
        self._index = 0
        self._pending = b""
        self._done = False

    def readable(self) -> bool:
        return True

    def _next_bytes(self) -> bytes | None:
        from mcap.exceptions import EndOfFile
        from mcap.records import Channel, Message, Metadata

        while True:
            try:
                record = next(self._records, None)
            except EndOfFile:
                raise RecordingReadError(f"{self._source}: truncated MCAP stream (it ends inside a record, before "
                                         "the end magic); save it to a file and run `hil recover` on it") from None
            except Exception as exc:  # noqa: BLE001 - mcap, zstd and lz4 raise their own types for a damaged chunk
                raise RecordingReadError(f"{self._source}: damaged MCAP stream ({_chunk_damage(exc)}); "
                                         "save it to a file and run `hil recover` on it") from None
            if record is None:
                if self._topic not in self._topics:
                    listed = ", ".join(sorted(self._topics)[:6]) + (", ..." if len(self._topics) > 6 else "")
                    raise RecordingReadError(f"{self._source}: no {self._topic} topic (a foreign recording? its "
                                             f"topics: {listed or 'none'})")
                return None
            if isinstance(record, Channel):
                self._topics.add(record.topic)
                if record.topic == self._topic:
                    self._channels.add(record.id)
            elif isinstance(record, Metadata):
                self._metadata.append(record)
                _metadata(Path(self._source), self._metadata)  # two sessions in one stream are refused
            elif isinstance(record, Message) and record.channel_id in self._channels:
                data = _parse(self._source, self._topic, self._index, record.data)
                self._index += 1
                return base64.b64decode(data["data_b64"])

    def readinto(self, buffer) -> int:
        while not self._pending:
            if self._done:
                return 0
            data = self._next_bytes()
            if data is None:
                self._done = True
                return 0
            self._pending = data
        n = min(len(buffer), len(self._pending))
        buffer[:n], self._pending = self._pending[:n], self._pending[n:]
        return n
