"""Bad inputs of the paper-fidelity options (issue 15): the emulator's error-model options and
`hil calibrate` (missing or wrong files, no ground truth, an unidentifiable calibration)."""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

from hil.core.rig import resolve_rig
from hil.core.trajectory import trajectory_from_spec
from hil.devices.emulator.device import EmulatorConfig
from hil.devices.urls.devices import local_device_url
from hil.errors import HilError
from hil.host.session import SessionConfig, SessionRunner
from tests.badinput.conftest import Case, check_case, parametrize

EMULATE = ["emulate", "--rig", "planar_3rpr_paper"]
CALIBRATE = ["calibrate", "{tmp}/s.mcap", "--rig", "planar_3rpr_paper", "--out", "{tmp}/cal.toml"]


def _arg(prog: str, option: str, rule: str, value: str) -> str:
    return f"hil {prog}: error: argument {option}: must be {rule}, got {value!r}"


@functools.cache
def _session(sim_truth: bool) -> bytes:
    rig = resolve_rig("planar_3rpr_paper")
    for attempt in range(3):
        # the recording is the fixture, not what is tested: a host command timing out on a
        # loaded machine (2 shared cores) records it again
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "s.mcap"
            try:
                SessionRunner(SessionConfig(rig=rig, trajectory=trajectory_from_spec(rig, "random", 2.0, 1), out=out,
                                            rate_hz=57.85, trajectory_spec="random",
                                            port=local_device_url(rig, EmulatorConfig(seed=1, sim_truth=sim_truth),
                                                                  speed=4.0)),
                              progress=False).run()
            except HilError:
                if attempt == 2:
                    raise
                continue
            return out.read_bytes()


def _with_truth(tmp: Path):
    (tmp / "s.mcap").write_bytes(_session(True))


def _without_truth(tmp: Path):
    (tmp / "s.mcap").write_bytes(_session(False))


def _existing_out(tmp: Path):
    _with_truth(tmp)
    (tmp / "cal.toml").write_text("# the user's own file\n")


def _wrong_file(tmp: Path):
    (tmp / "s.mcap").write_text("t_s,x_mm\n0,1\n")


NO_FILE_WRITTEN = "; no file written"

CASES = [
    Case("emulate-pot-offset-nan", EMULATE + ["--pot-offset-mm", "nan"],
         _arg("emulate", "--pot-offset-mm", "a finite number of mm in [0, 10]", "nan")),
    Case("emulate-pot-gain-too-large", EMULATE + ["--pot-gain-error", "0.5"],
         _arg("emulate", "--pot-gain-error", "a finite number in [0, 0.1]", "0.5")),
    Case("emulate-backlash-negative", EMULATE + ["--backlash-mm", "-0.1"],
         _arg("emulate", "--backlash-mm", "a finite number of mm in [0, 5]", "-0.1")),
    Case("emulate-geometry-seed-typo", EMULATE + ["--geometry-seed", "7x"],
         "re:hil emulate: error: argument --geometry-seed: .*'7x'.*"),
    Case("calibrate-missing-session", CALIBRATE, "re:hil: error: .*s\\.mcap.*"),
    Case("calibrate-not-a-recording", CALIBRATE, "re:hil: error: .*s\\.mcap.*", setup=_wrong_file),
    Case("calibrate-missing-rig", ["calibrate", "{tmp}/s.mcap", "--rig", "{tmp}/nope.toml", "--out", "{tmp}/cal.toml"],
         "re:hil: error: .*nope\\.toml.*", setup=_with_truth),
    Case("calibrate-no-ground-truth", CALIBRATE + ["--truth", "simulation"],
         "re:hil: error: .*s\\.mcap: no simulation truth recorded.*", setup=_without_truth),
    Case("calibrate-out-exists", CALIBRATE + ["--fix", "offset"],
         "hil: error: {tmp}/cal.toml: the file exists; give --force to replace it", setup=_existing_out),
    Case("calibrate-unknown-fix", CALIBRATE + ["--fix", "base_joint[1]"],
         "re:hil: error: {tmp}/s\\.mcap: --fix base_joint\\[1\\]: no such parameter; the parameters are "
         "base_joints_mm\\[1\\.\\.3\\], platform_joints_mm\\[1\\.\\.3\\], offset\\[1\\.\\.3\\], gain\\[1\\.\\.3\\], "
         "backlash\\[1\\.\\.3\\]; no file written", setup=_with_truth),
    Case("calibrate-rank-deficient", CALIBRATE,
         "re:hil: error: {tmp}/s\\.mcap: rank-deficient \\(rank \\d+ of 21 .*\\): unidentifiable together: .*offset.*"
         "; no file written", setup=_with_truth),
    Case("bench-calibration-no-seeds", ["bench", "calibration", "--seeds", "0"],
         _arg("perf calibration", "--seeds", "an integer in [1, 100]", "0")),
    Case("bench-calibration-nan-duration", ["bench", "calibration", "--duration", "nan"],
         _arg("perf calibration", "--duration", "a finite number of s in [2, 3600]", "nan")),
    Case("bench-calibration-fix-typo", ["bench", "calibration", "--fix", "offst"],
         "hil: error: --fix offst: no such parameter; the parameters are base_joints_mm[1..3], "
         "platform_joints_mm[1..3], offset[1..3], gain[1..3], backlash[1..3]"),
    Case("bench-calibration-missing-rig", ["bench", "calibration", "--rig", "{tmp}/nope.toml"],
         "re:hil: error: .*nope\\.toml.*"),
    Case("run-calibration-trajectory-typo", ["run", "--emulate", "--rig", "planar_3rpr_paper", "--trajectory",
                                             "calibraton", "--out", "{tmp}/c.mcap"],
         "hil: error: trajectory 'calibraton': expected random, sine, calibration or file:PATH"),
    Case("calibrate-missing-check", CALIBRATE + ["--fix", "offset", "--check", "{tmp}/held.mcap"],
         "hil: error: --check {tmp}/held.mcap: no such file", setup=_with_truth),
]


@parametrize(CASES)
def test_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
