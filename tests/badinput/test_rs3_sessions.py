"""Bad input for sessions of the 3-RPS and 3-RRS (coupled coordinates): a trajectory outside the
workspace is refused before the session starts, naming its first bad sample and the coordinate
at fault; the cone's tilt, a CSV without the free columns or with a NaN. One line, exit 2, and
no recording written."""

from __future__ import annotations

from pathlib import Path

from tests.badinput.conftest import Case, check_case, parametrize

RUN = ["run", "--emulate", "--duration", "2", "--out", "{tmp}/s.mcap"]


def _csv(text):
    def setup(tmp: Path) -> None:
        (tmp / "t.csv").write_text(text, encoding="utf-8")
    return setup


CASES = [
    Case("cone-30-leaves-the-box", RUN + ["--rig", "rps3_bench", "--trajectory", "cone"],
         "hil: error: cone: sample 71 (t=0.355 s) pose x=1.13 mm y=-2.31 mm z=220.00 mm roll=-13.19 deg "
         "pitch=20.10 deg yaw=-2.35 deg is outside the workspace of rig '3rps-desk' (pitch_deg = 20.10 outside [-20, 20])"),
    Case("cone-tilt-not-a-number", RUN + ["--rig", "rps3_bench", "--trajectory", "cone:abc"],
         "hil: error: trajectory 'cone:abc': expected cone:TILT_DEG with a number of degrees"),
    Case("cone-tilt-nan", RUN + ["--rig", "rrs3_bench", "--trajectory", "cone:nan"],
         "hil: error: trajectory 'cone:nan': the tilt must be a finite angle in [0, 90) degrees"),
    Case("cone-tilt-too-large", RUN + ["--rig", "rps3_bench", "--trajectory", "cone:95"],
         "hil: error: trajectory 'cone:95': the tilt must be a finite angle in [0, 90) degrees"),
    Case("cone-on-a-planar-rig", RUN + ["--rig", "planar_3rpr_paper", "--trajectory", "cone"],
         "hil: error: trajectory 'cone': rig '3rpr-paper' (planar_3rpr) has no platform-normal parametrisation "
         "with coupled coordinates, which the cone needs (use random, sine, calibration or file:PATH)"),
    Case("trajectory-typo", RUN + ["--rig", "rps3_bench", "--trajectory", "zigzag"],
         "hil: error: trajectory 'zigzag': expected random, sine, calibration or file:PATH (or cone[:TILT_DEG] for this rig's kind)"),
    Case("csv-without-the-free-columns", RUN + ["--rig", "rrs3_bench", "--trajectory", "file:{tmp}/t.csv"],
         "hil: error: {tmp}/t.csv: row 1: header 't_s,x_mm,y_mm', expected the columns t_s,z_mm,roll_deg,pitch_deg",
         setup=_csv("t_s,x_mm,y_mm\n0,1,2\n1,1,2\n")),
    Case("csv-nan", RUN + ["--rig", "rrs3_bench", "--trajectory", "file:{tmp}/t.csv"],
         "hil: error: {tmp}/t.csv: row 3, column z_mm: nan is not a finite number",
         setup=_csv("t_s,z_mm,roll_deg,pitch_deg\n0,200,0,0\n1,nan,0,0\n")),
    Case("csv-leaves-the-workspace", RUN + ["--rig", "rrs3_bench", "--trajectory", "file:{tmp}/t.csv"],
         "hil: error: {tmp}/t.csv: sample 334 (t=1.670 s) pose x=-1.83 mm y=0.00 mm z=200.00 mm roll=20.10 deg "
         "pitch=0.00 deg yaw=0.00 deg is outside the workspace of rig '3rrs-desk' (roll_deg = 20.10 outside [-20, 20])",
         setup=_csv("t_s,z_mm,roll_deg,pitch_deg\n0,200,0,0\n1,200,0,0\n2,200,30,0\n")),
    Case("csv-missing", RUN + ["--rig", "rps3_bench", "--trajectory", "file:{tmp}/none.csv"],
         "hil: error: {tmp}/none.csv: cannot read trajectory: No such file or directory"),
]


@parametrize(CASES)
def test_bad_rs3_session_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
