"""Many messages into an `mcap.writer.Writer` at once, for the replay overlay's millions.

`Writer.add_message` costs some 30 µs a message in Python (a Message object, then a record
written field by field through struct calls); the overlay of an hour at 500 Hz has 20 million.
`add_message_arrays` writes the very same bytes (the Message record's layout: opcode, length,
channel, sequence, log and publish time, data) for a whole batch with numpy: the record heads
as one packed structured array, each chunk's records joined into one write, the chunk's message
index and the writer's statistics updated per chunk as `add_message` updates them per message;
the chunk is closed by the writer's own code when it is full, after the same message
`add_message` closes it after. It uses the Writer's private state as hil.host.mcap_writer does,
checked at once, so an mcap release that renames it fails loudly (and is tested byte for byte
against `add_message`).
"""

from __future__ import annotations

import struct
import zlib

import numpy as np
import zstandard
from mcap.opcode import Opcode
from mcap.records import Chunk, ChunkIndex, MessageIndex
from mcap.writer import CompressionType, IndexType, Writer

_MESSAGE_OPCODE = 0x05
_FIXED = 22  # channel id, sequence, log and publish times
_HEAD = np.dtype([("opcode", "u1"), ("length", "<u8"), ("channel", "<u2"), ("sequence", "<u4"),
                  ("log_time", "<u8"), ("publish_time", "<u8")])  # packed: 31 bytes, as the record's
_PRIVATE = ("_Writer__statistics", "_Writer__chunk_builder", "_Writer__chunk_size")


def add_messages(writer: Writer, messages) -> None:
    """`messages`: iterable of (channel_id, log_time, publish_time, sequence, data)."""
    rows = list(messages)
    if not rows:
        return
    channel, log, pub, seq, data = zip(*rows)
    add_message_arrays(writer, channel, log, pub, seq, list(data))


def add_message_arrays(writer: Writer, channel, log_time, publish_time, sequence, data: list[bytes]) -> None:
    """Messages in write order: channel ids, log and publish times (ns), sequence numbers, each
    (M,), and their M payloads."""
    if not all(hasattr(writer, name) for name in _PRIVATE):
        raise RuntimeError("this mcap release's Writer is not supported by hil.host.mcap_batch")
    n = len(data)
    if n == 0:
        return
    channel = np.asarray(channel, dtype=np.int64)
    log_time = np.asarray(log_time, dtype=np.int64)
    publish_time = np.asarray(publish_time, dtype=np.int64)
    chunk = writer._Writer__chunk_builder
    if chunk is None:  # an unchunked file: the writer's own path
        for c, lt, pt, s, d in zip(channel.tolist(), log_time.tolist(), publish_time.tolist(),
                                   np.asarray(sequence).tolist(), data):
            writer.add_message(c, log_time=lt, data=d, publish_time=pt, sequence=s)
        return
    lengths = np.fromiter(map(len, data), dtype=np.int64, count=n)
    head = np.empty(n, dtype=_HEAD)
    head["opcode"] = _MESSAGE_OPCODE
    head["length"] = _FIXED + lengths
    head["channel"] = channel
    head["sequence"] = np.asarray(sequence, dtype=np.int64) & 0xFFFFFFFF
    head["log_time"] = log_time
    head["publish_time"] = publish_time
    records = np.empty((n, 2), dtype=object)
    records[:, 0] = np.frombuffer(head.tobytes(), dtype=f"V{_HEAD.itemsize}").tolist()
    records[:, 1] = data
    ends = np.cumsum(_HEAD.itemsize + lengths)  # end of each record, from the batch's first
    stats = writer._Writer__statistics
    limit = writer._Writer__chunk_size
    finalize = writer._Writer__finalize_chunk
    i = 0
    while i < n:
        chunk = writer._Writer__chunk_builder
        buf = chunk.record_writer._buffer
        start = buf.tell()
        before = int(ends[i - 1]) if i else 0
        # add_message closes the chunk after the first message that ends past the limit
        full = int(np.searchsorted(ends, limit - start + before, side="right"))
        last = min(full, n - 1)
        part = slice(i, last + 1)
        offsets = start + (ends[part] - before) - (_HEAD.itemsize + lengths[part])
        _account(stats, chunk, channel[part], log_time[part], offsets)
        buf.write(b"".join(records[part].ravel().tolist()))
        if full < n:
            finalize()
        i = last + 1


