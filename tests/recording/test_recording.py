"""Crash-safe MCAP recording: schemas, CRCs, independent readers, rename on end, recovery."""

import json
import os
import signal
import subprocess
import sys
import time

import jsonschema
import pytest
from mcap.reader import make_reader

from hil.host.recording import PART_SUFFIX, Recorder, RecordingError, schema_of_topic
from hil.host.recovery import recover

SAMPLE = {"t_us": 0, "t_device_us": 0, "seq": 0, "imu": list(range(24)), "pot": [1, 2, 3], "drive": [0, -5, 7],
          "state": 15}


def _write_session(path, n=3000, flush_interval_s=0.5, chunk_size=16 * 1024):
    rec = Recorder(path, flush_interval_s=flush_interval_s, chunk_size=chunk_size)
    rec.metadata("rig", {"toml": "[rig]\nname = 'x'\n"})
    rec.metadata("session", {"configuration": {"rate_hz": 200.0}})
    for i in range(n):
        t = 1_000_000_000 + i * 5_000_000
        rec.write("/device/sample", {**SAMPLE, "t_us": i * 5000, "t_device_us": i * 5000, "seq": i}, t, i * 5_000_000)
        rec.write("/imu/leg1", {"t_us": i * 5000, "accel_mps2": [0.1, 9.8, None], "gyro_dps": [0, 0, i * 0.01],
                                "valid": True}, t, i * 5_000_000)
        rec.write_wire("/wire/rx", bytes([i & 0xFF, 0, 7]), t)
    return rec


def _read_all(path):
    with open(path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        messages = [(ch.topic, msg.log_time, msg.data, schema) for schema, ch, msg in reader.iter_messages(log_time_order=False)]
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    return messages, metadata


def test_messages_follow_their_json_schemas_and_crcs_are_valid(tmp_path):
    path = tmp_path / "s.mcap"
    rec = _write_session(path, n=200)
    rec.write("/camera/image", {"timestamp": {"sec": 1, "nsec": 5}, "frame_id": "camera", "data": "AAEC",
                                "format": "jpeg"}, 5, 5)
    rec.write("/sim/truth", {"t_us": 1, "x_mm": 200.0, "y_mm": 150.0, "gamma_deg": 20.0,
                             "length_mm": [200.0, 210.0, 220.0], "angle_deg": [35.0, 110.0, -25.0, 20.0]}, 6, 6)
    assert rec.part_path.exists() and not path.exists()
    rec.close()
    assert path.exists() and not rec.part_path.exists()
    messages, metadata = _read_all(path)
    assert len(messages) == 602
    validators = {}
    for topic, _, data, schema in messages:
        assert schema.encoding == "jsonschema" and schema.name == schema_of_topic(topic)
        if schema.name not in validators:
            validators[schema.name] = jsonschema.Draft202012Validator(json.loads(schema.data))
        validators[schema.name].validate(json.loads(data))
    assert [t for t, *_ in messages if t == "/camera/image"] and metadata["rig"]["toml"].startswith("[rig]")
    assert json.loads(metadata["session"]["configuration"]) == {"rate_hz": 200.0}


def test_unknown_topic_is_refused(tmp_path):
    with Recorder(tmp_path / "s.mcap") as rec:
        with pytest.raises(RecordingError, match="no schema"):
            rec.write("/nonsense", {}, 0)


def test_an_exception_inside_the_session_still_finishes_and_renames(tmp_path):
    path = tmp_path / "s.mcap"
    with pytest.raises(ZeroDivisionError):
        with _write_session(path, n=50):
            1 / 0
    assert path.exists() and not (tmp_path / ("s.mcap" + PART_SUFFIX)).exists()
    assert len(_read_all(path)[0]) == 150


def test_typescript_reader_agrees_with_the_python_reader(tmp_path, mcap_js):
    path = tmp_path / "s.mcap"
    _write_session(path, n=2000).close()
    messages, metadata = _read_all(path)
    seen = mcap_js(path)
    assert seen["messages"] == seen["streamMessages"] == len(messages) == 6000
    assert seen["sawFooter"]
    assert seen["topics"] == {"/device/sample": 2000, "/imu/leg1": 2000, "/wire/rx": 2000}
    assert sorted(seen["metadata"]) == sorted(metadata)


def test_recover_salvages_a_prefix_of_complete_chunks_at_any_cut(tmp_path):
    full = tmp_path / "full.mcap"
    _write_session(full, n=2000).close()
    original, _ = _read_all(full)
    data = full.read_bytes()
    last = -1
    for fraction in (0.05, 0.2, 0.37, 0.5, 0.81, 0.99):
        part = tmp_path / f"cut{fraction}.mcap{PART_SUFFIX}"
        part.write_bytes(data[: int(len(data) * fraction)])
        report = recover(part)
        got, metadata = _read_all(report.output)
        assert "rig" in metadata and "recovery" in metadata
        assert [m[:3] for m in got] == [m[:3] for m in original[: len(got)]]  # exactly a prefix
        assert len(got) >= last
        last = len(got)
    assert last > 0.9 * len(original)


def test_recover_restores_a_recording_killed_with_sigkill(tmp_path, mcap_js):
    path = tmp_path / "killed.mcap"
    code = f"""
import sys, time
sys.path.insert(0, {str(os.getcwd())!r})
from hil.host.recording import Recorder
rec = Recorder({str(path)!r}, flush_interval_s=0.1, chunk_size=1 << 20)
rec.metadata("rig", {{"toml": "x"}})
i = 0
while True:
    rec.write("/imu/leg1", {{"t_us": i, "accel_mps2": [0, 9.8, 0], "gyro_dps": [0, 0, 0], "valid": True}}, i, i)
    i += 1
    if i == 3000:
        print("ready", flush=True)
    if i > 3000:
        time.sleep(0.0002)
"""
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    time.sleep(0.5)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    part = tmp_path / ("killed.mcap" + PART_SUFFIX)
    assert part.exists() and not path.exists()
    done = subprocess.run([sys.executable, "-m", "hil", "recover", str(part)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "recovered" in done.stdout
    messages, metadata = _read_all(path)
    times = [t for _, t, _, _ in messages]
    assert times == list(range(len(times)))  # everything up to the last flushed chunk, in order
    assert len(times) >= 3000
    assert mcap_js(path)["messages"] == len(times)


def test_recover_refuses_what_it_cannot_name(tmp_path):
    with pytest.raises(RecordingError, match="no such file"):
        recover(tmp_path / "missing.mcap.part")
    with pytest.raises(RecordingError, match=r"\.part"):
        recover(tmp_path / "plain.mcap")
