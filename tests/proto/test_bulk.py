"""The bulk decoder (decode_capture_arrays) gives exactly the frames and counters of the
streaming decoder."""

import random

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_proto import StreamDecoder, decode_capture_arrays, encode_frame, encode_raw, messages

from .strategies import any_message, frame_header


def _stream(data: bytes, chunk: int = 4096):
    decoder = StreamDecoder()
    frames = []
    for i in range(0, len(data), chunk):
        frames += decoder.feed(data[i : i + chunk])
    decoder.flush()
    return frames, decoder.counters


def decode_capture(data: bytes):
    """The bulk path's frames and counters."""
    arrays = decode_capture_arrays(data)
    return arrays.frames(), arrays.counters


def _key(frames):
    return [(type(f.msg), f.msg.encode_payload(), f.seq, f.flags) for f in frames]


def _random_capture(rng: random.Random, n: int, corrupt: bool) -> bytes:
    parts = []
    for i in range(n):
        r = rng.random()
        if r < 0.8:
            msg = messages.Sample(
                t_us=rng.getrandbits(32),
                imu=tuple(rng.choice([0, 0, 1, -1, rng.randint(-32768, 32767)]) for _ in range(24)),
                pot=tuple(rng.randint(0, 1023) for _ in range(3)),
                drive=tuple(rng.randint(-127, 127) for _ in range(3)),
                state=rng.getrandbits(8),
            )
        elif r < 0.9:
            msg = messages.Log(level=rng.randint(0, 3), text=bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 64))))
        else:
            msg = messages.Status(*(rng.getrandbits(32) for _ in range(8)))
        parts.append(encode_frame(msg, i & 0xFFFF, rng.choice([0, 0, 1])))
        if corrupt and rng.random() < 0.05:
            parts.append(encode_raw(rng.getrandbits(8), rng.getrandbits(8), 0, bytes(rng.randint(0, 130))))
    data = bytearray(b"".join(parts))
    if corrupt:
        for _ in range(n // 10):
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        for _ in range(n // 50):
            pos = rng.randrange(len(data))
            data[pos:pos] = bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 400)))
    return bytes(data)


def test_clean_capture_decodes_identically():
    data = _random_capture(random.Random(1), 3000, corrupt=False)
    frames, counters = decode_capture(data)
    s_frames, s_counters = _stream(data)
    assert counters == s_counters and counters.errors == 0 and counters.frames == 3000
    assert _key(frames) == _key(s_frames)


def test_corrupted_capture_decodes_identically():
    for seed in range(4):
        data = _random_capture(random.Random(seed), 2000, corrupt=True)
        frames, counters = decode_capture(data)
        s_frames, s_counters = _stream(data, chunk=333)
        assert counters == s_counters
        assert counters.crc > 0 and counters.errors > 0
        assert _key(frames) == _key(s_frames)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.one_of(st.tuples(any_message, frame_header), st.binary(max_size=300)), max_size=12))
def test_any_mix_of_frames_and_garbage_decodes_identically(items):
    data = b"".join(encode_frame(i[0], *i[1]) if isinstance(i, tuple) else i for i in items)
    frames, counters = decode_capture(data)
    s_frames, s_counters = _stream(data, chunk=17)
    assert counters == s_counters
    assert _key(frames) == _key(s_frames)


def test_arrays_hold_the_fields_in_wire_order():
    samples = [messages.Sample(t_us=i, imu=tuple(range(i, i + 24)), pot=(i, 2, 3), drive=(1, -1, 0), state=i % 256)
               for i in range(100)]
    logs = [messages.Log(1, b"a" * i) for i in range(3)]
    data = b"".join(encode_frame(s, i) for i, s in enumerate(samples[:50]))
    data += b"".join(encode_frame(m, 1000 + i) for i, m in enumerate(logs))
    data += b"".join(encode_frame(s, 50 + i) for i, s in enumerate(samples[50:]))
    result = decode_capture_arrays(data)
    table = result.tables["SAMPLE"]
    assert np.array_equal(table["t_us"], np.arange(100))
    assert np.array_equal(table["seq"], np.arange(100))
    assert table["imu"].shape == (100, 24) and table["imu"][7, 0] == 7 and table["imu"][7, 23] == 30
    assert np.array_equal(table["index"][49:51], [49, 53])
    log = result.tables["LOG"]
    assert log["text_len"].tolist() == [0, 1, 2] and log["text"].shape == (3, 64)
    assert bytes(log["text"][2, :2]) == b"aa"
