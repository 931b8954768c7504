"""Bad inputs of replay for a spatial kind: optical ground truth asked of a 6-UPS session that
recorded no camera frames, or from a separate video that is not one (the spatial --video
cases, another session's video and another camera's calibration, are in
tests/badinput/test_vision3d_replay.py)."""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

from hil.devices.emulator.device import EmulatorConfig
from hil.core.rig import resolve_rig
from hil.host.session import SessionConfig, SessionRunner
from hil.core.trajectory import trajectory_from_spec
from hil.devices.urls.devices import local_device_url
from tests.badinput.conftest import Case, check_case, parametrize

NO_FRAMES = "hil: error: {tmp}/s.mcap: no /camera/image frames recorded; record with --camera synthetic or use simulation truth"
NO_VIDEO = "hil: error: {tmp}/v.mp4: OpenCV cannot open this video (unknown container or codec)"


@functools.cache
def stewart_session() -> bytes:
    rig = resolve_rig("stewart_6ups_bench")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "s.mcap"
        SessionRunner(SessionConfig(rig=rig, trajectory=trajectory_from_spec(rig, "random", 1.0, 1), out=out,
                                    rate_hz=100, port=local_device_url(rig, EmulatorConfig(seed=1), speed=4.0),
                                    trajectory_spec="random"), progress=False).run()
        return out.read_bytes()


def _session(tmp: Path):
    (tmp / "s.mcap").write_bytes(stewart_session())


def _session_and_video(tmp: Path):
    _session(tmp)
    (tmp / "v.mp4").write_bytes(b"not a video")


CASES = [
    Case("6ups-truth-frames", ["replay", "{tmp}/s.mcap", "--truth", "frames", "--out", "{tmp}/out"],
         NO_FRAMES, setup=_session),
    Case("6ups-video", ["replay", "{tmp}/s.mcap", "--video", "{tmp}/v.mp4", "--out", "{tmp}/out"],
         NO_VIDEO, setup=_session_and_video),
    Case("6ups-report-truth-frames", ["report", "{tmp}/s.mcap", "--truth", "frames", "--out", "{tmp}/out"],
         NO_FRAMES, setup=_session),
]


@parametrize(CASES)
def test_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
