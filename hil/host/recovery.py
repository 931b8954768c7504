"""Salvage of an interrupted or damaged recording: `recover(FILE.mcap.part)`.

The file is read record by record with a scanner of its own, because mcap's StreamReader stops
at the first bad record and everything after it would be lost. Each record is accepted only if
its opcode is known, its length fits, it parses to exactly that length and, for a chunk, it
decompresses and its CRC checks. A damaged record (a CRC or decompression failure, a torn or
garbled record in the middle of the file) is skipped: reading goes on at the next record, found
where the damaged record's own length points, else by scanning forward byte by byte for a record
that validates and is followed by another plausible record header. The time range each damage
cost is reported: from the damaged chunk's header when its structure is intact, else the gap
between the intact neighbours. A record cut off by the end of the file is what a killed
recorder leaves: it is reported, but is not a loss of written data.

The output never replaces a file: without `--out` it is the name without `.part`, or
`NAME.recovered.mcap` (`NAME.recovered-2.mcap`, ...) when that exists.
"""

from __future__ import annotations

import io
import json
import mmap
import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Attachment, AttachmentIndex, Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Message, MessageIndex,
    Metadata, MetadataIndex, Schema, Statistics, SummaryOffset,
)
from mcap.stream_reader import get_chunk_data_stream
from mcap.writer import CompressionType

from hil import __version__
from hil.host.mcap_writer import compact_writer
from hil.host.outputs import OutputError, check_output_file
from hil.host.recording import (
    DIGEST_KEY, PART_SUFFIX, RecordingError, _FlushingFile, _link_no_replace, metadata_digest, part_in_use,
)

MAGIC = b"\x89MCAP0\r\n"
_HEAD = 9  # opcode (1) + length (8)

_READERS: dict[int, Callable[[ReadDataStream, int], Any]] = {
    Opcode.HEADER: lambda s, n: Header.read(s),
    Opcode.FOOTER: lambda s, n: Footer.read(s),
    Opcode.SCHEMA: lambda s, n: Schema.read(s),
    Opcode.CHANNEL: lambda s, n: Channel.read(s),
    Opcode.MESSAGE: lambda s, n: Message.read(s, n),
    Opcode.CHUNK: lambda s, n: Chunk.read(s),
    Opcode.MESSAGE_INDEX: lambda s, n: MessageIndex.read(s),
    Opcode.CHUNK_INDEX: lambda s, n: ChunkIndex.read(s),
    Opcode.ATTACHMENT: lambda s, n: Attachment.read(s),
    Opcode.ATTACHMENT_INDEX: lambda s, n: AttachmentIndex.read(s),
    Opcode.STATISTICS: lambda s, n: Statistics.read(s),
    Opcode.METADATA: lambda s, n: Metadata.read(s),
    Opcode.METADATA_INDEX: lambda s, n: MetadataIndex.read(s),
    Opcode.SUMMARY_OFFSET: lambda s, n: SummaryOffset.read(s),
    Opcode.DATA_END: lambda s, n: DataEnd.read(s),
}
_CHUNK_INNER = {Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE}


@dataclass
class LostRange:
    """Bytes [offset, resumed_at) could not be read; they held log times [start_ns, end_ns]
    (None: before the first / after the last intact record)."""

    offset: int
    resumed_at: int
    reason: str
    start_ns: int | None = None
    end_ns: int | None = None
    from_header: bool = False  # the times are the damaged chunk's own, not its neighbours'

    def as_dict(self) -> dict[str, Any]:
        return {"offset": self.offset, "resumed_at": self.resumed_at, "reason": self.reason,
                "start_ns": self.start_ns, "end_ns": self.end_ns, "from_header": self.from_header}


@dataclass
class RecoverReport:
    source: Path
    output: Path
    messages: int = 0
    chunks: int = 0
    metadata: int = 0
    attachments: int = 0
    bytes_salvaged: int = 0
    bytes_total: int = 0
    stopped_by: str = ""
    topics: dict[str, int] = field(default_factory=dict)
    lost: list[LostRange] = field(default_factory=list)
    orphaned_messages: int = 0  # messages whose channel record was in a lost chunk
    first_log_time_ns: int | None = None

    @property
    def lost_anything(self) -> bool:
        return bool(self.lost) or self.orphaned_messages > 0


