"""Python codec: round trips, framing properties, streaming under any split and any corruption."""

import math
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_proto import (
    FLAGS_INCOMPATIBLE,
    MAX_WIRE,
    Counters,
    ProtocolError,
    StreamDecoder,
    encode_frame,
    messages,
)
from firmware_proto.codec import classify
from firmware_proto.framing import MAX_ENCODED, cobs_decode

from .reference import wire as reference_wire
from .strategies import any_message, frame_header, message_of

FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _same(a, b) -> bool:
    return type(a) is type(b) and a.encode_payload() == b.encode_payload()


@FAST
@given(any_message, frame_header)
def test_every_message_round_trips_through_a_frame(msg, header):
    seq, flags = header
    data = encode_frame(msg, seq, flags)
    frames = StreamDecoder().feed(data)
    assert len(frames) == 1 and _same(frames[0].msg, msg)
    assert (frames[0].seq, frames[0].flags) == (seq, flags)


@FAST
@given(any_message, frame_header)
def test_frames_have_one_delimiter_and_fit_the_maximum(msg, header):
    data = encode_frame(msg, *header)
    assert data.index(0) == len(data) - 1
    assert len(data) <= MAX_WIRE
    assert len(data) == 4 + len(msg.encode_payload()) + 2 + 2  # header, payload, CRC, COBS code, delimiter


@FAST
@given(any_message, frame_header)
def test_frames_match_the_reference_encoder(msg, header):
    from firmware_proto import message_fields

    seq, flags = header
    assert encode_frame(msg, seq, flags) == reference_wire(msg.NAME, seq, flags, message_fields(msg))


def test_sample_with_four_imus_and_three_pots_is_at_most_72_wire_bytes():
    worst = messages.Sample(
        t_us=0xFFFFFFFF, imu=(-1,) * 24, pot=(1023,) * 3, drive=(-127,) * 3, state=0xFFFF
    )
    # 1.0's 70 bytes plus the count byte and the u16 state word
    assert len(encode_frame(worst, 0xFFFF)) == 72


def test_nan_floats_survive_the_round_trip():
    msg = messages.Onboard(1, 5, (math.nan, 1.0, 2.0, 3.0), (math.nan,) * 3, 7)
    got = StreamDecoder().feed(encode_frame(msg, 0))[0].msg
    assert math.isnan(got.angle_deg[0]) and got.angle_deg[1:] == (1.0, 2.0, 3.0)


@pytest.mark.parametrize(
    "msg, needle",
    [
        (messages.Sample(imu=(0,) * 23), "SAMPLE.imu: 23 values is not a multiple of 6"),
        (messages.Sample(pot=(0, 0, 70000), drive=(0, 0, 0)), "SAMPLE.pot: 70000 out of range 0..65535"),
        (messages.Sample(pot=(0, 0, 0), drive=(0, 0)), "SAMPLE.drive: 2 items but pot has 3"),
        (messages.SetTargets(length_um=(0,) * 9), "SET_TARGETS.length_um: 9 items, at most 8"),
        (messages.Ping(host_time_us=-1), "PING.host_time_us: -1 out of range"),
        (messages.Log(text=b"x" * 65), "LOG.text: 65 bytes, at most 64"),
        (messages.Log(text="text"), "LOG.text: expected bytes"),
        (messages.Onboard(angle_deg=(0.0, "a", 0.0, 0.0)), "ONBOARD.angle_deg: 'a' is not a number"),
    ],
)
def test_unencodable_messages_raise_errors_naming_the_field(msg, needle):
    with pytest.raises(ProtocolError, match=needle):
        msg.encode_payload()


def test_bad_header_values_raise_protocol_errors():
    with pytest.raises(ProtocolError, match="seq 70000"):
        encode_frame(messages.Ping(), 70000)
    with pytest.raises(ProtocolError, match="flags 256"):
        encode_frame(messages.Ping(), 0, 256)


def test_decode_payload_with_the_wrong_size_names_the_message():
    three_rpr = bytes(4) + bytes([4 | 3 << 4]) + bytes(57)
    assert messages.Sample.decode_payload(three_rpr + bytes(2)).pot == (0, 0, 0)
    with pytest.raises(ProtocolError, match="SAMPLE payload is 63 bytes, expected 64"):
        messages.Sample.decode_payload(three_rpr + bytes(1))
    with pytest.raises(ProtocolError, match="SAMPLE payload is 3 bytes, too short for its counts"):
        messages.Sample.decode_payload(bytes(3))


def test_incompatible_flag_bits_make_the_receiver_drop_the_frame():
    for bit in range(8):
        flags = 1 << bit
        decoder = StreamDecoder()
        frames = decoder.feed(encode_frame(messages.Ping(1), 3, flags))
        if flags & FLAGS_INCOMPATIBLE:
            assert frames == [] and decoder.counters.incompatible == 1
        else:
            assert len(frames) == 1 and frames[0].flags == flags


@FAST
@given(st.lists(st.tuples(any_message, frame_header), min_size=1, max_size=8), st.data())
def test_any_chunking_gives_the_same_frames(items, data):
    wire = b"".join(encode_frame(m, s, f) for m, (s, f) in items)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(wire)), max_size=12)))
    decoder = StreamDecoder()
    got = []
    for a, b in zip([0, *cuts], [*cuts, len(wire)]):
        got += decoder.feed(wire[a:b])
    assert len(got) == len(items)
    assert all(_same(f.msg, m) and (f.seq, f.flags) == h for f, (m, h) in zip(got, items))
    assert decoder.counters.frames == len(items) and decoder.counters.errors == 0


