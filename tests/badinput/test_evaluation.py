"""Bad inputs of what replay and evaluation trust: recordings given to `hil proto decode`,
damaged, cut-short and foreign recordings given to `hil replay`, a video of another session,
camera calibrations that would be silently wrong, and `hil tune` on sessions too short or too
lossy to fit. Each through the real CLI: the exact line, the exit code, no file changed (a
refused replay leaves only the empty output folder it marked before reading the recording)."""

from __future__ import annotations

import functools
import json
import tempfile
from pathlib import Path

from hil.devices.emulator.device import EmulatorConfig
from hil.devices.emulator.faults import FaultConfig
from hil.core.rig import resolve_rig
from hil.host.session import SessionConfig, SessionRunner
from hil.core.trajectory import trajectory_from_spec
from hil.devices.urls.devices import local_device_url
from tests.badinput.conftest import Case, check_case, parametrize
from tests.replay.conftest import RATE_HZ, record_emulated_session, render_session_video
from tests.replay.recordings import damage_chunk, foreign_mcap, rewrite, session_bytes

REPLAY_OUT = ()  # a refused replay creates no output folder
RECOVER = "run `hil recover {name}` to keep its intact chunks"


def _put(name: str, data_fn):
    def setup(tmp: Path):
        (tmp / name).write_bytes(data_fn())
    return setup


