"""The fast forms of the counted layouts equal their readable forms: the generated
encode_payload (one look-up by the arrays' lengths, one pack) against CountedLayout.encode,
and the bulk decoder's one-shape table against its mixed-shape table."""

import random
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import firmware_proto.bulk as bulk
from firmware_proto import ProtocolError, StreamDecoder, decode_capture_arrays, encode_frame, encode_raw, messages
from firmware_proto.framing import cobs_decode

from .strategies import message_of

COUNTED = [cls for cls in messages.MESSAGES if hasattr(cls, "LAYOUT")]


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(COUNTED).flatmap(message_of))
def test_generated_encode_equals_the_layouts_readable_encode(msg):
    assert msg.encode_payload() == msg.LAYOUT.encode(msg)
    assert type(msg).decode_payload(msg.encode_payload()) == msg


@pytest.mark.parametrize("kwargs", [
    dict(imu=(0,) * 5, pot=(1,), drive=(1,)),  # not a multiple of 6
    dict(imu=(0,) * 24, pot=(1, 2), drive=(1,)),  # pot and drive disagree
    dict(imu=(0,) * 54, pot=(), drive=()),  # 9 IMUs > 8
    dict(imu=5, pot=(1,), drive=(1,)),  # not a sequence
    dict(imu=(0,) * 24, pot=(1, 2, 3), drive=(0, 0, 300)),  # a value out of its type's range
])
def test_bad_arrays_are_refused_with_the_readable_forms_message_even_after_good_ones(kwargs):
    # a good message of the same shape family first, so its lengths are cached
    messages.Sample(imu=(0,) * 24, pot=(1, 2, 3), drive=(0, 0, 0)).encode_payload()
    bad = messages.Sample(**kwargs)
    with pytest.raises(ProtocolError) as reference:
        messages.Sample.LAYOUT.encode(bad)
    with pytest.raises(ProtocolError) as fast:
        bad.encode_payload()
    assert str(fast.value) == str(reference.value)


def _samples(rng, n, n_imu, n_act):
    return [messages.Sample(t_us=rng.getrandbits(32), imu=tuple(rng.randint(-32768, 32767) for _ in range(6 * n_imu)),
                            pot=tuple(rng.randint(0, 1023) for _ in range(n_act)),
                            drive=tuple(rng.randint(-127, 127) for _ in range(n_act)), state=rng.getrandbits(16))
            for _ in range(n)]


def _capture(msgs):
    logs = [messages.Log(1, b"x" * k) for k in range(5)]  # other messages between the samples
    parts = [encode_frame(m, i & 0xFFFF, i % 2) for i, m in enumerate(msgs)]
    for k, log in enumerate(logs):
        parts.insert(7 * k + 3, encode_frame(log, 9000 + k))
    return b"".join(parts)


def _columns(table):
    return {k: v for k, v in table.items() if not k.startswith("_")}


@pytest.mark.parametrize("n_imu, n_act", [(4, 3), (7, 6), (0, 3)])
def test_one_shape_table_equals_the_mixed_shape_table(monkeypatch, n_imu, n_act):
    # more frames than one chunk, so the table joins several chunks
    data = _capture(_samples(random.Random(n_imu), bulk.CHUNK_FRAMES + 500, n_imu, n_act))
    fast = decode_capture_arrays(data)
    monkeypatch.setattr(bulk, "_one_shape_table", lambda cls, chunks, key: bulk._mixed_shape_table(cls, chunks))
    general = decode_capture_arrays(data)
    assert fast.counters == general.counters
    a, b = _columns(fast.tables["SAMPLE"]), _columns(general.tables["SAMPLE"])
    assert a.keys() == b.keys()
    for name in a:
        assert a[name].dtype == b[name].dtype and np.array_equal(a[name], b[name]), name
    assert fast.frames() == general.frames()


def test_mixed_shapes_decode_as_the_streaming_decoder_does():
    rng = random.Random(3)
    msgs = _samples(rng, 300, 4, 3) + _samples(rng, 200, 7, 6)
    rng.shuffle(msgs)
    data = _capture(msgs)
    result = decode_capture_arrays(data)
    decoder = StreamDecoder()
    frames = decoder.feed(data)
    decoder.flush()
    assert result.counters == decoder.counters
    assert result.frames() == frames
    table = result.tables["SAMPLE"]
    got = [m.msg for m in frames if isinstance(m.msg, messages.Sample)]
    assert table["n_imu"].tolist() == [len(m.imu) // 6 for m in got]
    assert table["imu"].shape == (500, 42)
    for row, m in zip(table["imu"], got):
        assert row[: len(m.imu)].tolist() == list(m.imu) and not row[len(m.imu):].any()


def test_a_frame_whose_count_byte_disagrees_with_its_length_is_a_length_error():
    msgs = _samples(random.Random(5), 50, 4, 3)
    payload = bytearray(msgs[0].encode_payload())
    payload[4] = 0x33  # n_imu 3, n_act 3, in a payload sized for 4 IMUs (its CRC is valid)
    data = b"".join(encode_frame(m, i) for i, m in enumerate(msgs[:20]))
    data += encode_raw(messages.Sample.MSG_ID, 0, 77, bytes(payload))
    data += b"".join(encode_frame(m, 20 + i) for i, m in enumerate(msgs[20:]))
    result = decode_capture_arrays(data)
    decoder = StreamDecoder()
    frames = decoder.feed(data)
    assert result.counters.length == decoder.counters.length == 1
    assert result.counters.frames == 50 and result.frames() == frames
    assert result.tables["SAMPLE"]["n_imu"].tolist() == [4] * 50


def _reference_decode_frame(cls, raw):
    s = cls.LAYOUT.shape_of_frame(raw)
    v = s.frame.unpack(raw)
    return cls(*s.frame_args(v)), v[2], v[1]


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(COUNTED).flatmap(message_of), st.integers(0, 0xFFFF), st.integers(0, 0x0F))
def test_generated_decode_frame_equals_the_layouts_shape_of_frame(msg, seq, flags):
    raw = cobs_decode(encode_frame(msg, seq, flags)[:-1])
    frame = type(msg).decode_frame(raw)
    assert (frame.msg, frame.seq, frame.flags) == _reference_decode_frame(type(msg), raw) == (msg, seq, flags)


@pytest.mark.parametrize("cut", [0, 1, 2, 3, 4, 5, 6, 20])
def test_short_bad_count_or_wrong_length_frames_fail_as_the_readable_form_does(cut):
    good = cobs_decode(encode_frame(messages.Sample(imu=(0,) * 24, pot=(1, 2, 3), drive=(0, 0, 0)), 1)[:-1])
    messages.Sample.decode_frame(good)  # its count byte is now a known key
    bad_count = good[:8] + bytes([0x39]) + good[9:]  # n_imu 9 > 8
    for raw in (good[: len(good) - 1 - cut], good[:cut], bad_count):
        with pytest.raises((struct.error, ProtocolError)) as fast:
            messages.Sample.decode_frame(raw)
        with pytest.raises((struct.error, ProtocolError)) as reference:
            _reference_decode_frame(messages.Sample, raw)
        assert type(fast.value) is type(reference.value)
