"""`hil replay --live`: stream a recording, and the replay's estimates beside it, to the live view.

The recording and the replay's overlay (estimates.mcap: /replay/pose/*, /replay/orientation/*,
/replay/truth) are merged on their log time and sent at the recorded pace divided by `speed`,
on the same topics and schemas as the files (each file's own schema records, which hil wrote
from hil.host.recording.TOPIC_SCHEMAS and hil.host.replay_outputs.OVERLAY_SCHEMAS), so the
session's Foxglove layout serves the review too.
"""

from __future__ import annotations

import heapq
import time
from pathlib import Path

from hil.host.live import NOT_SERVED, LiveServer

# every channel is advertised first; a viewer already connected subscribes within this time
SETTLE_S = 0.5


def _messages(path: Path):
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        for schema, channel, message in make_reader(stream).iter_messages(log_time_order=True):
            yield message.log_time, channel.topic, schema, message.data


def _advertise(live: LiveServer, paths: list[Path]) -> None:
    from mcap.reader import make_reader

    for path in paths:
        with open(path, "rb") as stream:
            summary = make_reader(stream).get_summary()
        if summary is None:
            continue
        for channel in summary.channels.values():
            schema = summary.schemas.get(channel.schema_id)
            if channel.topic not in NOT_SERVED and schema is not None:
                live.advertise_schema(channel.topic, schema.name, schema.data)


def stream_recordings(live: LiveServer, paths: list[Path], *, speed: float = 1.0,
                      stop=None, settle_s: float = SETTLE_S) -> int:
    """Send every message of `paths` in log-time order, paced at `speed` x the recorded rate;
    returns the number offered. `stop()` returning true ends the stream early."""
    _advertise(live, paths)
    time.sleep(settle_s)
    merged = heapq.merge(*(_messages(p) for p in paths), key=lambda item: item[0])
    first_ns: int | None = None
    start = time.monotonic()
    sent = 0
    for log_ns, topic, schema, data in merged:
        if topic in NOT_SERVED:
            continue
        if first_ns is None:
            first_ns = log_ns
        due = start + (log_ns - first_ns) * 1e-9 / speed
        wait = due - time.monotonic()
        if wait > 0.002:
            time.sleep(wait)
        if stop is not None and stop():
            break
        if schema is not None:
            live.advertise_schema(topic, schema.name, schema.data)
        live.offer(topic, data, log_ns, log_ns)
        sent += 1
    return sent