class _Torn(Exception):
    """The record runs past the end of the file."""


class _Bad(Exception):
    """The record is there but does not validate."""


def _parse(buf, pos: int, size: int) -> tuple[int, Any, list, int]:
    """(opcode, record, inner records of a chunk, end offset) of the record at `pos`."""
    if pos + _HEAD > size:
        raise _Torn("record header")
    opcode = buf[pos]
    (length,) = struct.unpack_from("<Q", buf, pos + 1)
    reader = _READERS.get(opcode)
    if reader is None:
        raise _Bad(f"unknown record opcode 0x{opcode:02x}")
    end = pos + _HEAD + length
    if end > size:
        raise _Torn(f"record of {length} bytes")
    content = bytes(buf[pos + _HEAD:end])
    # These bytes are untrusted: any failure of the decoders (struct, UTF-8, zstd, lz4, mcap)
    # only means the record is damaged.
    try:
        stream = ReadDataStream(io.BytesIO(content))
        record = reader(stream, length)
        if stream.count != length:
            raise _Bad(f"record fields end at {stream.count} of {length} bytes")
        inner: list = []
        if opcode == Opcode.CHUNK:
            inner = _chunk_records(record)
        elif opcode == Opcode.ATTACHMENT:
            (crc,) = struct.unpack_from("<I", content, length - 4)
            if crc and crc != zlib.crc32(content[:-4]):
                raise _Bad("attachment CRC failure")
    except _Bad:
        raise
    except Exception as exc:  # noqa: BLE001 - see above
        raise _Bad(f"{type(exc).__name__}: {exc}") from None
    return opcode, record, inner, end


def _chunk_records(chunk: Chunk) -> list:
    """The records of a chunk: decompressed, CRC checked, each parsing to its exact length."""
    stream, stream_length = get_chunk_data_stream(chunk, validate_crc=True)
    records = []
    while stream.count < stream_length:
        opcode = stream.read1()
        length = stream.read8()
        start = stream.count
        if opcode in _CHUNK_INNER:
            records.append(_READERS[opcode](stream, length))
        else:
            stream.read(length)
        if stream.count - start != length:
            raise _Bad(f"a record inside the chunk ends at {stream.count - start} of {length} bytes")
    return records


def _plausible_header(buf, pos: int, size: int) -> bool:
    if pos == size or (pos + len(MAGIC) == size and bytes(buf[pos:size]) == MAGIC):
        return True
    if pos + _HEAD > size or buf[pos] not in _READERS:
        return False
    (length,) = struct.unpack_from("<Q", buf, pos + 1)
    return pos + _HEAD + length <= size


def _valid_at(buf, pos: int, size: int) -> bool:
    """A record that validates at `pos`, followed by the end of the file or a plausible header
    (a lone false match inside compressed bytes seldom passes both)."""
    if pos >= size or buf[pos] == Opcode.HEADER or buf[pos] not in _READERS:
        return False
    try:
        _, _, _, end = _parse(buf, pos, size)
    except (_Torn, _Bad):
        return False
    return _plausible_header(buf, end, size)


def _resync(buf, start: int, size: int) -> int | None:
    for pos in range(start, size - _HEAD + 1):
        if buf[pos] in _READERS:
            (length,) = struct.unpack_from("<Q", buf, pos + 1)
            if pos + _HEAD + length <= size and _valid_at(buf, pos, size):
                return pos
    return None


def _chunk_header_times(buf, pos: int, size: int) -> tuple[int, int] | None:
    """The damaged chunk's message time range, if its header is structurally intact."""
    if buf[pos] != Opcode.CHUNK or pos + _HEAD + 32 > size:
        return None
    (length,) = struct.unpack_from("<Q", buf, pos + 1)
    start_ns, end_ns, _usize, _crc, clen = struct.unpack_from("<QQQII", buf, pos + _HEAD)
    at = pos + _HEAD + 32 + clen
    if clen > 16 or at + 8 > size:
        return None
    (dlen,) = struct.unpack_from("<Q", buf, at)
    if 32 + clen + 8 + dlen != length or start_ns > end_ns:
        return None
    return start_ns, end_ns


