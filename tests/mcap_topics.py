"""Reads a recording back per topic, for the session tests of every device kind."""

import base64
import json

from mcap.reader import make_reader


def read_topics(path) -> dict[str, list[dict]]:
    """Every JSON message of the MCAP file at `path`, grouped by topic, CRCs validated."""
    out: dict[str, list[dict]] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        for _, channel, message in reader.iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append(json.loads(message.data))
    return out


def recorded_rx(by_topic) -> bytes:
    """The device-to-host wire bytes as recorded, in order."""
    return b"".join(base64.b64decode(d["data_b64"]) for d in by_topic["/wire/rx"])
