"""Bad inputs of replay for a spatial kind: optical ground truth asked of a 6-UPS session, whose
pose the planar camera fit cannot measure."""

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

SPATIAL = "x_mm, y_mm, z_mm, roll_deg, pitch_deg, yaw_deg"
REFUSED = ("hil: error: {tmp}/%s: optical ground truth measures planar poses (x_mm, y_mm, gamma_deg); rig kind 6ups has "
           + SPATIAL + ": use --truth simulation")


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
    (tmp / "v.mp4").write_bytes(b"not looked at: the kind is refused first")


CASES = [
    Case("6ups-truth-frames", ["replay", "{tmp}/s.mcap", "--truth", "frames", "--out", "{tmp}/out"],
         REFUSED % "s.mcap", setup=_session),
    Case("6ups-video", ["replay", "{tmp}/s.mcap", "--video", "{tmp}/v.mp4", "--out", "{tmp}/out"],
         REFUSED % "v.mp4", setup=_session_and_video),
    Case("6ups-report-truth-frames", ["report", "{tmp}/s.mcap", "--truth", "frames", "--out", "{tmp}/out"],
         REFUSED % "s.mcap", setup=_session),
]


@parametrize(CASES)
def test_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