def default_output(source: Path) -> Path:
    """The name without `.part`, or a `.recovered` name beside it that does not exist yet."""
    if not source.name.endswith(PART_SUFFIX):
        raise RecordingError(f"{source}: expected a {PART_SUFFIX} file (or give an output path with --out)")
    target = source.with_name(source.name[: -len(PART_SUFFIX)])
    if not os.path.lexists(target):
        return target
    stem, dot, ext = target.name.rpartition(".")
    base, ext = (stem, f".{ext}") if dot and stem else (target.name, "")
    for n in range(1, 1000):
        name = f"{base}.recovered{'' if n == 1 else f'-{n}'}{ext}"
        if not os.path.lexists(target.with_name(name)):
            return target.with_name(name)
    raise RecordingError(f"{source}: {target.name} and 999 .recovered names beside it exist; give --out")


class _Salvage:
    """What survives of the file, in file order."""

    def __init__(self, report: RecoverReport):
        self.report = report
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.items: list[Message | Metadata | Attachment] = []
        self.last_time_ns: int | None = None
        self.waiting: LostRange | None = None  # a gap whose end is the next intact record's time

    def _time(self, t_ns: int) -> None:
        if self.waiting is not None:
            self.waiting.end_ns = t_ns
            self.waiting = None
        self.last_time_ns = t_ns if self.last_time_ns is None else max(self.last_time_ns, t_ns)

    def take(self, opcode: int, record: Any, inner: list) -> None:
        if opcode == Opcode.CHUNK:
            self.report.chunks += 1
            self._time(record.message_start_time)
            self.last_time_ns = max(self.last_time_ns, record.message_end_time)
            for rec in inner:
                self._take_plain(rec)
        else:
            self._take_plain(record)

    def _take_plain(self, record: Any) -> None:
        if isinstance(record, Schema):
            self.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            self.channels.setdefault(record.id, record)
        elif isinstance(record, Message):
            self._time(record.log_time)
            self.items.append(record)
        elif isinstance(record, Metadata):
            self.items.append(record)
            self.report.metadata += 1
        elif isinstance(record, Attachment):
            self.items.append(record)
            self.report.attachments += 1

    def lose(self, lost: LostRange) -> None:
        if not lost.from_header:
            lost.start_ns = self.last_time_ns
            self.waiting = lost
        self.report.lost.append(lost)


def _scan(buf, size: int, report: RecoverReport, salvage: _Salvage, progress) -> None:
    pos = len(MAGIC)
    while pos < size:
        if pos + len(MAGIC) == size and bytes(buf[pos:size]) == MAGIC:
            report.bytes_salvaged = size  # the closing magic after the footer
            break
        try:
            opcode, record, inner, end = _parse(buf, pos, size)
        except _Torn as exc:
            resumed = _resync(buf, pos + 1, size)
            if resumed is None:
                report.stopped_by = (f"incomplete record at byte {pos} ({exc}): the end of the file was never "
                                     "written (a killed recorder)")
                return
            salvage.lose(LostRange(pos, resumed, f"garbled record ({exc} past the end of the file)"))
            pos = resumed
            continue
        except _Bad as exc:
            (length,) = struct.unpack_from("<Q", buf, pos + 1)
            skip_to = pos + _HEAD + length
            times = _chunk_header_times(buf, pos, size)
            if times is not None and skip_to <= size and _plausible_header(buf, skip_to, size) and (
                    skip_to + len(MAGIC) >= size or _valid_at(buf, skip_to, size)):
                salvage.lose(LostRange(pos, skip_to, f"damaged chunk ({exc})", times[0], times[1], True))
                pos = skip_to
                continue
            resumed = _resync(buf, pos + 1, size)
            salvage.lose(LostRange(pos, size if resumed is None else resumed, f"damaged record ({exc})"))
            if resumed is None:
                report.stopped_by = f"no readable record after byte {pos}"
                return
            pos = resumed
            continue
        if opcode == Opcode.FOOTER:
            report.stopped_by = "complete file (footer found)"
        salvage.take(opcode, record, inner)
        pos = end
        report.bytes_salvaged = pos
        if progress is not None:
            progress(pos, len(salvage.items))
    if not report.stopped_by:
        report.stopped_by = "end of the data at a record boundary (the writer never wrote its summary)"