def _account(stats, chunk, channel, log_time, offsets) -> None:
    """The statistics and the chunk's message index, as add_message keeps them message by message."""
    lo, hi = int(log_time.min()), int(log_time.max())
    stats.message_start_time = lo if stats.message_count == 0 else min(stats.message_start_time, lo)
    stats.message_end_time = max(stats.message_end_time, hi)
    chunk.message_start_time = lo if chunk.num_messages == 0 else min(chunk.message_start_time, lo)
    chunk.message_end_time = max(chunk.message_end_time, hi)
    stats.message_count += int(channel.size)
    chunk.num_messages += int(channel.size)
    ids, first = np.unique(channel, return_index=True)
    for c in ids[np.argsort(first)].tolist():  # a chunk's indexes in the order its channels first appear
        mine = channel == c
        stats.channel_message_counts[c] += int(mine.sum())
        index = chunk.message_indices.get(c)
        if index is None:
            index = chunk.message_indices[c] = _PackedIndex(c)
        index.add(log_time[mine], offsets[mine])


class _PackedIndex(MessageIndex):
    """A chunk's message index whose (log time, offset) records are kept as numpy arrays and
    written in one call: the stock `MessageIndex.write` packs each record with two struct calls,
    40 % of the overlay's writing time. Its `records` is a tuple, so the stock add_message,
    which appends to it, fails loudly on a writer it was not meant for."""

    def __init__(self, channel_id: int):
        super().__init__(channel_id=channel_id, records=())
        self._parts: list[np.ndarray] = []

    def add(self, log_time: np.ndarray, offsets: np.ndarray) -> None:
        self._parts.append(np.column_stack([log_time, offsets]).astype("<u8"))

    def write(self, stream) -> None:
        table = np.concatenate(self._parts).tobytes() if self._parts else b""
        stream.write(struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + len(table), self.channel_id, len(table)))
        stream.write(table)


class BatchWriter(Writer):
    """mcap's Writer with zstd chunks at `zstd_level` (mcap's own calls zstandard.compress, level 3).

    Level 1 compresses the overlay's JSON 2.3 times faster than level 3, and smaller (its text
    repeats keys a sample apart, which the faster match finder catches as well). The chunk is
    closed exactly as Writer.__finalize_chunk closes it (mcap 1.6), replicated here because the
    compressor is not an option: with level 3 the file is the stock Writer's byte for byte (tested).
    """

    def __init__(self, output, *, zstd_level: int = 1, **options):
        super().__init__(output, compression=CompressionType.ZSTD, **options)
        self._compressor = zstandard.ZstdCompressor(level=zstd_level)

    def _Writer__finalize_chunk(self):  # noqa: N802 - overrides the Writer's private method by its mangled name
        builder = self._Writer__chunk_builder
        if not builder or builder.num_messages == 0:
            return
        stats, records = self._Writer__statistics, self._Writer__record_builder
        stats.chunk_count += 1
        chunk_data = builder.end()
        compressed = self._compressor.compress(chunk_data)
        chunk = Chunk(compression="zstd", data=compressed, message_start_time=builder.message_start_time,
                      message_end_time=builder.message_end_time,
                      uncompressed_crc=zlib.crc32(chunk_data) if self._Writer__enable_crcs else 0,
                      uncompressed_size=len(chunk_data))
        flush, stream = self._Writer__flush, self._Writer__stream
        flush()
        chunk_start_offset = stream.tell()
        chunk.write(records)
        index = ChunkIndex(message_start_time=chunk.message_start_time, message_end_time=chunk.message_end_time,
                           chunk_start_offset=chunk_start_offset, chunk_length=records.count,
                           message_index_offsets={}, message_index_length=0, compression=chunk.compression,
                           compressed_size=len(compressed), uncompressed_size=chunk.uncompressed_size)
        flush()
        message_index_start_offset = stream.tell()
        if self._Writer__index_types & IndexType.MESSAGE:
            for cid, message_index in builder.message_indices.items():
                index.message_index_offsets[cid] = message_index_start_offset + records.count
                message_index.write(records)
        index.message_index_length = records.count
        flush()
        self._Writer__chunk_indices.append(index)
        builder.reset()
