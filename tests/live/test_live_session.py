"""`hil run --emulate --live`: a real WebSocket viewer against the recording of the same session."""

from __future__ import annotations

import json
import socket
import threading
import time
from collections import Counter
from pathlib import Path

import jsonschema
import pytest

pytest.importorskip("foxglove")
pytest.importorskip("websockets")

from mcap.reader import make_reader  # noqa: E402

from hil.cli import main as hil_main  # noqa: E402
from hil.host.recording import TOPIC_SCHEMAS, schema_of_topic  # noqa: E402
from tests.live.wsclient import Viewer  # noqa: E402

RIG = "planar_3rpr_paper"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def recorded(path: Path) -> list[tuple[str, int, bytes]]:
    with open(path, "rb") as f:
        return [(ch.topic, msg.log_time, msg.data) for _, ch, msg in make_reader(f).iter_messages()]


def device_sent_and_recorded(path: Path) -> tuple[int, int]:
    """The device's own final count of SAMPLEs sent, and the samples in the recording."""
    sent, samples = None, 0
    for topic, _, data in recorded(path):
        if topic == "/device/status":
            sent = json.loads(data)["device"]["samples_sent"]
        elif topic == "/device/sample":
            samples += 1
    return sent, samples


def run_with_viewer(tmp_path: Path, capfd, *, rate: float = 200.0, duration: float = 2.5,
                    viewer_action=None, rcvbuf: int | None = None, read: bool = True):
    """One emulated session served live, with a viewer reading it in a thread (or stalled)."""
    port = free_port()
    out = tmp_path / "s.mcap"
    viewer = Viewer(f"ws://127.0.0.1:{port}", rcvbuf=rcvbuf)
    stop = threading.Event()
    ready = threading.Event()

    def view():
        viewer.connect()
        viewer.subscribe_advertised()
        if viewer_action is not None:
            viewer_action(viewer)
        ready.set()
        if read:
            viewer.read_until(stop)
        else:
            stop.wait()

    thread = threading.Thread(target=view, daemon=True)
    thread.start()
    rc = hil_main(["run", "--emulate", "--rig", RIG, "--duration", str(duration), "--rate", str(rate),
                   "--out", str(out), "--no-progress", "--live", f"127.0.0.1:{port}"])
    stop.set()
    thread.join(timeout=20)
    viewer.close()
    assert ready.is_set(), "the viewer never connected"
    err = capfd.readouterr().err
    return rc, out, viewer, err


def test_a_reading_viewer_gets_the_recorded_messages_with_their_schemas(tmp_path, capfd):
    rc, out, viewer, err = run_with_viewer(tmp_path, capfd)
    assert rc == 0
    assert viewer.subprotocol == "foxglove.sdk.v1"
    assert viewer.server_info["op"] == "serverInfo"
    by_topic = {ch["topic"]: ch for ch in viewer.channels.values()}
    assert "/wire/rx" not in by_topic and "/wire/tx" not in by_topic
    validators = {}
    for topic, ch in by_topic.items():
        name = schema_of_topic(topic)
        assert ch["schemaName"] == name and ch["encoding"] == "json" and ch["schemaEncoding"] == "jsonschema"
        assert json.loads(ch["schema"]) == {"title": name, **TOPIC_SCHEMAS[name][0]}
        validators[ch["id"]] = jsonschema.Draft202012Validator(json.loads(ch["schema"]))

    rec = recorded(out)
    rec_counts = Counter(topic for topic, _, _ in rec)
    rec_set = Counter(rec)
    live_counts = Counter()
    assert viewer.messages and not viewer.bad_frames
    for m in viewer.messages:
        assert m.channel_id in viewer.channels, "message on a subscription the viewer never made"
        validators[m.channel_id].validate(json.loads(m.payload))
        # the same message, with the same log time, as in the recording
        assert rec_set[(m.topic, m.log_time_ns, m.payload)] > 0, (m.topic, m.log_time_ns)
        live_counts[m.topic] += 1
    for topic, n in live_counts.items():
        assert n <= rec_counts[topic], topic
    samples = rec_counts["/device/sample"]
    assert samples >= 400
    assert live_counts["/device/sample"] >= 0.99 * samples
    assert live_counts["/imu/platform"] >= 0.99 * rec_counts["/imu/platform"]
    assert live_counts["/estimate/live"] >= 0.99 * rec_counts["/estimate/live"]
    assert "live messages dropped: 0 (queue full)" in err


def test_a_viewer_that_stops_reading_costs_live_messages_never_recorded_ones(tmp_path, capfd):
    rc, out, viewer, err = run_with_viewer(tmp_path, capfd, rate=500.0, duration=2.0, rcvbuf=4096, read=False)
    assert rc == 0
    summary = dict(line.split(": ", 1) for line in err.splitlines() if line.startswith("live ") and ": " in line)
    sent, samples = device_sent_and_recorded(out)
    assert samples == sent >= 1000  # zero recording loss
    assert summary["live viewers"] == "1"


def test_a_stalled_viewer_overflows_its_outbox_and_the_recorder_writes_everything(tmp_path):
    from hil.host.live import LiveServer
    from hil.host.recording import Recorder

    live = LiveServer("127.0.0.1", 0, viewer_backlog=64).start()
    viewer = Viewer(live.url, rcvbuf=4096).connect()
    viewer.subscribe_advertised()  # and then never reads again
    n = 20000
    try:
        with Recorder(tmp_path / "r.mcap") as rec:
            rec.add_listener(live.offer)
            for i in range(n):
                rec.write("/device/log", {"level": 1, "text": f"message {i} " + "x" * 200}, log_time_ns=i + 1)
        live.drain()
        deadline = time.monotonic() + 5
        while live.stats.viewer_overflows == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        viewer.close()
        live.close()
    logs = [data for topic, _, data in recorded(tmp_path / "r.mcap") if topic == "/device/log"]
    assert len(logs) == n and json.loads(logs[-1])["text"].startswith(f"message {n - 1} ")
    assert live.stats.offered == n
    assert live.stats.viewer_overflows >= 1


def test_garbage_and_unknown_ops_from_a_viewer_leave_the_session_going(tmp_path, capfd):
    def send_garbage(viewer):
        viewer.send_raw("not json {")
        viewer.send_raw(json.dumps({"op": "launchMissiles"}))
        viewer.send_raw(b"\x99\x00\x01garbage")
        viewer.send_raw(json.dumps({"op": "subscribe", "subscriptions": [{"id": "x", "channelId": None}]}))

    rc, out, viewer, err = run_with_viewer(tmp_path, capfd, duration=1.5, viewer_action=send_garbage)
    assert rc == 0
    sent, samples = device_sent_and_recorded(out)
    assert samples == sent >= 300
    # the server ignored the garbage (the viewer still reads the session) or disconnected it
    assert viewer.closed or sum(m.topic == "/device/sample" for m in viewer.messages) > 0
    assert "Invalid message" not in err  # the SDK's complaints stay off the terminal