def plan_output(source: str | os.PathLike[str], output: str | os.PathLike[str] | None = None) -> Path:
    """Check the source and choose the output of `recover`, before anything is read or written."""
    source = Path(source)
    if output is None and not source.name.endswith(PART_SUFFIX):
        raise RecordingError(f"{source}: expected a {PART_SUFFIX} file (or give an output path with --out)")
    if source.is_dir():
        raise RecordingError(f"{source}: is a folder, not a recording")
    if not source.is_file():
        raise RecordingError(f"{source}: no such file")
    if part_in_use(source):
        raise RecordingError(f"{source}: another hil process is still recording to it; recover it once that ends")
    if output is None:
        return default_output(source)
    try:
        return check_output_file(output, hint="hil recover never replaces a file: give a new name for --out")
    except OutputError as exc:
        raise RecordingError(str(exc)) from None


def recover(source: str | os.PathLike[str], output: str | os.PathLike[str] | None = None,
            progress=None) -> RecoverReport:
    """Salvage a recording: every schema, channel, metadata record, attachment and every message
    of each intact chunk, into a finished MCAP at a name that does not exist yet.

    `progress(bytes_read, items)` is called as the file is read. `report.lost` lists what was
    skipped; `report.lost_anything` says whether any written data was lost."""
    source = Path(source)
    output = plan_output(source, output)
    size = source.stat().st_size
    report = RecoverReport(source=source, output=output, bytes_total=size)
    salvage = _Salvage(report)
    with open(source, "rb") as raw:
        if size < len(MAGIC) or raw.read(len(MAGIC)) != MAGIC:
            raise RecordingError(f"{source}: not an MCAP recording (no MCAP magic at the start)")
        if size > len(MAGIC):
            with mmap.mmap(raw.fileno(), 0, access=mmap.ACCESS_READ) as buf:
                _scan(buf, size, report, salvage, progress)
        else:
            report.stopped_by = "empty recording (the magic only)"
    _write(salvage, report)
    return report


def _write(salvage: _Salvage, report: RecoverReport) -> None:
    output = report.output
    tmp = output.with_name(f"{output.name}.recovering-{os.getpid()}")
    try:
        stream = _FlushingFile(tmp)
    except OSError as exc:
        raise RecordingError(f"{tmp}: cannot create the recovered file: {exc.strerror}") from None
    writer = compact_writer(stream, chunk_size=1024 * 1024, compression=CompressionType.ZSTD)
    writer.start(profile="", library=f"parallel-hil {__version__} (recovered)")
    schema_map = {sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in sorted(salvage.schemas.items())}
    channel_map = {
        cid: writer.register_channel(c.topic, c.message_encoding, schema_map.get(c.schema_id, 0), c.metadata)
        for cid, c in sorted(salvage.channels.items())
    }
    for item in salvage.items:
        if isinstance(item, Metadata):
            writer.add_metadata(item.name, item.metadata)
        elif isinstance(item, Attachment):
            writer.add_attachment(item.create_time, item.log_time, item.name, item.media_type, item.data)
        elif item.channel_id not in channel_map:
            report.orphaned_messages += 1
        else:
            topic = salvage.channels[item.channel_id].topic
            report.topics[topic] = report.topics.get(topic, 0) + 1
            if report.first_log_time_ns is None or item.log_time < report.first_log_time_ns:
                report.first_log_time_ns = item.log_time
            writer.add_message(channel_map[item.channel_id], item.log_time, item.data, item.publish_time, item.sequence)
            report.messages += 1
    recovery = {
        "source": report.source.name, "bytes_salvaged": str(report.bytes_salvaged),
        "bytes_total": str(report.bytes_total), "stopped_by": report.stopped_by,
        "lost": json.dumps([lost.as_dict() for lost in report.lost]),
        "orphaned_messages": str(report.orphaned_messages),
    }
    recovery[DIGEST_KEY] = metadata_digest("recovery", recovery)
    writer.add_metadata("recovery", recovery)
    writer.finish()
    stream.fsync()
    stream.close()
    try:
        _link_no_replace(tmp, output)
    except FileExistsError:
        os.unlink(tmp)
        raise RecordingError(f"{output}: appeared while recovering and is not replaced; run hil recover again") from None