def _truncated() -> bytes:
    data = session_bytes()
    return data[: len(data) // 2]


def _bad_wire_json() -> bytes:
    return rewrite(session_bytes(), lambda topic, i, data: b"garbage" if topic == "/wire/rx" and i == 4 else data)


@functools.lru_cache(maxsize=None)
def _session_and_other_video() -> tuple[bytes, dict[str, bytes]]:
    """Session seed 2, and the video of session seed 1 (another random trajectory) with its sidecars."""
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        other = record_emulated_session(tmp / "one.mcap", seed=1, speed=8.0)
        session = record_emulated_session(tmp / "two.mcap", seed=2, speed=8.0)
        render_session_video(other, tmp / "other.mp4")
        files = {p.name: p.read_bytes() for p in tmp.iterdir() if p.name.startswith("other.mp4")}
        return Path(session).read_bytes(), files


def _video_of_another_session(tmp: Path):
    session, files = _session_and_other_video()
    (tmp / "s.mcap").write_bytes(session)
    for name, data in files.items():
        (tmp / name).write_bytes(data)


@functools.lru_cache(maxsize=None)
def _every_other_sample_lost() -> bytes:
    """A 3 s session whose /wire/rx lost every other SAMPLE frame (the sequence numbers show the gaps)."""
    import base64

    from firmware_proto import StreamDecoder
    from firmware_proto import messages as m
    from mcap.reader import make_reader
    import io

    data = _emulated(3.0, 100.0)
    wire = b"".join(base64.b64decode(json.loads(msg.data)["data_b64"]) for _s, _c, msg in
                    make_reader(io.BytesIO(data)).iter_messages(topics=["/wire/rx"], log_time_order=False))
    kept, samples = [], 0
    for frame in wire.split(b"\x00"):
        decoded = StreamDecoder().feed(frame + b"\x00")
        if decoded and isinstance(decoded[0].msg, m.Sample):
            samples += 1
            if samples % 2 == 0:
                continue
        kept.append(frame)
    lossy = json.dumps({"data_b64": base64.b64encode(b"\x00".join(kept)).decode()}).encode()
    return rewrite(data, lambda topic, i, d: d if topic != "/wire/rx" else (lossy if i == 0 else None))


@functools.lru_cache(maxsize=None)
def _emulated(duration_s: float, rate_hz: float, tx_drop: float = 0.0) -> bytes:
    rig = resolve_rig("planar_3rpr_paper")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "s.mcap"
        SessionRunner(SessionConfig(rig=rig, trajectory=trajectory_from_spec(rig, "random", duration_s, 1), out=out,
                                    rate_hz=rate_hz,
                                    port=local_device_url(rig, EmulatorConfig(seed=1, faults=FaultConfig(
                                        tx_drop_rate=tx_drop)), speed=8.0), trajectory_spec="random"),
                      progress=False).run()
        return out.read_bytes()


def _board(inner=(9, 6)):
    @functools.lru_cache(maxsize=None)
    def png() -> bytes:
        import cv2

        from vision.camera import CameraModel
        from vision.synthetic import SyntheticCamera

        rig = resolve_rig("planar_3rpr_paper")
        camera = CameraModel.from_rig(rig, width_px=800, height_px=600, mm_per_px=0.6)
        board, _ = SyntheticCamera(rig, camera=camera, seed=1).render_checkerboard((60.0, 60.0), 20.0, inner)
        ok, buf = cv2.imencode(".png", board)
        return buf.tobytes()
    return png


BOARD = _board()


def _points(rows):
    def setup(tmp: Path):
        (tmp / "points.csv").write_text("u_px,v_px,x_mm,y_mm\n" + "".join(f"{r}\n" for r in rows))
    return setup


CASES = [
    # hil proto decode: an MCAP is recognised by its magic, never decoded as raw bytes
    Case("proto-decode-mcap-named-bin", ["proto", "decode", "capture.bin", "--summary-only"], "", code=0,
         setup=_put("capture.bin", session_bytes)),
    Case("proto-decode-truncated-mcap", ["proto", "decode", "s.mcap", "--summary-only"],
         "hil: error: s.mcap: truncated MCAP recording (no summary or end magic: the session did not finish "
         "writing it); " + RECOVER.format(name="s.mcap"), setup=_put("s.mcap", _truncated)),
    Case("proto-decode-mcap-name-without-magic", ["proto", "decode", "s.mcap"],
         "hil: error: s.mcap: not an MCAP recording (it does not start with the MCAP magic)",
         setup=_put("s.mcap", lambda: b"\x00\x01raw capture bytes")),
    Case("proto-decode-foreign-mcap", ["proto", "decode", "s.mcap"],
         "hil: error: s.mcap: no /wire/rx topic (a foreign recording? its topics: /camera/points, /lidar)",
         setup=_put("s.mcap", foreign_mcap)),
    # hil replay of recordings it cannot trust
    Case("replay-damaged-chunk", ["replay", "s.mcap", "--out", "out"],
         r"re:hil: error: s\.mcap: damaged chunk 2 of \d+ \((CRC mismatch|zstd decompression failed)\): the messages "
         r"recorded from \d+\.\d{3} s to \d+\.\d{3} s are unreadable; run `hil recover s\.mcap` to keep its "
         r"intact chunks", setup=_put("s.mcap", lambda: damage_chunk(session_bytes(), 2)), creates=REPLAY_OUT),
    Case("replay-truncated", ["replay", "s.mcap", "--out", "out"],
         "hil: error: s.mcap: truncated MCAP recording (no summary or end magic: the session did not finish "
         "writing it); " + RECOVER.format(name="s.mcap"), setup=_put("s.mcap", _truncated), creates=REPLAY_OUT),
    Case("replay-foreign-topics", ["replay", "s.mcap", "--out", "out"],
         "hil: error: s.mcap: no /wire/rx topic (a foreign recording? its topics: /camera/points, /lidar)",
         setup=_put("s.mcap", foreign_mcap), creates=REPLAY_OUT),
    Case("replay-unexpected-json", ["replay", "s.mcap", "--out", "out"],
         "hil: error: s.mcap: topic /wire/rx message 4: not JSON (not what hil records: a foreign or damaged "
         "recording)", setup=_put("s.mcap", _bad_wire_json), creates=REPLAY_OUT),
    Case("replay-json-missing-key", ["replay", "s.mcap", "--out", "out"],
         "hil: error: s.mcap: topic /device/sample message 0: missing key 't_us' (not what hil records: a foreign "
         "or damaged recording)",
         setup=_put("s.mcap", lambda: rewrite(session_bytes(), lambda t, i, d: b"{}" if t == "/device/sample" else d)),
         creates=REPLAY_OUT),
    Case("replay-video-of-another-session", ["replay", "s.mcap", "--video", "other.mp4", "--out", "out"],
         r"re:hil: error: other\.mp4: camera-IMU clock alignment correlation -?0\.[0-8]\d\d is below the threshold "
         r"0\.9 \(a video of another session\?\); give --min-alignment-correlation -?[0-9.]+ to accept it",
         setup=_video_of_another_session, creates=REPLAY_OUT, timeout_s=120),
    Case("replay-alignment-threshold-nan", ["replay", "s.mcap", "--out", "out", "--min-alignment-correlation", "nan"],
         "hil replay: error: argument --min-alignment-correlation: must be a finite number in [-1, 1], got 'nan'",
         setup=_put("s.mcap", session_bytes)),
    # hil vision calibrate: nothing written when the calibration would be wrong
    Case("calibrate-swapped-board", ["vision", "calibrate", "--checkerboard", "board.png", "--board", "6x9",
                                     "--board-origin-mm", "60", "60", "--out", "cal.json"],
         "hil: error: --board 6x9: the detected rows of 6 corners run along image v, not along image u (base x); "
         "is the board 9x6? (COLS counts the inner corners along base x)", setup=_put("board.png", BOARD)),
    Case("calibrate-negative-square", ["vision", "calibrate", "--checkerboard", "board.png", "--square-mm", "-20",
                                       "--out", "cal.json"],
         "hil vision calibrate: error: argument --square-mm: must be a finite number of mm in (0, 10000], got '-20'",
         setup=_put("board.png", BOARD)),
    Case("calibrate-nan-origin", ["vision", "calibrate", "--mm-per-px", "0.5", "--origin-px", "nan", "3",
                                  "--out", "cal.json"],
         "hil vision calibrate: error: argument --origin-px: must be a finite number of pixels in [-100000, 100000], "
         "got 'nan'"),
    Case("calibrate-three-points", ["vision", "calibrate", "--points", "points.csv", "--out", "cal.json"],
         "hil: error: points.csv: a homography needs at least 4 points, got 3",
         setup=_points(["0,0,0,0", "100,0,50,0", "0,100,0,-50"])),
    # hil tune: no fit on too little or too lossy data
    # an emulator at 8x streams on until STOP reaches it: a loaded host records up to ~1 s more
    Case("tune-short-session", ["tune", "s.mcap", "--out", "t.toml"],
         r"re:hil: error: s\.mcap: too short to tune: [01]\.\d\d s, \d+ samples with ground truth after the first 20; "
         r"hil tune needs at least 2 s and 100 samples", setup=_put("s.mcap", lambda: _emulated(0.2, 200.0))),
    Case("tune-five-samples", ["tune", "s.mcap", "--out", "t.toml"],
         r"re:hil: error: s\.mcap: too short to tune: 0\.\d\d s, 0 samples with ground truth after the first 20; "
         r"hil tune needs at least 2 s and 100 samples", setup=_put("s.mcap", lambda: _emulated(0.2, 25.0))),
    Case("tune-lossy-session", ["tune", "s.mcap", "--out", "t.toml"],
         r"re:hil: error: s\.mcap: too lossy to tune: \d+ of \d+ samples lost \((2[1-9]|[3-9]\d) %\); "
         r"hil tune needs at most 20 % lost", setup=_put("s.mcap", _every_other_sample_lost)),
]


@parametrize(CASES)
def test_evaluation_bad_input(case, tmp_path, capfd):
    code, out, _err = check_case(case, tmp_path, capfd)
    if case.id == "proto-decode-mcap-named-bin":
        # the decoded bytes are the recorded wire bytes: frames, and no decoder errors
        summary = json.loads(out)["summary"]
        assert summary["frames"] > 100 and summary["errors"] == 0
