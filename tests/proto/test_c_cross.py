"""C <-> Python cross-checks through the host C programs: random messages both ways,
corrupted streams counted identically, and the C fuzz harness (plain and sanitised)."""

import math
import random
import subprocess

import pytest

from firmware_proto import StreamDecoder, encode_frame, encode_raw, message_fields, messages

from firmware_proto.framing import cobs_decode, cobs_encode

from .c_tools import run_tool
from .test_vectors import _flat, check_line

COUNTER_ORDER = ("frames", "crc", "cobs", "length", "unknown_id", "oversize", "incompatible", "truncated", "bytes")


def _flat_values(msg) -> list[float]:
    """The C programs' flat form of a message (counts in place of count bytes)."""
    return [float(x) for x in _flat(msg.NAME, message_fields(msg))]


def _same_values(a: list[float], b: list[float]) -> bool:
    return len(a) == len(b) and all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b))


def test_random_messages_encoded_in_c_decode_in_python(c_programs):
    out = run_tool(c_programs, ["random", "3000", "7"])
    lines = out.splitlines()
    assert len(lines) == 3000
    seen = set()
    for line in lines:
        _, wire_hex, name, flags, seq, n, *values = line.split()
        wire = bytes.fromhex(wire_hex)
        frames = StreamDecoder().feed(wire)
        assert len(frames) == 1, line
        f = frames[0]
        assert (f.msg.NAME, f.flags, f.seq) == (name, int(flags), int(seq))
        assert _same_values(_flat_values(f.msg), [float(v) for v in values]), line
        assert encode_frame(f.msg, f.seq, f.flags) == wire  # and Python re-encodes the same bytes
        seen.add(name)
    assert seen == set(messages.BY_NAME)


def _random_message(rng: random.Random):
    cls = rng.choice(messages.MESSAGES)
    kwargs = {}
    # a message sized by counts: random counts, zero and the maxima included
    counts = {c: rng.choice([0, cmax, rng.randint(0, cmax)]) for c, cmax in getattr(cls, "COUNTS", {}).items()}
    for name, ftype, count in cls.FIELDS:
        if "[" in ftype and not ftype.split("[")[1].rstrip("]").isdigit():
            size = ftype.split("[")[1].rstrip("]")
            per, cname = (int(size.split("*")[0]), size.split("*")[1]) if "*" in size else (1, size)
            count = per * counts[cname]
        base = ftype.split("[")[0].split("<")[0]
        if base == "bytes":
            kwargs[name] = bytes(rng.getrandbits(8) for _ in range(rng.randint(0, count)))
            continue
        if base == "f32":
            gen = lambda: rng.choice([0.0, -0.0, math.nan, rng.randint(-(2**23), 2**23) / 2 ** rng.randint(0, 20)])  # noqa: E731
        else:
            bits = int(base[1:])
            lo, hi = (0, 2**bits - 1) if base[0] == "u" else (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1)
            gen = lambda lo=lo, hi=hi: rng.choice([lo, hi, 0, rng.randint(lo, hi)])  # noqa: E731
        kwargs[name] = tuple(gen() for _ in range(count)) if "[" in ftype else gen()
    return cls(**kwargs)


def test_random_messages_encoded_in_python_decode_and_encode_identically_in_c(c_programs):
    rng = random.Random(11)
    lines = []
    for _ in range(3000):
        msg = _random_message(rng)
        seq, flags = rng.getrandbits(16), rng.getrandbits(4)
        lines.append(check_line(msg.NAME, seq, flags, message_fields(msg), encode_frame(msg, seq, flags).hex()))
    out = run_tool(c_programs, ["check"], ("\n".join(lines) + "\n").encode())
    assert out.splitlines()[-1] == "ok 3000 failed 0"


def _corrupted_capture(rng: random.Random) -> bytes:
    parts = []
    for i in range(400):
        parts.append(encode_frame(_random_message(rng), i))
        if rng.random() < 0.1:
            parts.append(encode_raw(rng.getrandbits(8), rng.getrandbits(8), i, bytes(rng.randint(0, 140))))
    data = bytearray(b"".join(parts))
    for _ in range(60):
        data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
    for _ in range(10):
        pos = rng.randrange(len(data))
        data[pos:pos] = bytes(rng.getrandbits(8) if rng.random() < 0.9 else 0 for _ in range(rng.randint(1, 500)))
    return bytes(data[: rng.randrange(len(data) - 50, len(data))])


