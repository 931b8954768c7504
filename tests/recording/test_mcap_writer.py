"""The compact-index MCAP writer: the same file as mcap's Writer, with its chunk index as bytes."""

from __future__ import annotations

import io
import tracemalloc

from mcap.reader import make_reader
from mcap.records import ChunkIndex
from mcap.writer import CompressionType, Writer

from hil.host.mcap_writer import EncodedChunkIndexes, chunk_index_of, compact_writer


def _write(writer: Writer, channels: int = 16, messages: int = 3000) -> None:
    writer.start(profile="", library="test")
    schema = writer.register_schema("s", "jsonschema", b'{"type":"object"}')
    ids = [writer.register_channel(f"/topic/{c}", "json", schema) for c in range(channels)]
    writer.add_metadata("rig", {"name": "x"})
    for i in range(messages):
        writer.add_message(ids[i % channels], log_time=1000 * i, data=b'{"i":%d}' % i, publish_time=1000 * i)
        if i % 97 == 0:
            writer.flush()  # many chunks, as a session's periodic flush makes
    writer.finish()


def test_file_is_byte_for_byte_the_stock_writers():
    for compression in (CompressionType.NONE, CompressionType.ZSTD):
        stock, compact = io.BytesIO(), io.BytesIO()
        _write(Writer(stock, chunk_size=4096, compression=compression))
        writer = compact_writer(compact, chunk_size=4096, compression=compression)
        _write(writer)
        assert len(chunk_index_of(writer)) > 30
        assert compact.getvalue() == stock.getvalue()


def test_readers_use_the_summary_chunk_index():
    out = io.BytesIO()
    writer = compact_writer(out, chunk_size=4096, compression=CompressionType.ZSTD)
    _write(writer, messages=2000)
    out.seek(0)
    reader = make_reader(out)
    summary = reader.get_summary()
    assert len(summary.chunk_indexes) == len(chunk_index_of(writer))
    # the indexed reader seeks through those chunk indexes; every message comes back in order
    times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=True)]
    assert times == [1000 * i for i in range(2000)]


def test_index_memory_is_a_fraction_of_the_objects():
    def index(i: int) -> ChunkIndex:
        return ChunkIndex(message_start_time=i, message_end_time=i + 1, chunk_start_offset=10**9 + 300_000 * i,
                          chunk_length=250_000, message_index_offsets={c: 10**9 + 300_000 * i + c for c in range(16)},
                          message_index_length=500, compression="zstd", compressed_size=80_000,
                          uncompressed_size=262_144)

    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        objects = [index(i) for i in range(2000)]
        as_objects = tracemalloc.get_traced_memory()[0] - base
        del objects
        base = tracemalloc.get_traced_memory()[0]
        encoded = EncodedChunkIndexes()
        for i in range(2000):
            encoded.append(index(i))
        as_bytes = tracemalloc.get_traced_memory()[0] - base
    finally:
        tracemalloc.stop()
    assert encoded.nbytes == len(encoded) * 237  # 9 fixed fields + 16 (channel, offset) pairs + "zstd"
    assert as_bytes < as_objects / 4
