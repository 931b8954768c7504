"""A device whose IMU and actuator counts (INFO, protocol 2.0) are not the session rig's is
refused at the handshake in one line naming both; like every device refused at the handshake it
keeps the recording of what was tried (declared in `creates`)."""

from tests.badinput.conftest import Case, check_case, parametrize

RUN = ["run", "--rig", "planar_3rpr_paper", "--trajectory", "sine", "--duration", "1", "--no-progress",
       "--out", "{tmp}/s.mcap"]
SIX = "emu://stewart_6ups_bench?seed=1"

CASES = [
    Case("device-for-the-6ups-session-for-the-3rpr", [*RUN, "--port", SIX],
         f"hil: error: {SIX}: device reports 7 IMUs and 6 actuators; the rig planar_3rpr_paper has 4 and 3",
         creates=("s.mcap",)),
]


@parametrize(CASES)
def test_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
