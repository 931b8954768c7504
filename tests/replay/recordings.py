"""Recordings for the refusal tests: one small emulated session, recorded once per test run,
and what can go wrong with it (a damaged chunk, a cut, messages another program wrote)."""

from __future__ import annotations

import functools
import io
import tempfile
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from .conftest import record_emulated_session


@functools.lru_cache(maxsize=None)
def session_bytes(duration_s: float = 2.0, seed: int = 1) -> bytes:
    with tempfile.TemporaryDirectory() as tmp:
        # at the device's own speed: the recorder closes a chunk every 0.5 s of wall time, so the
        # 2 s session has at least four chunks however fast the machine is (the damage tests
        # need a chunk that is neither the first, device info only, nor the last)
        path = record_emulated_session(Path(tmp) / "s.mcap", duration_s=duration_s, seed=seed, speed=1.0)
        return Path(path).read_bytes()


def chunk_spans(data: bytes):
    """(start offset, length, first and last message log time) of each chunk, in file order."""
    summary = make_reader(io.BytesIO(data)).get_summary()
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    return [(c.chunk_start_offset, c.chunk_length, c.message_start_time, c.message_end_time) for c in chunks]


def damage_chunk(data: bytes, number: int) -> bytes:
    """One flipped byte in the middle of chunk `number` (1-based, file order)."""
    start, length, _, _ = chunk_spans(data)[number - 1]
    out = bytearray(data)
    out[start + length // 2] ^= 0xFF
    return bytes(out)


def copy_header(reader, library: str, **writer_options):
    """(out, writer, channel_ids): a new MCAP writer holding `reader`'s schemas, channels and
    metadata, its channel ids keyed by the reader's; the caller adds the messages."""
    summary = reader.get_summary()
    out = io.BytesIO()
    writer = Writer(out, compression=CompressionType.ZSTD, **writer_options)
    writer.start(profile="", library=library)
    schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
    channel_ids = {cid: writer.register_channel(c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0),
                                                dict(c.metadata))
                   for cid, c in summary.channels.items()}
    for record in reader.iter_metadata():
        writer.add_metadata(record.name, dict(record.metadata))
    return out, writer, channel_ids


def rewrite(data: bytes, change) -> bytes:
    """The recording with every message passed through change(topic, index, data) -> data | None
    (None drops it); schemas, channels and metadata are kept."""
    reader = make_reader(io.BytesIO(data))
    out, writer, channel_ids = copy_header(reader, "test rewrite")
    counts: dict[str, int] = {}
    for _schema, channel, message in reader.iter_messages(log_time_order=False):
        index = counts.get(channel.topic, 0)
        counts[channel.topic] = index + 1
        new = change(channel.topic, index, message.data)
        if new is not None:
            writer.add_message(channel_ids[channel.id], log_time=message.log_time, data=new,
                               publish_time=message.publish_time, sequence=message.sequence)
    writer.finish()
    return out.getvalue()


def foreign_mcap(topics=("/camera/points", "/lidar")) -> bytes:
    """Another tool's MCAP: valid, with topics of its own."""
    out = io.BytesIO()
    writer = Writer(out)
    writer.start(profile="", library="another tool")
    schema = writer.register_schema("Other", "jsonschema", b"{}")
    for k, topic in enumerate(topics):
        channel = writer.register_channel(topic, "json", schema)
        writer.add_message(channel, log_time=k, data=b'{"x": 1}', publish_time=k)
    writer.finish()
    return out.getvalue()
