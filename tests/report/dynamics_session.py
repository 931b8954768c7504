"""A recorded 3-RPS session whose actuators are too weak for parts of its trajectory (the
rps3_bench rig with `force_limit_n` lowered), and copies of it with its /sim/dynamics topic
dropped or edited: shared by the recorded-dynamics tests and their bad-input cases."""

from __future__ import annotations

import json
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import Writer

from hil.cli import main

RIGS = Path(__file__).resolve().parents[2] / "rigs"
# At the platform's start pose each leg carries about 3.73 N of its weight: a 3.75 N limit holds
# it there and saturates some legs along the sine's lower poses (leg 3 first).
WEAK_LIMIT_N = 3.75
SESSION_S = 2.0


def weak_rig(folder: Path, limit_n: float = WEAK_LIMIT_N) -> Path:
    text = (RIGS / "rps3_bench.toml").read_text()
    assert "force_limit_n = 75.0" in text
    path = folder / "weak.toml"
    path.write_text(text.replace("force_limit_n = 75.0", f"force_limit_n = {limit_n!r}"))
    return path


def record_session(folder: Path, rig_path: Path, seconds: float = SESSION_S, trajectory: str = "sine") -> Path:
    out = folder / "s.mcap"
    assert main(["run", "--emulate", "--rig", str(rig_path), "--duration", str(seconds), "--trajectory", trajectory,
                 "--out", str(out), "--no-progress"]) == 0
    return out


def topic_messages(path: Path, topic: str) -> list[dict]:
    with open(path, "rb") as fh:
        return [json.loads(m.data) for _s, _c, m in make_reader(fh).iter_messages(topics=[topic])]


def rewrite_topic(src: Path, dst: Path, topic: str, edit) -> None:
    """Copy a recording record for record, each message of `topic` through `edit(index, doc)`:
    a dict (re-encoded), bytes (written as they are) or None (dropped; with every message
    dropped the channel is left out too, as in a recording made before the topic existed)."""
    with open(src, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        messages = list(reader.iter_messages(log_time_order=False))
    edited, index = [], 0
    for _schema, channel, message in messages:
        data = message.data
        if channel.topic == topic:
            new = edit(index, json.loads(data))
            index += 1
            if new is None:
                continue
            data = new if isinstance(new, bytes) else json.dumps(new, separators=(",", ":")).encode()
        edited.append((channel, message, data))
    kept = {c.id for c, _m, _d in edited}
    with open(dst, "wb") as out:
        writer = Writer(out)
        writer.start()
        schemas = {sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        channels = {cid: writer.register_channel(c.topic, c.message_encoding, schemas[c.schema_id])
                    for cid, c in summary.channels.items() if cid in kept}
        for channel, message, data in edited:
            writer.add_message(channels[channel.id], message.log_time, data, message.publish_time)
        for name, values in metadata:
            writer.add_metadata(name, values)
        writer.finish()
