"""`hil proto decode` on clean and corrupted captures, and `hil bench proto` wiring."""

import json
import subprocess
import sys

from firmware_proto import StreamDecoder, encode_frame, messages
from hil.cli import main


def _sample(**fields):
    """A SAMPLE of the planar rig's shape (4 IMUs, 3 actuators), zero where not given."""
    return messages.Sample(**{"imu": (0,) * 24, "pot": (0,) * 3, "drive": (0,) * 3, **fields})


def _capture(tmp_path, data: bytes):
    path = tmp_path / "capture.bin"
    path.write_bytes(data)
    return path


def test_decode_prints_one_json_line_per_message_and_a_summary(tmp_path, capsys):
    data = b"".join(encode_frame(_sample(t_us=2000 * i, pot=(1, 2, 3)), i) for i in range(5))
    data += encode_frame(messages.Log(level=1, text="héllo".encode()), 5)
    assert main(["proto", "decode", str(_capture(tmp_path, data))]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [line["msg"] for line in lines[:-1]] == ["SAMPLE"] * 5 + ["LOG"]
    assert lines[2]["fields"]["t_us"] == 4000 and lines[2]["seq"] == 2 and lines[2]["fields"]["pot"] == [1, 2, 3]
    assert lines[5]["fields"]["text"] == "héllo"
    summary = lines[-1]["summary"]
    assert summary["frames"] == 6 and summary["errors"] == 0 and summary["bytes"] == len(data)
    assert summary["messages"] == {"SAMPLE": 5, "LOG": 1}


def test_decode_shows_sample_pots_beside_sample(tmp_path, capsys):
    data = encode_frame(_sample(t_us=1, pot=(4, 5, 6), state=0x0F), 0)
    data += encode_frame(messages.SamplePots(t_us=2, pot=(7, 8, 9), drive=(-1, 0, 1), state=0x200), 1)
    assert main(["proto", "decode", str(_capture(tmp_path, data)), "--only", "SAMPLE_POTS"]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert lines[0] == {**lines[0], "msg": "SAMPLE_POTS", "seq": 1}
    assert lines[0]["fields"] == {"t_us": 2, "pot": [7, 8, 9], "drive": [-1, 0, 1], "state": 0x200}
    assert lines[-1]["summary"]["messages"] == {"SAMPLE": 1, "SAMPLE_POTS": 1} and len(lines) == 2


def test_decode_counts_corruption_and_keeps_every_intact_frame(tmp_path, capsys):
    frames = [encode_frame(messages.Ping(i), i) for i in range(50)]
    data = bytearray(b"".join(frames))
    data[len(frames[0]) + 3] ^= 0x20  # frame 1: CRC error
    data[10 * len(frames[0]) : 10 * len(frames[0])] = bytes(range(1, 256)) * 3  # oversize garbage run
    data += b"\x07\x01\x02"  # truncated tail
    path = _capture(tmp_path, bytes(data))
    assert main(["proto", "decode", str(path)]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    seqs = [line["seq"] for line in lines[:-1]]
    # frame 1 fails its CRC; the garbage run swallows frame 10 (no delimiter between them)
    assert seqs == [0] + list(range(2, 10)) + list(range(11, 50))
    s = lines[-1]["summary"]
    assert (s["crc"], s["oversize"], s["truncated"], s["frames"]) == (1, 1, 1, 48)
    decoder = StreamDecoder()
    decoder.feed(bytes(data))
    decoder.flush()
    assert {k: s[k] for k in decoder.counters.as_dict()} == decoder.counters.as_dict()


def test_decode_filters_messages_and_reports_a_missing_file(tmp_path, capsys):
    data = encode_frame(messages.Ping(1), 0) + encode_frame(messages.Log(0, b"x"), 1)
    assert main(["proto", "decode", str(_capture(tmp_path, data)), "--only", "log"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2 and json.loads(lines[0])["msg"] == "LOG"
    assert main(["proto", "decode", str(tmp_path / "missing.bin")]) == 2
    assert "missing.bin: cannot read capture" in capsys.readouterr().err
    assert main(["proto", "decode", str(tmp_path / "capture.bin"), "--only", "SAMPEL"]) == 2
    assert "unknown message SAMPEL" in capsys.readouterr().err


def test_decode_reads_stdin(tmp_path):
    data = encode_frame(messages.Pong(1, 2), 9)
    result = subprocess.run([sys.executable, "-m", "hil", "proto", "decode", "-", "--summary-only"], input=data,
                            capture_output=True, check=True)
    assert json.loads(result.stdout)["summary"]["messages"] == {"PONG": 1}


def test_bench_proto_reports_every_path(monkeypatch):
    from hil.perf import proto

    result = proto.run(frames=2000, bulk_frames=4000, repeats=1)
    for key in ("python_stream_decode_fps", "python_bulk_decode_fps", "c_decode_fps", "c_encode_fps",
                "python_encode_fps"):
        assert result[key] > 0
    assert result["sample_wire_bytes"] == 72  # planar 3-RPR shape, protocol 2.0


def test_decode_reads_the_wire_bytes_of_a_recording(tmp_path, capsys):
    import base64

    from mcap.writer import Writer

    frames = [encode_frame(_sample(t_us=i, pot=(i, 0, 0)), i) for i in range(20)]
    wire = b"".join(frames)
    path = tmp_path / "session.mcap"
    with path.open("wb") as f:
        writer = Writer(f)
        writer.start()
        schema = writer.register_schema("hil.WireBytes", "jsonschema", b"{}")
        rx = writer.register_channel("/wire/rx", "json", schema)
        tx = writer.register_channel("/wire/tx", "json", schema)
        # chunks split mid-frame, as a serial read returns them
        for k, i in enumerate(range(0, len(wire), 33)):
            data = json.dumps({"data_b64": base64.b64encode(wire[i : i + 33]).decode()}).encode()
            writer.add_message(rx, log_time=k, data=data, publish_time=k)
        ping = json.dumps({"data_b64": base64.b64encode(encode_frame(messages.Ping(5), 0)).decode()}).encode()
        writer.add_message(tx, log_time=0, data=ping, publish_time=0)
        writer.finish()
    assert main(["proto", "decode", str(path), "--summary-only"]) == 0
    assert json.loads(capsys.readouterr().out)["summary"]["messages"] == {"SAMPLE": 20}
    assert main(["proto", "decode", str(path), "--topic", "/wire/tx"]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[0])["msg"] == "PING"
    bad = tmp_path / "broken.mcap"
    bad.write_bytes(b"not an mcap file")
    assert main(["proto", "decode", str(bad)]) == 2
    assert "not an MCAP recording" in capsys.readouterr().err


def _wire_recording(path, wire: bytes):
    import base64

    from mcap.writer import Writer

    with path.open("wb") as f:
        writer = Writer(f)
        writer.start()
        rx = writer.register_channel("/wire/rx", "json", writer.register_schema("hil.WireBytes", "jsonschema", b"{}"))
        for k, i in enumerate(range(0, len(wire), 50)):
            data = json.dumps({"data_b64": base64.b64encode(wire[i : i + 50]).decode()}).encode()
            writer.add_message(rx, log_time=k, data=data, publish_time=k)
        writer.finish()
    return path


def test_a_recording_is_recognised_by_its_magic_whatever_its_name(tmp_path, capsys):
    wire = b"".join(encode_frame(_sample(t_us=i, pot=(i, 0, 0)), i) for i in range(30))
    path = _wire_recording(tmp_path / "capture.bin", wire)
    assert main(["proto", "decode", str(path), "--summary-only"]) == 0
    summary = json.loads(capsys.readouterr().out)["summary"]
    # the decoded bytes are the recorded wire bytes, not the MCAP container's
    assert summary["messages"] == {"SAMPLE": 30} and summary["bytes"] == len(wire) and summary["errors"] == 0
    result = subprocess.run([sys.executable, "-m", "hil", "proto", "decode", "-", "--summary-only"],
                            input=path.read_bytes(), capture_output=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["summary"]["bytes"] == len(wire)


def test_a_truncated_recording_is_refused_with_the_recover_hint(tmp_path, capsys):
    wire = b"".join(encode_frame(_sample(t_us=i, pot=(i, 0, 0)), i) for i in range(30))
    full = _wire_recording(tmp_path / "full.mcap", wire).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full[: len(full) // 2])
    assert main(["proto", "decode", str(cut)]) == 2
    out = capsys.readouterr()
    assert out.out == ""
    assert out.err.strip().splitlines() == [
        f"hil: error: {cut}: truncated MCAP recording (no summary or end magic: the session did not finish "
        f"writing it); run `hil recover {cut}` to keep its intact chunks"]
