"""Golden vectors shared by the Python and C codecs (vectors.json).

    python -m firmware_proto.vectors          # rewrite vectors.json
    python -m firmware_proto.vectors --check  # exit 1 if vectors.json differs

The frame vectors pair fields with wire bytes; tests/proto/test_vectors.py checks the
wire bytes against an independent reference encoder written in the test, against the
Python codec, and (through c/host/proto_tool) against the C codec. The stream vectors
are built so that every error class occurs a known number of times; the expected
counters here are written by hand from the construction, and generating the file
fails if the codec disagrees.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from firmware_proto import messages as m
from firmware_proto.codec import encode_frame, encode_raw, message_fields
from firmware_proto.framing import FLAG_ACK_REQUESTED, MAX_PAYLOAD, cobs_encode
from firmware_proto.stream import StreamDecoder

VECTORS_JSON = Path(__file__).with_name("vectors.json")


def _ff(cls):
    """Every field at the all-ones bit pattern (u: max, i: -1); counted arrays at their
    declared maximum length (the largest frame of the message)."""
    kwargs = {}
    for name, ftype, count in cls.FIELDS:
        base = ftype.split("[")[0].split("<")[0]
        if base == "bytes":
            kwargs[name] = b"\xff" * count
            continue
        bits = int(base[1:])
        v = 2**bits - 1 if base[0] == "u" else -1
        kwargs[name] = (v,) * count if "[" in ftype else v
    return cls(**kwargs)


def _rig(text: str) -> tuple[int, ...]:
    return tuple(text.encode("ascii").ljust(16, b"\0"))


def frame_cases():
    """(name, message, seq, flags) for the frame vectors."""
    sample = m.Sample(
        t_us=123456789,
        imu=(16384, 0, -16384, 131, -131, 0, 1, -1, 256, -256, 32767, -32768,
             0, 0, 16384, 0, 0, 0, -2, 2, 512, 0, 255, -255),
        pot=(0, 512, 1023),
        drive=(0, 127, -127),
        state=0x0F,
    )
    # 6-UPS shape: 7 IMUs, 6 actuators (the 117-byte SAMPLE of PROTOCOL.md section 1)
    sample_6ups = m.Sample(
        t_us=4000000000,
        imu=tuple((i * 2731) % 65536 - 32768 for i in range(42)),
        pot=(0, 1, 255, 256, 1023, 65535),
        drive=(-128, -1, 0, 1, 127, 64),
        state=0x27F,
    )
    yield "ping", m.Ping(host_time_us=0x12345678), 1, 0
    yield "ping_zero_payload_bytes", m.Ping(host_time_us=0), 0, 0
    yield "pong", m.Pong(host_time_us=0x12345678, device_time_us=4294967295), 1, 0
    yield "get_info_empty_payload", m.GetInfo(), 2, FLAG_ACK_REQUESTED
    yield "info", m.Info(
        proto_major=m.PROTO_MAJOR, proto_minor=m.PROTO_MINOR, schema_hash=0xDEADBEEF, fw_version=(1, 2, 3),
        boot_id=0x0BADF00D, rig_id=_rig("planar-3rpr"), imu_count=4, act_count=3, sensor_mask=0x10F,
        device_kind=1, min_period_us=1000,
    ), 2, 0
    yield "configure", m.Configure(period_us=2000, sensor_mask=0x10F, work_mode=0x5A, watchdog_ms=500), 3, FLAG_ACK_REQUESTED
    yield "start", m.Start(), 4, FLAG_ACK_REQUESTED
    yield "stop", m.Stop(), 5, FLAG_ACK_REQUESTED
    yield "get_status", m.GetStatus(), 6, 0
    yield "sample", sample, 7, 0
    yield "sample_6ups", sample_6ups, 20, 0
    yield "sample_no_arrays", m.Sample(), 0, 0
    yield "sample_all_zero", m.Sample(imu=(0,) * 24, pot=(0,) * 3, drive=(0,) * 3), 0, 0
    yield "sample_seq_wraps", sample, 0xFFFF, 0
    yield "sample_pots", m.SamplePots(t_us=123456789, pot=(0, 512, 1023), drive=(0, 127, -127), state=0x300), 19, 0
    yield "sample_pots_6ups", m.SamplePots(t_us=1, pot=(1, 2, 3, 4, 5, 6), drive=(6, 5, 4, 3, 2, 1), state=0x100), 21, 0
    yield "sample_pots_all_zero", m.SamplePots(pot=(0,) * 3, drive=(0,) * 3), 0, 0
    yield "set_targets", m.SetTargets(length_um=(450000, 500000, 550000)), 8, FLAG_ACK_REQUESTED
    yield "set_targets_6ups", m.SetTargets(length_um=(240000, 245500, 250000, 255000, 260250, 0)), 22, FLAG_ACK_REQUESTED
    yield "status", m.Status(
        uptime_us=3_000_000_000, rx_crc_errors=1, rx_framing_errors=2, tx_frames_skipped=3, loop_overruns=4,
        i2c_errors=5, watchdog_trips=6, samples_sent=1_500_000,
    ), 9, 0
    yield "ack", m.Ack(acked_id=m.Configure.MSG_ID, acked_seq=3), 10, 0
    yield "nack", m.Nack(acked_id=m.Configure.MSG_ID, acked_seq=11, reason=4), 11, 0
    yield "log", m.Log(level=2, text="loop overrun: 2150 us".encode()), 12, 0
    yield "log_empty_text", m.Log(level=0, text=b""), 13, 0
    yield "log_max_length", m.Log(level=3, text=bytes(range(0x20, 0x20 + 64))), 14, 0
    yield "log_text_with_zeros", m.Log(level=1, text=b"\x00a\x00\x00b\x00"), 15, 0
    yield "onboard", m.Onboard(
        t_us=123456789, work_mode=0x6C, angle_deg=(30.5, -45.25, 90.0, 12.125), pose=(150.0, -20.5, 12.125),
        compute_us=812,
    ), 16, 0
    yield "onboard_not_computed", m.Onboard(
        t_us=5, work_mode=1, angle_deg=(30.5, float("nan"), float("nan"), float("nan")),
        pose=(float("nan"),) * 3, compute_us=40,
    ), 17, 0
    yield "sim_truth", m.SimTruth(
        t_us=2000, pose=(100.0, 50.0, -10.0), length_mm=(400.0, 425.5, 450.25), angle_deg=(60.0, 120.0, -90.0, -10.0)
    ), 18, 0
    yield "onboard_6ups_pose_only", m.Onboard(
        t_us=77, work_mode=7, angle_deg=(), pose=(1.5, -2.5, 250.0, 0.5, -0.25, 3.0), compute_us=999,
    ), 23, 0
    yield "sim_truth_6ups", m.SimTruth(
        t_us=3000, pose=(1.0, 2.0, 250.0, 1.5, -2.0, 10.0), length_mm=(250.0, 251.0, 252.0, 253.0, 254.0, 255.0),
        angle_deg=tuple(float(10 * k) for k in range(15)),
    ), 24, 0
    # 3-RPS at a 40 N limit: actuator 2 needed more and was held at -40 N
    yield "sim_dynamics", m.SimDynamics(
        t_us=5000, force_needed=(12.5, -63.25, 0.0), force_got=(12.5, -40.0, 0.0), saturated=0x02,
    ), 25, 0
    yield "sim_dynamics_8_all_saturated", m.SimDynamics(
        t_us=6000, force_needed=tuple(100.0 + k for k in range(8)), force_got=(40.0,) * 8, saturated=0xFF,
    ), 26, 0
    yield "sim_base", m.SimBase(
        t_us=7000, base_rpy_deg=(1.5, -2.25, 90.0), base_mm=(0.0, -12.5, 300.0), platform_rpy_deg=(3.0, 0.5, -45.0),
    ), 27, 0
    for cls in (m.Ping, m.Pong, m.Info, m.Configure, m.Sample, m.SamplePots, m.SetTargets, m.Status, m.Ack, m.Nack, m.Log,
                m.Onboard, m.SimTruth, m.SimDynamics, m.SimBase):
        yield f"{cls.NAME.lower()}_all_ff", _ff(cls), 0xFFFF, FLAG_ACK_REQUESTED


def stream_cases():
    """(name, description, wire bytes, expected counters, expected frame case names)."""
    ping = encode_frame(m.Ping(host_time_us=7), 1)
    ack = encode_frame(m.Ack(acked_id=5, acked_seq=3), 2)
    pong = encode_frame(m.Pong(host_time_us=7, device_time_us=9), 3)
    flipped = bytearray(encode_frame(m.Ping(host_time_us=8), 4))
    flipped[3] ^= 0x10  # a data byte: COBS still valid, CRC fails
    bad_cobs = bytes([0x09, 0x01, 0x02, 0x03, 0x00])  # code points past the end
    too_short = cobs_encode(b"\x01\x00\x01") + b"\x00"  # 3 bytes: less than header + CRC
    unknown = encode_raw(0xEE, 0, 5, b"\x01\x02")
    bad_length = encode_raw(m.Ping.MSG_ID, 0, 6, b"\x01\x02\x03")  # PING has 4 payload bytes
    incompatible = encode_raw(m.Ping.MSG_ID, 0x80, 7, b"\x01\x02\x03\x04")
    unknown_max = encode_raw(0xEE, 0, 8, bytes(range(1, MAX_PAYLOAD + 1)))  # largest legal frame
    oversize = encode_raw(0xEE, 0, 9, bytes(range(1, MAX_PAYLOAD + 2)))  # one byte more
    garbage = bytes(range(1, 256)) * 2  # 510 non-zero bytes: one oversize run
    unknown_compat = encode_raw(m.Ping.MSG_ID, 0x0E, 10, b"\x05\x00\x00\x00")  # unknown compatible flags: accepted

    frames_ok = [("ping", ping), ("ack", ack)]
    yield (
        "every_error_class",
        "one frame of each error class between valid frames, idle delimiters and a truncated tail",
        b"\x00\x00" + ping + flipped + bad_cobs + too_short + unknown + bad_length + incompatible + ack
        + unknown_max + oversize + garbage + b"\x00" + unknown_compat + pong[:-1][:5],
        dict(frames=3, crc=1, cobs=1, length=2, unknown_id=2, oversize=2, incompatible=1, truncated=1),
        [f[0] for f in frames_ok] + ["ping_compatible_flags"],
    )
    dynamics = m.SimDynamics(t_us=5000, force_needed=(12.5, -63.25, 0.0), force_got=(12.5, -40.0, 0.0), saturated=0x02)
    dynamics_frame = encode_frame(dynamics, 11)
    truncated_dynamics = encode_raw(m.SimDynamics.MSG_ID, 0, 11, dynamics.encode_payload()[:-5])  # force_got cut short
    yield (
        "truncated_sim_dynamics_is_a_length_error",
        "a SIM_DYNAMICS whose payload lost its last 5 bytes (valid CRC) between valid frames: counted, not decoded",
        ping + truncated_dynamics + ack + dynamics_frame,
        dict(frames=3, crc=0, cobs=0, length=1, unknown_id=0, oversize=0, incompatible=0, truncated=0),
        ["ping", "ack", "sim_dynamics_seq_11"],
    )
    merged = bytearray(ping + ack + pong)
    merged[len(ping) - 1] = 0x55  # the delimiter between PING and ACK corrupted
    yield (
        "corrupted_delimiter_costs_two_frames",
        "one corrupted delimiter merges two frames into one that fails; the third survives",
        bytes(merged),
        dict(frames=1, crc=0, cobs=1, length=0, unknown_id=0, oversize=0, incompatible=0, truncated=0),
        ["pong"],
    )
    yield (
        "resync_after_garbage",
        "joining mid-frame: the tail of a frame, garbage, then valid frames",
        # the tail's first byte is a group code reaching past its end, as is the garbage's
        ping[5:] + b"\x13\x37\xca\xfe" + b"\x00" + ack + pong,
        dict(frames=2, crc=0, cobs=2, length=0, unknown_id=0, oversize=0, incompatible=0, truncated=0),
        ["ack", "pong"],
    )


def build() -> dict:
    frames = []
    for name, msg, seq, flags in frame_cases():
        frames.append(
            {
                "name": name,
                "message": msg.NAME,
                "seq": seq,
                "flags": flags,
                "fields": message_fields(msg, bytes_as="hex"),
                "wire": encode_frame(msg, seq, flags).hex(),
            }
        )
    by_name = {f["name"]: f for f in frames}
    extra = {
        "ping_compatible_flags": {
            "message": "PING", "seq": 10, "flags": 0x0E, "fields": {"host_time_us": 5},
        },
        "ping": {"message": "PING", "seq": 1, "flags": 0, "fields": {"host_time_us": 7}},
        "ack": {"message": "ACK", "seq": 2, "flags": 0, "fields": {"acked_id": 5, "acked_seq": 3}},
        "pong": {"message": "PONG", "seq": 3, "flags": 0, "fields": {"host_time_us": 7, "device_time_us": 9}},
        "sim_dynamics_seq_11": {**by_name["sim_dynamics"], "seq": 11},
    }
    streams = []
    for name, description, wire, counters, frame_names in stream_cases():
        expected = dict(counters, bytes=len(wire))
        decoder = StreamDecoder()
        got = decoder.feed(wire)
        decoder.flush()
        if decoder.counters.as_dict() != expected:
            raise AssertionError(f"stream {name}: codec counts {decoder.counters.as_dict()}, expected {expected}")
        want = [extra.get(n) or by_name[n] for n in frame_names]
        streams.append(
            {
                "name": name,
                "description": description,
                "wire": wire.hex(),
                "counters": expected,
                "frames": [{k: w[k] for k in ("message", "seq", "flags", "fields")} for w in want],
            }
        )
        for f, w in zip(got, want, strict=True):
            if (f.msg.NAME, f.seq, f.flags, message_fields(f.msg)) != (w["message"], w["seq"], w["flags"], w["fields"]):
                raise AssertionError(f"stream {name}: frame {f} differs from {w}")
    return {
        "description": "Golden vectors of the bench protocol; see firmware_proto/PROTOCOL.md. "
        "wire is hex with the 0x00 delimiter; f32 fields that are NaN are null.",
        "protocol": {"major": m.PROTO_MAJOR, "minor": m.PROTO_MINOR, "schema_hash": f"{m.SCHEMA_HASH:#010x}"},
        "frames": frames,
        "streams": streams,
    }


def render() -> str:
    return json.dumps(build(), indent=1) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="write or check firmware_proto/vectors.json")
    parser.add_argument("--check", action="store_true")
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        if VECTORS_JSON.read_text(encoding="utf-8") != text:
            print(f"stale: {VECTORS_JSON}", file=sys.stderr)
            return 1
        return 0
    VECTORS_JSON.write_text(text, encoding="utf-8")
    print(f"wrote {VECTORS_JSON}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
