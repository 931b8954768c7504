"""Bad inputs of the recorded actuator forces (SIM_DYNAMICS, /sim/dynamics): a malformed topic in
a recording is refused by replay and report in one line naming the file, topic, message and key,
and nothing is written; a truncated SIM_DYNAMICS frame on the wire is a counted decode error."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import pytest

from firmware_proto import encode_frame, encode_raw
from firmware_proto.codec import OK, classify
from firmware_proto import messages as m
from tests.badinput.conftest import Case, check_case, parametrize, run_hil
from tests.report.dynamics_session import record_session, rewrite_topic, topic_messages, weak_rig

_SESSION: dict[str, Path] = {}


@pytest.fixture(scope="module", autouse=True)
def _weak_session(tmp_path_factory):
    folder = tmp_path_factory.mktemp("dynamics_session")
    _SESSION["path"] = record_session(folder, weak_rig(folder), seconds=1.0)


def _edited(index_of_bad: int, change):
    """Setup: s.mcap, the session with message `index_of_bad` of /sim/dynamics changed."""
    def setup(tmp: Path) -> None:
        def edit(i, doc):
            return change(dict(doc)) if i == index_of_bad else doc
        rewrite_topic(_SESSION["path"], tmp / "s.mcap", "/sim/dynamics", edit)
    return setup


def _with(key, value):
    return lambda doc: {**doc, key: value}


def _without(key):
    return lambda doc: {k: v for k, v in doc.items() if k != key}


FOREIGN = "(not what hil records: a foreign or damaged recording)"
CASES = [
    Case("replay-dynamics-got-not-a-list", ["replay", "s.mcap", "--out", "r"],
         f"hil: error: s.mcap: topic /sim/dynamics message 0: key 'force_got' must be a list of 1 to 8 numbers, "
         f"got \"3.7\" {FOREIGN}", setup=_edited(0, _with("force_got", "3.7"))),
    Case("replay-dynamics-needed-holds-text", ["replay", "s.mcap", "--out", "r"],
         f"hil: error: s.mcap: topic /sim/dynamics message 5: key 'force_needed' must be a list of 1 to 8 numbers, "
         f"got [\"NaN\", 1.0, 2.0] {FOREIGN}", setup=_edited(5, _with("force_needed", ["NaN", 1.0, 2.0]))),
    Case("replay-dynamics-saturated-out-of-range", ["replay", "s.mcap", "--out", "r"],
         f"hil: error: s.mcap: topic /sim/dynamics message 2: key 'saturated' must be an integer 0 to 255, got 300 "
         f"{FOREIGN}", setup=_edited(2, _with("saturated", 300))),
    Case("replay-dynamics-saturated-missing", ["replay", "s.mcap", "--out", "r"],
         f"hil: error: s.mcap: topic /sim/dynamics message 7: missing key 'saturated' {FOREIGN}",
         setup=_edited(7, _without("saturated"))),
    Case("replay-dynamics-sized-for-another-rig", ["replay", "s.mcap", "--out", "r"],
         "hil: error: s.mcap: topic /sim/dynamics message 3: force_needed has 2 values, the rig has 3 actuators",
         setup=_edited(3, _with("force_needed", [1.0, 2.0]))),
    Case("replay-dynamics-not-json", ["replay", "s.mcap", "--out", "r"],
         f"hil: error: s.mcap: topic /sim/dynamics message 4: not JSON {FOREIGN}",
         setup=_edited(4, lambda doc: b"{\"t_us\": 1, \"force")),
    Case("report-dynamics-got-too-long", ["report", "s.mcap", "--out", "rep"],
         f"hil: error: s.mcap: topic /sim/dynamics message 1: key 'force_got' must be a list of 1 to 8 numbers, "
         f"got [0, 0, 0, 0, 0, 0, 0, 0, 0] {FOREIGN}", setup=_edited(1, _with("force_got", [0] * 9))),
]


@parametrize(CASES)
def test_bad_recorded_dynamics(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)


def test_a_truncated_sim_dynamics_frame_is_a_counted_decode_error_never_a_crash(tmp_path, capfd):
    good = m.SimDynamics(t_us=10, force_needed=(5.0, -4.0, 1.0), force_got=(3.75, -3.75, 1.0), saturated=0x03)
    payload = good.encode_payload()
    capture = (encode_frame(good, 1) + encode_raw(m.SimDynamics.MSG_ID, 0, 2, payload[:-4])
               + encode_raw(m.SimDynamics.MSG_ID, 0, 3, payload[:5])  # the count byte gone too
               + encode_frame(good, 4))
    (tmp_path / "cap.bin").write_bytes(capture)
    code, out, err = run_hil(["proto", "decode", "cap.bin"], capfd=capfd, cwd=tmp_path)
    assert code == 0 and "Traceback" not in err, err
    lines = [json.loads(line) for line in out.splitlines()]
    decoded = [ln for ln in lines if "summary" not in ln]
    assert [d["seq"] for d in decoded] == [1, 4]
    assert all(d["fields"]["force_got"] == [3.75, -3.75, 1.0] and d["fields"]["saturated"] == 3 for d in decoded)
    summary = lines[-1]["summary"]
    assert summary["length"] == 2 and summary["frames"] == 2 and summary["messages"] == {"SIM_DYNAMICS": 2}


def _cut_one_dynamics_frame(tmp: Path) -> None:
    """s.mcap: the session with the first SIM_DYNAMICS frame wholly inside one /wire/rx chunk
    re-encoded with 4 payload bytes fewer (valid COBS and CRC: a length error)."""
    done = []

    def edit(_i, doc):
        if done:
            return doc
        segments = base64.b64decode(doc["data_b64"]).split(b"\0")
        for k, seg in enumerate(segments[1:-1], start=1):  # delimited on both sides in this chunk
            status, frame = classify(seg)
            if status == OK and isinstance(frame.msg, m.SimDynamics):
                segments[k] = encode_raw(m.SimDynamics.MSG_ID, 0, frame.seq, frame.msg.encode_payload()[:-4])[:-1]
                done.append(frame.seq)
                return {"data_b64": base64.b64encode(b"\0".join(segments)).decode("ascii")}
        return doc

    rewrite_topic(_SESSION["path"], tmp / "s.mcap", "/wire/rx", edit)
    assert done


def test_a_recording_with_a_truncated_sim_dynamics_on_the_wire_still_replays(tmp_path, capfd):
    """Replay reads the recorded topic; the wire's copy of the frame, cut short, is one more
    counted length error of the capture, never fatal."""
    _cut_one_dynamics_frame(tmp_path)
    code, out, err = run_hil(["proto", "decode", "s.mcap", "--summary-only"], capfd=capfd, cwd=tmp_path)
    assert code == 0, err
    summary = json.loads(out.splitlines()[-1])["summary"]
    recorded = len(topic_messages(tmp_path / "s.mcap", "/sim/dynamics"))
    assert summary["length"] == 1 and summary["messages"]["SIM_DYNAMICS"] == recorded - 1
    code, out, err = run_hil(["replay", "s.mcap", "--out", "r"], capfd=capfd, cwd=tmp_path)
    assert code == 0 and "Traceback" not in err, err
    dyn = json.loads((tmp_path / "r" / "metrics.json").read_text())["dynamics"]
    assert dyn["source"] == "recorded" and dyn["samples_without_record"] == 0
