"""Replay refuses, in one line naming what is wrong, a recording it cannot trust: a damaged
chunk (with the time range lost and the recover hint), a cut-short file, another tool's MCAP,
and our topics carrying JSON we never write (topic and first bad message index)."""

import json
import re

import pytest

from hil.host.mcap_json import RecordingReadError
from hil.host.recorded import read_recording

from .recordings import chunk_spans, damage_chunk, foreign_mcap, rewrite, session_bytes


def _write(tmp_path, data, name="s.mcap"):
    path = tmp_path / name
    path.write_bytes(data)
    return path


def test_the_intact_recording_reads(tmp_path):
    rec = read_recording(_write(tmp_path, session_bytes()))
    assert rec.rx_chunks > 0 and "rig" in rec.metadata


@pytest.mark.parametrize("which", ["second", "before last"])
def test_a_damaged_chunk_names_the_time_range_it_held(tmp_path, which):
    # (the first chunk holds the device info only, which replay does not read)
    data = session_bytes()
    spans = chunk_spans(data)
    number = 2 if which == "second" else len(spans) - 1
    path = _write(tmp_path, damage_chunk(data, number))
    start_ns = min(s[2] for s in spans)
    lo, hi = ((spans[number - 1][2] - start_ns) * 1e-9, (spans[number - 1][3] - start_ns) * 1e-9)
    with pytest.raises(RecordingReadError) as info:
        read_recording(path)
    assert re.fullmatch(
        re.escape(f"{path}: damaged chunk {number} of {len(spans)} (") + "(CRC mismatch|zstd decompression failed)"
        + re.escape(f"): the messages recorded from {lo:.3f} s to {hi:.3f} s are unreadable; "
                    f"run `hil recover {path}` to keep its intact chunks"), str(info.value)), str(info.value)


def test_a_damaged_last_chunk_is_read_up_to_the_damage_naming_the_time_lost(tmp_path):
    data = session_bytes()
    spans = chunk_spans(data)
    number = len(spans)
    path = _write(tmp_path, damage_chunk(data, number))
    intact = read_recording(_write(tmp_path, data, "intact.mcap"))
    start_ns = min(s[2] for s in spans)
    lo, hi = ((spans[-1][2] - start_ns) * 1e-9, (spans[-1][3] - start_ns) * 1e-9)
    rec = read_recording(path)
    assert re.fullmatch(
        re.escape(f"{path}: damaged last chunk {number} of {number} (") + "(CRC mismatch|zstd decompression failed)"
        + re.escape(f"): the messages recorded from {lo:.3f} s to {hi:.3f} s are lost; replayed up to {lo:.3f} s"),
        rec.lost), rec.lost
    # every message before the damaged chunk is there, none after it
    assert 0 < len(rec.rx_bytes) < len(intact.rx_bytes)
    assert intact.rx_bytes.startswith(rec.rx_bytes)
    assert intact.lost is None


@pytest.mark.parametrize("keep", [0.3, 0.9, 0.999])
def test_a_cut_short_recording_gives_the_recover_hint(tmp_path, keep):
    data = session_bytes()
    path = _write(tmp_path, data[: int(len(data) * keep)])
    with pytest.raises(RecordingReadError, match=r"truncated MCAP recording .*; run `hil recover .*` to keep its intact chunks$"):
        read_recording(path)


def test_another_tools_mcap_is_refused_naming_its_topics(tmp_path):
    path = _write(tmp_path, foreign_mcap())
    with pytest.raises(RecordingReadError) as info:
        read_recording(path)
    assert str(info.value) == f"{path}: no /wire/rx topic (a foreign recording? its topics: /camera/points, /lidar)"


def _bad_json(topic, at, value):
    def change(t, index, data):
        if t != topic or index != at:
            return data
        return value(json.loads(data)) if callable(value) else value
    return change


@pytest.mark.parametrize("topic, at, value, problem", [
    ("/wire/rx", 3, b"\xff\xfe not json", "not JSON"),
    ("/wire/rx", 0, lambda d: json.dumps({k: v for k, v in d.items() if k != "data_b64"}).encode(),
     "missing key 'data_b64'"),
    ("/wire/rx", 5, lambda d: json.dumps({**d, "data_b64": "%%%"}).encode(), "key 'data_b64' must be base64 text, got \"%%%\""),
    ("/device/sample", 7, lambda d: json.dumps({**d, "t_us": "12"}).encode(), "key 't_us' must be an integer, got \"12\""),
    ("/estimate/live", 2, b"[1, 2]", "expected a JSON object, got list"),
])
def test_our_topics_with_json_we_never_write_name_the_topic_and_message(tmp_path, topic, at, value, problem):
    path = _write(tmp_path, rewrite(session_bytes(), _bad_json(topic, at, value)))
    with pytest.raises(RecordingReadError) as info:
        read_recording(path)
    assert str(info.value) == (f"{path}: topic {topic} message {at}: {problem} (not what hil records: "
                               "a foreign or damaged recording)")


def test_hil_replay_of_a_recording_ending_in_a_damaged_chunk_replays_up_to_it_with_one_warning(tmp_path, capfd):
    from hil.cli import main

    data = session_bytes()
    path = _write(tmp_path, damage_chunk(data, len(chunk_spans(data))))
    assert main(["replay", str(path), "--out", str(tmp_path / "out")]) == 0
    err = capfd.readouterr().err
    warnings = [line for line in err.splitlines() if line.startswith("hil: warning:")]
    assert len(warnings) == 1 and f"{path}: damaged last chunk" in warnings[0] and "are lost; replayed up to" in warnings[0]
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["sampling"]["samples"] > 0
    assert (tmp_path / "out" / "estimates.csv").is_file() and (tmp_path / "out" / "estimates.mcap").is_file()
