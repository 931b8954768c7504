"""Bad inputs of the stabilisation experiment (issue 13 item 4): `hil run --stabilize` on a rig or
with options it cannot work with, and `hil report --baseline` with a baseline that is missing,
not a recording, without a moving base, or of another rig. Each is one line, exit 2, no file
written."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from tests.badinput.conftest import RIGS, Case, check_case, parametrize, run_hil

TRIPOD = (RIGS / "tripod_gimbal.toml").read_text()
RUN = ["run", "--emulate", "--duration", "1", "--out", "s.mcap", "--no-progress"]
_REC: dict[str, Path] = {}


def _without_base_imu(text: str) -> str:
    return re.sub(r'\[\[imus\]\]\nname = "base"\nbody = "base"\n(?:[^\[\n][^\n]*\n)*', "", text)


def _without_servo_keys(text: str) -> str:
    return re.sub(r"^(motor_tau_s|full_speed_error_mm|deadband_mm) = .*\n", "", text, flags=re.M)


def _without_uav(text: str) -> str:
    return re.sub(r"\[disturbance\.uav\]\n(?:[^\[\n][^\n]*\n)*", "", text)


def _rig(change):
    def setup(tmp: Path) -> None:
        text = change(TRIPOD)
        assert text != TRIPOD
        (tmp / "rig.toml").write_text(text)
    return setup


@pytest.fixture(scope="module", autouse=True)
def _recordings(tmp_path_factory):
    """Four 1 s sessions: the tripod on its moving base, the eq. (15) tripod on its moving base,
    the tripod on a still base (no /sim/base), and the tripod stabilised (feedforward)."""
    folder = tmp_path_factory.mktemp("stabilize_sessions")
    for name, argv in (
        ("tripod.mcap", ["--rig", "tripod_gimbal", "--disturbance", "uav", "--stabilize", "none"]),
        ("eq15.mcap", ["--rig", "tripod_gimbal_eq15", "--disturbance", "uav"]),
        ("still.mcap", ["--rig", "tripod_gimbal"]),
        ("ff.mcap", ["--rig", "tripod_gimbal", "--disturbance", "uav", "--stabilize", "feedforward"]),
    ):
        out = folder / name
        code, _, err = run_hil(["run", "--emulate", "--duration", "1", "--speed", "0.5", "--no-progress",
                                "--out", str(out), *argv], subprocess_=True, timeout_s=120)
        assert code == 0, err
        _REC[name] = out


def _copy(*names):
    def setup(tmp: Path) -> None:
        for name in names:
            shutil.copy(_REC[name], tmp / name)
    return setup


CASES = [
    Case("run-stabilize-typo", [*RUN, "--rig", "tripod_gimbal", "--stabilize", "harmonc"],
         "hil run: error: argument --stabilize: invalid choice: 'harmonc' (choose from 'none', 'feedforward', "
         "'harmonic')"),
    Case("run-stabilize-clock-typo", [*RUN, "--rig", "tripod_gimbal", "--stabilize", "harmonic",
                                      "--stabilize-clock", "stampd"],
         "hil run: error: argument --stabilize-clock: invalid choice: 'stampd' (choose from 'stamped', 'sample')"),
    Case("run-stabilize-without-disturbance", [*RUN, "--rig", "tripod_gimbal", "--stabilize", "harmonic"],
         "hil: error: --stabilize harmonic needs --disturbance uav: without a moving base there is nothing to "
         "stabilise"),
    Case("run-stabilize-feedforward-disturbance-none", [*RUN, "--rig", "tripod_gimbal", "--stabilize", "feedforward",
                                                       "--disturbance", "none"],
         "hil: error: --stabilize feedforward needs --disturbance uav: without a moving base there is nothing to "
         "stabilise"),
    Case("run-stabilize-rig-without-base-imu", [*RUN, "--rig", "{tmp}/rig.toml", "--disturbance", "uav",
                                               "--stabilize", "harmonic"],
         "hil: error: --stabilize harmonic: rig '{tmp}/rig.toml' has no [[imus]] entry with body = \"base\" "
         "(the base IMU the controller reads)", setup=_rig(_without_base_imu)),
    Case("run-stabilize-rig-without-servo-keys", [*RUN, "--rig", "{tmp}/rig.toml", "--disturbance", "uav",
                                                 "--stabilize", "harmonic"],
         "hil: error: --stabilize: rig '{tmp}/rig.toml' actuator 'slide1' gives no motor_tau_s and "
         "full_speed_error_mm (the length servo the stabiliser inverts; rigs/README.md)",
         setup=_rig(_without_servo_keys)),
    Case("run-stabilize-rig-without-uav-table", [*RUN, "--rig", "{tmp}/rig.toml", "--stabilize", "none"],
         "hil: error: --stabilize none: rig '{tmp}/rig.toml' has no [disturbance.uav] table (the rotor whose "
         "harmonics the controller estimates)", setup=_rig(_without_uav)),
    Case("run-stabilize-planar-rig", [*RUN, "--rig", "planar_3rpr_paper", "--stabilize", "none"],
         "hil: error: --stabilize none: rig 'planar_3rpr_paper' is not a spatial mechanism (its pose is x y "
         "gamma); levelling needs roll and pitch"),
    Case("report-baseline-missing", ["report", "tripod.mcap", "--baseline", "open.mcap", "--out", "rep"],
         "hil: error: --baseline open.mcap: no such file", setup=_copy("tripod.mcap")),
    Case("report-baseline-not-a-recording", ["report", "tripod.mcap", "--baseline", "open.mcap", "--out", "rep"],
         "re:hil: error: open\\.mcap: .*", setup=lambda tmp: (_copy("tripod.mcap")(tmp),
                                                           (tmp / "open.mcap").write_text("t_s,x_mm\n0,1\n"))),
    Case("report-baseline-on-a-still-base", ["report", "tripod.mcap", "--baseline", "still.mcap", "--out", "rep"],
         "hil: error: --baseline still.mcap: the recording has no /sim/base (a session without --disturbance): "
         "it is no open-loop baseline", setup=_copy("tripod.mcap", "still.mcap")),
    Case("report-baseline-of-another-rig", ["report", "tripod.mcap", "--baseline", "eq15.mcap", "--out", "rep"],
         "hil: error: --baseline eq15.mcap: recorded on rig 'tripod-eq15', the session tripod.mcap on rig "
         "'tripod-gimbal'", setup=_copy("tripod.mcap", "eq15.mcap")),
    Case("report-baseline-stabilised", ["report", "tripod.mcap", "--baseline", "ff.mcap", "--out", "rep"],
         "hil: error: --baseline ff.mcap: a --stabilize feedforward session; the open-loop baseline is a "
         "--stabilize none session of the same rig and seed", setup=_copy("tripod.mcap", "ff.mcap")),
    Case("report-session-on-a-still-base-with-baseline", ["report", "still.mcap", "--baseline", "tripod.mcap",
                                                          "--out", "rep"],
         "hil: error: still.mcap: the recording has no /sim/base (a session without --disturbance): --baseline "
         "compares sessions on a moving base", setup=_copy("tripod.mcap", "still.mcap")),
]


@parametrize(CASES)
def test_bad_stabilize_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
