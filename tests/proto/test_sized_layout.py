"""The rig-sized layout (protocol 2.0, messages.toml): arrays carry their counts, SAMPLE's
size follows 7 + 12·n_imu + 3·n_act, and the generated codec decodes what it encodes, for
a 3-RPR and a 6-UPS shape. The sizes PROTOCOL.md states are those of frames encoded here
by an independent COBS/CRC reference."""

import re

import numpy as np
import pytest

from firmware_proto import generate
from firmware_proto.codegen import docs as generate_docs
from firmware_proto import messages as live
from firmware_proto.schema import load_schema
from tests.proto.reference import cobs_encode, crc16_ccitt_false


@pytest.fixture(scope="module")
def v2():
    schema = load_schema()
    assert schema.major == 2
    return schema, live


def _wire(msg_id: int, payload: bytes, seq: int = 0) -> bytes:
    raw = bytes([msg_id, 0, seq & 0xFF, seq >> 8]) + payload
    crc = crc16_ccitt_false(raw)
    return cobs_encode(raw + bytes([crc >> 8, crc & 0xFF])) + b"\x00"


@pytest.mark.parametrize("n_imu, n_act, wire_bytes", [(4, 3, 72), (7, 6, 117), (0, 0, 15), (8, 8, 135)])
def test_sample_size_follows_from_its_counts(v2, n_imu, n_act, wire_bytes):
    schema, m = v2
    rng = np.random.default_rng(n_imu * 10 + n_act)
    msg = m.Sample(t_us=123, imu=tuple(int(v) for v in rng.integers(-32768, 32768, 6 * n_imu)),
                   pot=tuple(int(v) for v in rng.integers(0, 1024, n_act)),
                   drive=tuple(int(v) for v in rng.integers(-127, 128, n_act)),
                   state=int(m.SampleState.OVERRUN) | (1 << n_imu) - 1)
    payload = msg.encode_payload()
    assert len(payload) == 7 + 12 * n_imu + 3 * n_act
    assert payload[4] == n_imu | n_act << 4
    assert len(_wire(m.Sample.MSG_ID, payload)) == wire_bytes == generate_docs.wire_size(schema, "SAMPLE", n_imu=n_imu, n_act=n_act)
    assert m.Sample.decode_payload(payload) == msg
    frame = m.Sample.decode_frame(bytes([m.Sample.MSG_ID, 0, 5, 0]) + payload + b"\0\0")  # CRC unchecked here
    assert frame.msg == msg and frame.seq == 5


def test_planar_sample_stays_within_72_bytes_and_the_6ups_fits_the_payload_limit(v2):
    schema, _ = v2
    assert generate_docs.wire_size(schema, "SAMPLE", n_imu=4, n_act=3) <= 72
    assert schema.by_name("SAMPLE").max_payload <= schema.max_payload
    assert generate_docs.rate_per_s(generate_docs.wire_size(schema, "SAMPLE", n_imu=7, n_act=6), 1_000_000) == 854
    assert generate_docs.rate_per_s(generate_docs.wire_size(schema, "SAMPLE", n_imu=7, n_act=6), 115_200) == 98


@pytest.mark.parametrize("kwargs, needle", [
    (dict(imu=(0,) * 5, pot=(1,), drive=(1,)), "not a multiple of 6"),
    (dict(imu=(), pot=(1, 2), drive=(1,)), "sized by n_act"),
    (dict(imu=(0,) * 54, pot=(), drive=()), "at most 8"),
])
def test_inconsistent_or_oversized_arrays_are_refused_naming_the_field(v2, kwargs, needle):
    _, m = v2
    with pytest.raises(Exception, match=needle):
        m.Sample(**kwargs).encode_payload()


def test_a_count_over_its_maximum_or_a_length_that_disagrees_is_a_length_error(v2):
    _, m = v2
    good = m.Sample(imu=(0,) * 24, pot=(1, 2, 3), drive=(0, 0, 0)).encode_payload()
    bad_count = good[:4] + bytes([0x39]) + good[5:]  # n_imu 9 > 8
    with pytest.raises(Exception, match="maximum"):
        m.Sample.decode_payload(bad_count)
    with pytest.raises(Exception, match="expected"):
        m.Sample.decode_payload(good[:-1])


def test_enums_are_generated_with_the_declared_values(v2):
    schema, m = v2
    for e in schema.enums:
        cls = getattr(m, e.name)
        assert {v.name: v.value for v in e.values} == {k: int(cls[k]) for k in cls.__members__}


def test_protocol_md_states_the_sizes_of_encoded_frames(v2):
    """PROTOCOL.md section 1's table: each row's wire bytes are those of a frame this test
    encodes with the rig's counts, and its rates follow from 10 bits a byte."""
    schema, m = v2
    text = generate.PROTOCOL_MD.read_text(encoding="utf-8")
    rows = re.findall(r"^\| ([^|]+) \| (SAMPLE(?:_POTS)?) \| (\d+) \| (\d+) \| (\d+) \| (\d+) \|$", text, re.M)
    counts = {r: (n_imu, n_act) for r, n_imu, n_act in generate_docs.SIZED_RIGS}
    assert len(rows) == 2 * len(counts)
    for rig, name, payload, wire, fast, slow in rows:
        n_imu, n_act = counts[rig.strip()]
        if name == "SAMPLE":
            msg = m.Sample(imu=(0,) * 6 * n_imu, pot=(0,) * n_act, drive=(0,) * n_act)
        else:
            msg = m.SamplePots(pot=(0,) * n_act, drive=(0,) * n_act)
        frame = _wire(msg.MSG_ID, msg.encode_payload())
        assert (int(payload), int(wire)) == (len(msg.encode_payload()), len(frame))
        assert (int(fast), int(slow)) == (100_000 // len(frame), 11_520 // len(frame))
    assert "**72 bytes on the wire**" in text and "**117 bytes**" in text
