"""The golden vectors against an independent reference encoder, the Python codec and the C codec."""

import json
import math

import pytest

from firmware_proto import StreamDecoder, decode_capture, decode_capture_arrays, encode_frame, message_fields, message_from_fields, messages
from firmware_proto.vectors import VECTORS_JSON, render

from .c_tools import run_tool
from .reference import crc16_ccitt_false, load_schema, wire

VECTORS = json.loads(VECTORS_JSON.read_text())
FRAMES = VECTORS["frames"]
STREAMS = VECTORS["streams"]


def test_reference_crc_matches_the_catalogue_check_value():
    assert crc16_ccitt_false(b"123456789") == 0x29B1


def test_vectors_file_is_current():
    assert VECTORS_JSON.read_text() == render(), "run python -m firmware_proto.vectors"


def test_vectors_cover_every_message_and_the_edge_cases():
    assert {v["message"] for v in FRAMES} == set(messages.BY_NAME)
    payloads = [bytes.fromhex(v["wire"]) for v in FRAMES]
    assert all(p.count(0) == 1 and p.endswith(b"\x00") for p in payloads)
    # zero bytes inside payloads, all-0xFF payloads, the longest message
    raw_payloads = {v["name"]: _payload(v) for v in FRAMES}
    assert sum(1 for p in raw_payloads.values() if 0 in p) >= 5
    assert sum(1 for p in raw_payloads.values() if p and set(p) == {0xFF}) >= 8
    longest = max(cls.PAYLOAD_MAX for cls in messages.MESSAGES)
    assert max(len(p) for p in raw_payloads.values()) == longest
    assert {"crc", "cobs", "length", "unknown_id", "oversize", "incompatible", "truncated"} <= {
        k for s in STREAMS for k, v in s["counters"].items() if v and k not in ("frames", "bytes")
    }


def _payload(vector) -> bytes:
    from firmware_proto.framing import cobs_decode

    return cobs_decode(bytes.fromhex(vector["wire"])[:-1])[4:-2]


@pytest.mark.parametrize("vector", FRAMES, ids=lambda v: v["name"])
def test_wire_bytes_match_the_reference_encoder(vector):
    assert wire(vector["message"], vector["seq"], vector["flags"], vector["fields"]).hex() == vector["wire"]


@pytest.mark.parametrize("vector", FRAMES, ids=lambda v: v["name"])
def test_python_codec_encodes_and_decodes_each_vector(vector):
    msg = message_from_fields(vector["message"], vector["fields"])
    assert encode_frame(msg, vector["seq"], vector["flags"]).hex() == vector["wire"]
    frames = StreamDecoder().feed(bytes.fromhex(vector["wire"]))
    assert len(frames) == 1
    frame = frames[0]
    assert (frame.msg.NAME, frame.seq, frame.flags) == (vector["message"], vector["seq"], vector["flags"])
    assert message_fields(frame.msg) == vector["fields"]


@pytest.mark.parametrize("stream", STREAMS, ids=lambda s: s["name"])
def test_python_decoders_give_the_stream_counters(stream):
    data = bytes.fromhex(stream["wire"])
    expected_frames = [(f["message"], f["seq"], f["flags"], f["fields"]) for f in stream["frames"]]
    for chunk in (1, 2, 7, len(data)):
        decoder = StreamDecoder()
        got = []
        for i in range(0, len(data), chunk):
            got += decoder.feed(data[i : i + chunk])
        decoder.flush()
        assert decoder.counters.as_dict() == stream["counters"], f"chunk size {chunk}"
        assert [(f.msg.NAME, f.seq, f.flags, message_fields(f.msg)) for f in got] == expected_frames
    for frames, counters in (decode_capture(data), (decode_capture_arrays(data).frames(), decode_capture_arrays(data).counters)):
        assert counters.as_dict() == stream["counters"]
        assert [(f.msg.NAME, f.seq, f.flags, message_fields(f.msg)) for f in frames] == expected_frames


def _flat(message: str, fields: dict) -> list:
    """Field values in layout order, as proto_tool takes them (bytes: length, then bytes;
    a count field: its counts, from the lengths of the arrays they size)."""
    out = []
    msg = load_schema().by_name(message)
    for f in msg.fields:
        if f.is_carrier:
            for c in f.counts:
                sized = next(g for g in msg.fields if g.count_name == c.name)
                out.append(len(fields[sized.name]) // sized.per)
            continue
        v = fields[f.name]
        ftype = f.type
        if ftype.startswith("bytes"):
            b = bytes.fromhex(v)
            out += [len(b), *b]
        elif isinstance(v, list):
            out += [math.nan if x is None else x for x in v]
        else:
            out.append(math.nan if v is None else v)
    return out


def check_line(message: str, seq: int, flags: int, fields: dict, wire_hex: str) -> str:
    values = _flat(message, fields)
    return f"E {wire_hex} {message} {flags} {seq} {len(values)} " + " ".join(repr(float(v)) if isinstance(v, float) else str(v) for v in values)


@pytest.mark.parametrize("tool", ["proto_tool", "proto_tool_avrcrc"], ids=["table_crc", "avr_crc"])
def test_c_codec_encodes_decodes_and_counts_every_vector(c_programs, tool):
    lines = [check_line(v["message"], v["seq"], v["flags"], v["fields"], v["wire"]) for v in FRAMES]
    for s in STREAMS:
        c = s["counters"]
        counts = [c[k] for k in ("frames", "crc", "cobs", "length", "unknown_id", "oversize", "incompatible", "truncated")]
        lines.append(f"S {s['wire']} " + " ".join(map(str, counts)))
    out = run_tool(c_programs, ["check"], ("\n".join(lines) + "\n").encode(), tool=tool)
    assert out.strip().splitlines()[-1] == f"ok {len(lines)} failed 0"


def test_c_checker_rejects_a_wrong_vector(c_programs):
    v = FRAMES[0]
    wrong = v["wire"][:-6] + ("00" if v["wire"][-6:-4] != "00" else "11") + v["wire"][-4:]
    import subprocess

    result = subprocess.run(
        [str(c_programs / "proto_tool"), "check"],
        input=(check_line(v["message"], v["seq"], v["flags"], v["fields"], wrong) + "\n").encode(),
        capture_output=True,
    )
    assert result.returncode == 1
    assert b"C encodes" in result.stdout
