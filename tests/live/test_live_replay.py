"""`hil replay --live`: the recording and the replayed estimates, streamed to a viewer."""

from __future__ import annotations

import json
import threading
from collections import Counter

import pytest

pytest.importorskip("foxglove")
pytest.importorskip("websockets")

from hil.cli import main as hil_main  # noqa: E402
from tests.live.test_live_session import RIG, free_port, recorded  # noqa: E402
from tests.live.wsclient import Viewer  # noqa: E402


def test_replay_live_streams_the_recording_and_the_replayed_estimates_at_their_log_times(tmp_path, capfd):
    session = tmp_path / "s.mcap"
    assert hil_main(["run", "--emulate", "--rig", RIG, "--duration", "1", "--rate", "100", "--out", str(session),
                     "--no-progress"]) == 0
    port = free_port()
    viewer = Viewer(f"ws://127.0.0.1:{port}")
    stop = threading.Event()

    def view():
        viewer.connect(timeout_s=60)
        viewer.subscribe_advertised(settle_s=0.1)
        viewer.read_until(stop)

    thread = threading.Thread(target=view, daemon=True)
    thread.start()
    out = tmp_path / "replay"
    assert hil_main(["replay", str(session), "--out", str(out), "--live", f"127.0.0.1:{port}", "--speed", "5"]) == 0
    stop.set()
    thread.join(timeout=20)
    viewer.close()
    capfd.readouterr()
    expected = Counter()
    for path in (session, out / "estimates.mcap"):
        for topic, log_ns, data in recorded(path):
            if not topic.startswith("/wire/"):
                expected[(topic, log_ns, data)] += 1
    got = Counter((m.topic, m.log_time_ns, m.payload) for m in viewer.messages)
    assert got and not got - expected  # nothing the files do not hold
    topics = Counter(m.topic for m in viewer.messages)
    n_samples = sum(1 for t, _, _ in recorded(session) if t == "/device/sample")
    # the viewer subscribes while the replay runs, before streaming starts: it gets everything
    assert topics["/device/sample"] == n_samples
    assert topics["/replay/pose/nr"] == n_samples
    assert json.loads(next(m.payload for m in viewer.messages if m.topic == "/replay/pose/nr"))["method"] == "nr"
