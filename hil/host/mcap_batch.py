"""Many messages into an `mcap.writer.Writer` at once, for the replay overlay's millions.

`Writer.add_message` costs some 30 µs a message in Python (a Message object, then a record
written field by field through struct calls); the overlay of an hour at 500 Hz has 20 million.
`add_messages` writes the very same bytes (the Message record's layout: opcode, length, channel,
sequence, log and publish time, data) with one struct call per message into the writer's open
chunk, and keeps the writer's statistics and the chunk's message index exactly as
`add_message` does; the chunk is closed by the writer's own code when it is full. It uses the
Writer's private state as hil.host.mcap_writer does, checked at once, so an mcap release that
renames it fails loudly (and is tested byte for byte against `add_message`).
"""

from __future__ import annotations

import struct

from mcap.records import MessageIndex
from mcap.writer import Writer

_HEAD = struct.Struct("<BQHIQQ")
_MESSAGE_OPCODE = 0x05
_FIXED = 22  # channel id, sequence, log and publish times
_PRIVATE = ("_Writer__statistics", "_Writer__chunk_builder", "_Writer__chunk_size")


def add_messages(writer: Writer, messages) -> None:
    """`messages`: iterable of (channel_id, log_time, publish_time, sequence, data)."""
    if not all(hasattr(writer, name) for name in _PRIVATE):
        raise RuntimeError("this mcap release's Writer is not supported by hil.host.mcap_batch")
    stats = writer._Writer__statistics
    chunk = writer._Writer__chunk_builder
    if chunk is None:  # an unchunked file: the writer's own path
        for channel, log, pub, seq, data in messages:
            writer.add_message(channel, log_time=log, data=data, publish_time=pub, sequence=seq)
        return
    limit = writer._Writer__chunk_size
    finalize = writer._Writer__finalize_chunk
    counts = stats.channel_message_counts
    buf = chunk.record_writer._buffer
    pack, write, tell = _HEAD.pack, buf.write, buf.tell
    for channel, log, pub, seq, data in messages:
        if stats.message_count == 0:
            stats.message_start_time = log
        elif log < stats.message_start_time:
            stats.message_start_time = log
        if log > stats.message_end_time:
            stats.message_end_time = log
        counts[channel] += 1
        stats.message_count += 1
        if chunk.num_messages == 0:
            chunk.message_start_time = log
        elif log < chunk.message_start_time:
            chunk.message_start_time = log
        if log > chunk.message_end_time:
            chunk.message_end_time = log
        index = chunk.message_indices.get(channel)
        if not index:
            index = chunk.message_indices[channel] = MessageIndex(channel_id=channel, records=[])
        offset = tell()
        index.records.append((log, offset))
        chunk.num_messages += 1
        write(pack(_MESSAGE_OPCODE, _FIXED + len(data), channel, seq, log, pub))
        write(data)
        if offset + 9 + _FIXED + len(data) > limit:
            finalize()
            # the chunk builder starts a new buffer for the next chunk
            buf = chunk.record_writer._buffer
            write, tell = buf.write, buf.tell
