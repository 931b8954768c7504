"""Bad mechanism input through `hil kin`: a pose or guess with another kind's coordinates, the
wrong number of lengths, a 6-UPS rig with five legs, a method the kind cannot do, a rig
without the sections a command needs, and unreachable poses."""

from __future__ import annotations

from pathlib import Path

from tests.badinput.conftest import RIGS, Case, check_case, parametrize

STEWART = (RIGS / "stewart_6ups_bench.toml").read_text(encoding="utf-8")
PLANAR_IK = ["kin", "ik", "--rig", "planar_3rpr_paper"]
PLANAR_FK = ["kin", "fk", "--rig", "planar_3rpr_paper"]
SPATIAL_IK = ["kin", "ik", "--rig", "stewart_6ups_bench"]
SPATIAL_FK = ["kin", "fk", "--rig", "stewart_6ups_bench"]
PLANAR_POSE = "x_mm y_mm gamma_deg"
SPATIAL_POSE = "x_mm y_mm z_mm roll_deg pitch_deg yaw_deg"
SIX = ["218", "218", "218", "218", "218", "218"]


def _five_legs(tmp: Path) -> None:
    text = STEWART
    cut = text.rindex("[[actuators]]")  # the sixth actuator table, up to the IMUs
    end = text.index("# Seven MPU-9250s")
    (tmp / "rig.toml").write_text(text[:cut] + text[end:], encoding="utf-8")


def _only_kin_sections(tmp: Path) -> None:
    text = STEWART
    (tmp / "rig.toml").write_text(text[: text.index("# Seven MPU-9250s")], encoding="utf-8")


CASES = [
    Case("planar-rig-spatial-pose", PLANAR_IK + ["--pose", "0", "0", "200", "0", "0", "0"],
         f"hil: error: --pose: rig '3rpr-paper' (planar_3rpr) takes 3 pose values {PLANAR_POSE}, got 6"),
    Case("spatial-rig-planar-pose", SPATIAL_IK + ["--pose", "210", "152", "25"],
         f"hil: error: --pose: rig '6ups-desk' (6ups) takes 6 pose values {SPATIAL_POSE}, got 3"),
    Case("spatial-rig-planar-guess", SPATIAL_FK + ["--lengths", *SIX, "--method", "nr", "--guess", "0", "0", "200"],
         f"hil: error: --guess: rig '6ups-desk' (6ups) takes 6 pose values {SPATIAL_POSE}, got 3"),
    Case("planar-rig-spatial-guess",
         PLANAR_FK + ["--lengths", "200", "200", "200", "--method", "nr", "--guess", "0", "0", "200", "0", "0", "0"],
         f"hil: error: --guess: rig '3rpr-paper' (planar_3rpr) takes 3 pose values {PLANAR_POSE}, got 6"),
    Case("planar-rig-six-lengths", PLANAR_FK + ["--lengths", *SIX],
         "hil: error: --lengths: rig '3rpr-paper' (planar_3rpr) has 3 actuators (leg1 leg2 leg3), got 6 values"),
    Case("spatial-rig-three-lengths", SPATIAL_FK + ["--lengths", "218", "218", "218", "--method", "nr"],
         "hil: error: --lengths: rig '6ups-desk' (6ups) has 6 actuators (leg1 leg2 leg3 leg4 leg5 leg6), got 3 values"),
    Case("spatial-nr-without-guess", SPATIAL_FK + ["--lengths", *SIX, "--method", "nr"],
         "hil: error: --method nr needs --guess X_MM Y_MM Z_MM ROLL_DEG PITCH_DEG YAW_DEG"),
    Case("spatial-pose-outside-strokes", SPATIAL_IK + ["--pose", "0", "0", "0", "0", "0", "0"],
         "hil: error: pose (0 mm, 0 mm, 0 mm, 0°, 0°, 0°) needs leg1 80.742 mm, leg2 80.742 mm, leg3 80.742 mm, "
         "leg4 80.742 mm, leg5 80.742 mm, leg6 80.742 mm, outside the actuator range [168, 268] mm "
         "(--ignore-limits to print it anyway)"),
    Case("six-ups-five-legs", SPATIAL_IK[:3] + ["{tmp}/rig.toml", "--pose", "0", "0", "202.5", "0", "0", "0"],
         "hil: error: {tmp}/rig.toml: actuators: 6ups needs 6 actuators, got 5", setup=_five_legs),
    Case("kin-only-rig-for-run",
         ["run", "--emulate", "--rig", "{tmp}/rig.toml", "--out", "{tmp}/s.mcap", "--no-progress"],
         "hil: error: {tmp}/rig.toml: workspace: missing: a trajectory (hil run, hil emulate, hil demo) needs "
         "a [workspace] table in the rig file", setup=_only_kin_sections),
]


@parametrize(CASES)
def test_bad_mechanism_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)


def test_a_rig_with_only_rig_mechanism_and_actuators_is_enough_for_kin(tmp_path, capfd):
    # the positive twin of kin-only-rig-for-run: hil kin needs no IMUs, camera or workspace
    _only_kin_sections(tmp_path)
    from hil.cli import main

    assert main(["kin", "ik", "--rig", str(tmp_path / "rig.toml"), "--pose", "0", "0", "202.5", "0", "0", "0"]) == 0
    assert '"lengths_mm"' in capfd.readouterr().out


def test_lengths_no_pose_can_have_are_flagged_not_a_silent_pose(capfd):
    # six 1 mm legs cannot reach a platform 200 mm up: NR must say it did not converge
    from hil.cli import main

    code = main(SPATIAL_FK + ["--lengths", "1", "1", "1", "1", "1", "1", "--ignore-limits", "--method", "nr",
                              "--guess", "0", "0", "200", "0", "0", "0"])
    out, err = capfd.readouterr()
    assert code in (1, 2)
    if code == 1:
        assert '"converged": false' in out and "not converged" in out
    else:
        assert err.count("\n") == 1 and err.startswith("hil: error: ")