def _runs(data: bytes) -> list[bytes]:
    """Non-empty delimited runs, the unterminated tail included (an independent split)."""
    runs, current = [], bytearray()
    for byte in data:
        if byte == 0:
            if current:
                runs.append(bytes(current))
            current = bytearray()
        else:
            current.append(byte)
    if current:
        runs.append(bytes(current))
    return runs


def _mutate(wire: bytes, ops) -> bytes:
    b = bytearray(wire)
    for kind, pos, value in ops:
        if not b:
            break
        pos %= len(b)
        if kind == "flip":
            b[pos] ^= 1 << (value % 8)
        elif kind == "truncate":
            del b[pos:]
        elif kind == "drop_prefix":
            del b[:pos]
        elif kind == "insert_garbage":
            b[pos:pos] = bytes([value]) * (1 + value % 40)
        elif kind == "delete":
            del b[pos : pos + 1 + value % 20]
        elif kind == "duplicate":
            b[pos:pos] = b[pos : pos + value]
    return bytes(b)


mutations = st.lists(
    st.tuples(
        st.sampled_from(["flip", "truncate", "drop_prefix", "insert_garbage", "delete", "duplicate"]),
        st.integers(0, 10_000),
        st.integers(0, 255),
    ),
    max_size=6,
)


@FAST
@given(st.lists(st.tuples(any_message, frame_header), min_size=1, max_size=10), mutations, st.integers(1, 64))
def test_corrupted_streams_never_raise_and_the_counters_add_up(items, ops, chunk):
    originals = {encode_frame(m, s, f) for m, (s, f) in items}
    data = _mutate(b"".join(encode_frame(m, s, f) for m, (s, f) in items), ops)
    decoder = StreamDecoder()
    got = []
    for i in range(0, len(data), chunk):
        got += decoder.feed(data[i : i + chunk])
        assert decoder.pending_bytes <= MAX_ENCODED
    decoder.flush()
    c = decoder.counters
    assert c.bytes == len(data)
    assert c.frames == len(got)
    assert c.frames + c.errors == len(_runs(data))
    # every accepted frame is one that was sent (a CRC-16 coincidence is 2^-16 per run:
    # hypothesis's few hundred examples make one practically impossible)
    for f in got:
        assert encode_frame(f.msg, f.seq, f.flags) in originals


@FAST
@given(st.binary(max_size=3000))
def test_arbitrary_bytes_never_raise_and_classify_each_run_once(data):
    decoder = StreamDecoder()
    decoder.feed(data)
    decoder.flush()
    expected = Counters(bytes=len(data))
    for run in _runs(data):
        kind, _ = classify(run)
        setattr(expected, kind, getattr(expected, kind) + 1)
    if data and data[-1] != 0 and _runs(data) and len(_runs(data)[-1]) <= MAX_ENCODED:
        # the unterminated tail is truncated, whatever it would have decoded to
        kind, _ = classify(_runs(data)[-1])
        setattr(expected, kind, getattr(expected, kind) - 1)
        expected.truncated += 1
    assert decoder.counters == expected


def test_endless_garbage_keeps_memory_bounded_and_counts_one_oversize():
    decoder = StreamDecoder()
    garbage = bytes(range(1, 256)) * 40
    for _ in range(100):  # 1 MB without a delimiter
        assert decoder.feed(garbage) == []
        assert decoder.pending_bytes <= MAX_ENCODED
    assert decoder.counters.oversize == 1 and decoder.counters.errors == 1
    # and it resyncs at the next delimiter
    frames = decoder.feed(b"\x00" + encode_frame(messages.Ping(5), 1))
    assert [f.msg for f in frames] == [messages.Ping(5)]


def test_one_corrupted_byte_costs_at_most_two_frames():
    items = [messages.Ping(i) for i in range(6)]
    wire = b"".join(encode_frame(m, i) for i, m in enumerate(items))
    for pos in range(len(wire)):
        for value in (0x00, 0x55, wire[pos] ^ 0x80):
            if value == wire[pos]:
                continue
            corrupted = bytearray(wire)
            corrupted[pos] = value
            got = StreamDecoder().feed(bytes(corrupted))
            assert len([f for f in got if f.msg in items]) >= len(items) - 2, (pos, value)


def test_struct_layout_of_sample_is_little_endian_in_field_order():
    s = messages.Sample(t_us=0x01020304, imu=tuple(range(24)), pot=(5, 6, 7), drive=(-1, 2, -3), state=9)
    # the count byte after t_us: n_imu 4 in bits 0-3, n_act 3 in bits 4-7
    assert s.encode_payload() == struct.pack("<IB24h3H3bH", 0x01020304, 0x34, *range(24), 5, 6, 7, -1, 2, -3, 9)
    six = messages.Sample(t_us=1, imu=tuple(range(42)), pot=tuple(range(6)), drive=(0,) * 6, state=0x17F)
    assert six.encode_payload() == struct.pack("<IB42h6H6bH", 1, 0x67, *range(42), *range(6), *(0,) * 6, 0x17F)
    raw = cobs_decode(encode_frame(s, 0x0A0B, 1)[:-1])
    assert raw[:4] == bytes([0x10, 0x01, 0x0B, 0x0A])