@pytest.mark.parametrize("mode", [[], ["--block"]], ids=["byte", "block"])
def test_c_and_python_count_and_accept_the_same_frames_on_corrupted_streams(c_programs, mode):
    for seed in range(3):
        data = _corrupted_capture(random.Random(seed))
        out = run_tool(c_programs, ["decode", *mode], data).splitlines()
        decoder = StreamDecoder()
        frames = decoder.feed(data)
        decoder.flush()
        counters = out[-1].split()
        assert counters[0] == "C"
        assert dict(zip(COUNTER_ORDER, map(int, counters[1:]))) == decoder.counters.as_dict()
        c_frames = [line.split() for line in out[:-1]]
        assert len(c_frames) == len(frames)
        for line, f in zip(c_frames, frames):
            assert line[1:4] == [f.msg.NAME, str(f.flags), str(f.seq)]
            assert _same_values([float(v) for v in line[5:]], _flat_values(f.msg))
        assert decoder.counters.errors > 0


@pytest.mark.parametrize("program, iterations, garbage", [("proto_fuzz", 200_000, 5_000_000), ("proto_fuzz_asan", 20_000, 500_000)])
def test_c_fuzz_harness_finds_no_crash_no_miscount_and_no_false_accept(c_programs, program, iterations, garbage):
    result = subprocess.run(
        [str(c_programs / program), str(iterations), "2026", str(garbage)], capture_output=True, timeout=120
    )
    assert result.returncode == 0, result.stdout.decode() + result.stderr.decode()
    summary = dict(zip(*[iter(result.stdout.split())] * 2))
    assert int(summary[b"iterations"]) == iterations
    assert int(summary[b"accepted"]) > iterations  # most frames survive: the harness is not rejecting everything
    assert int(summary[b"corrupted_runs"]) > iterations // 4


@pytest.mark.parametrize("tool", ["proto_tool", "proto_tool_avrcrc"], ids=["table_crc", "avr_crc"])
def test_c_crc_matches_python_on_random_data(c_programs, tool):
    # the C CRC is exercised through frames: a frame whose CRC bytes were computed by
    # Python's crc_hqx must be accepted by C for every payload length (tables + tail loop),
    # and the same frames with one flipped bit each must all be rejected
    rng = random.Random(5)
    frames = [encode_raw(0x30, 0, n, bytes([1]) + bytes(rng.getrandbits(8) for _ in range(n))) for n in range(65)]
    out = run_tool(c_programs, ["decode"], b"".join(frames), tool=tool).splitlines()
    assert out[-1].split()[1] == "65"
    flipped = []
    for f in frames:
        raw = bytearray(cobs_decode(f[:-1]))
        raw[rng.randrange(len(raw))] ^= 1 << rng.randrange(8)
        flipped.append(cobs_encode(bytes(raw)) + b"\x00")
    out = run_tool(c_programs, ["decode"], b"".join(flipped), tool=tool).splitlines()
    assert out[-1].split()[1:3] == ["0", "65"]  # frames, crc


def test_c_and_python_classify_arbitrary_bytes_identically(c_programs):
    rng = random.Random(3)
    # short runs between zeros make every error class likely, long ones oversize
    pieces = []
    for _ in range(3000):
        n = rng.choice([0, 1, 2, 5, 6, 7, 12, 40, 70, 134, 135, 136, 300])
        pieces.append(bytes(rng.randint(1, 255) if rng.random() < 0.97 else 0 for _ in range(n)))
    data = b"\x00".join(pieces)
    decoder = StreamDecoder()
    decoder.feed(data)
    decoder.flush()
    for mode in ([], ["--block"]):
        out = run_tool(c_programs, ["decode", *mode], data).splitlines()
        assert dict(zip(COUNTER_ORDER, map(int, out[-1].split()[1:]))) == decoder.counters.as_dict()
    c = decoder.counters
    assert min(c.cobs, c.length, c.oversize, c.truncated + 1) > 0


def test_every_message_with_a_wrong_payload_length_counts_as_length_everywhere(c_programs):
    from firmware_proto import decode_capture_arrays

    bad = []
    for cls in messages.MESSAGES:
        bad.append(encode_raw(cls.MSG_ID, 0, 1, bytes(range(1, cls.PAYLOAD_MAX + 2))))
        if cls.PAYLOAD_MIN:
            bad.append(encode_raw(cls.MSG_ID, 0, 2, bytes(range(1, cls.PAYLOAD_MIN))))
    data = b"".join(bad)
    decoder = StreamDecoder()
    assert decoder.feed(data) == []
    assert decoder.counters.length == len(bad) and decoder.counters.errors == len(bad)
    assert decode_capture_arrays(data).counters == decoder.counters
    out = run_tool(c_programs, ["decode", "--block"], data).splitlines()
    assert dict(zip(COUNTER_ORDER, map(int, out[-1].split()[1:]))) == decoder.counters.as_dict()
