"""Bad inputs of issue 15's report-side items: `--rig` of hil replay / report / tune (missing,
not a rig, NaN, another kind, another shape), the Kalman variant (a typo on the command line and
in an estimator configuration, a NaN where a name belongs)."""

from __future__ import annotations

import re
from pathlib import Path

from tests.badinput.conftest import RIGS, Case, check_case, parametrize
from tests.badinput.test_fidelity import _session

PAPER_RIG = (RIGS / "planar_3rpr_paper.toml").read_text()


def _recording(tmp: Path):
    (tmp / "s.mcap").write_bytes(_session(True))


def _with(name: str, text: str):
    def setup(tmp: Path):
        _recording(tmp)
        (tmp / name).write_text(text)
    return setup


def _swap_imus_2_3(text: str) -> str:
    return (text.replace('name = "leg2"\nbody = "leg2"', 'name = "leg2"\nbody = "@"')
            .replace('name = "leg3"\nbody = "leg3"', 'name = "leg3"\nbody = "leg2"').replace('body = "@"', 'body = "leg3"'))


def _accel_range_4g_on_imu_2(text: str) -> str:
    head, sep, tail = text.partition('[[imus]]\nname = "leg2"\n')
    return head + sep + tail.replace("accel_range_g = 2", "accel_range_g = 4", 1)


SHAPE = "{tmp}/%s: --rig: does not fit the rig recorded in {tmp}/s.mcap: %s"
CASES = [
    Case("replay --rig missing file", ["replay", "{tmp}/s.mcap", "--rig", "{tmp}/none.toml", "--out", "{tmp}/out"],
         "hil: error: {tmp}/none.toml: (file): cannot read: No such file or directory", setup=_recording),
    Case("report --rig not a rig file",
         ["report", "{tmp}/s.mcap", "--rig", "{tmp}/cal.json", "--out", "{tmp}/out"],
         "hil: error: {tmp}/cal.json: (syntax): not valid TOML: Invalid statement (at line 1, column 1)",
         setup=_with("cal.json", '{"base_joints_mm": []}\n')),
    Case("replay --rig NaN joint",
         ["replay", "{tmp}/s.mcap", "--rig", "{tmp}/nan.toml", "--out", "{tmp}/out"],
         "hil: error: {tmp}/nan.toml: mechanism.base_joints_mm: all values must be finite",
         setup=_with("nan.toml", re.sub(r"base_joints_mm = \[\[[^,]*,", "base_joints_mm = [[nan,", PAPER_RIG, count=1))),
    Case("replay --rig of another kind",
         ["replay", "{tmp}/s.mcap", "--rig", "{rigs}/stewart_6ups_bench.toml", "--out", "{tmp}/out"],
         "hil: error: {rigs}/stewart_6ups_bench.toml: --rig: does not fit the rig recorded in {tmp}/s.mcap: "
         "kind 6ups, the recording's rig is planar_3rpr", setup=_recording),
    Case("report --rig IMUs on other bodies",
         ["report", "{tmp}/s.mcap", "--rig", "{tmp}/swap.toml", "--out", "{tmp}/out"],
         "hil: error: " + SHAPE % ("swap.toml", "IMU 2 is on leg3, the recording's rig's on leg2; "
                                   "IMU 3 is on leg2, the recording's rig's on leg3"),
         setup=_with("swap.toml", _swap_imus_2_3(PAPER_RIG))),
    Case("tune --rig IMU range differs",
         ["tune", "{tmp}/s.mcap", "--rig", "{tmp}/range.toml", "--out", "{tmp}/est.toml"],
         "hil: error: " + SHAPE % ("range.toml", "IMU 2 ranges ±4 g / ±250 °/s, the recording's rig's ±2 g / ±250 °/s"),
         setup=_with("range.toml", _accel_range_4g_on_imu_2(PAPER_RIG))),
    Case("tune --variant typo", ["tune", "{tmp}/s.mcap", "--variant", "ardiuno", "--out", "{tmp}/est.toml"],
         "hil tune: error: argument --variant: invalid choice: 'ardiuno' (choose from 'project', 'literal', 'arduino')",
         setup=_recording),
    Case("replay config variant typo",
         ["replay", "{tmp}/s.mcap", "--config", "{tmp}/est.toml", "--out", "{tmp}/out"],
         "hil: error: {tmp}/est.toml: kalman.variant: 'tkj' is not one of 'project', 'literal', 'arduino'",
         setup=_with("est.toml", '[kalman]\nvariant = "tkj"\n')),
    Case("report config variant NaN",
         ["report", "{tmp}/s.mcap", "--config", "{tmp}/est.toml", "--out", "{tmp}/out"],
         "hil: error: {tmp}/est.toml: kalman.variant: expected a non-empty string, got nan",
         setup=_with("est.toml", "[kalman]\nvariant = nan\n")),
]


@parametrize(CASES)
def test_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
