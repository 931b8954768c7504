"""Bad input for the 3-RPS and 3-RRS kinds and `hil dyn forces`: lengths or knee angles no pose
can assemble, a knee angle outside the servo's travel, the wrong kind of actuator value, poses
the constraints forbid, masses ≤ 0 or missing, a trajectory outside the workspace, and rig
files with wrong, missing or contradicting keys. Each gives one line and exit 2, and writes
nothing."""

from __future__ import annotations

from pathlib import Path

from tests.badinput.conftest import RIGS, Case, check_case, parametrize

RPS = (RIGS / "rps3_bench.toml").read_text(encoding="utf-8")
RRS = (RIGS / "rrs3_bench.toml").read_text(encoding="utf-8")
DYN = ["dyn", "forces", "--trajectory", "cone", "--duration", "12"]


def _rig(text, old, new):
    assert text.count(old) == 1, old

    def setup(tmp: Path) -> None:
        (tmp / "rig.toml").write_text(text.replace(old, new), encoding="utf-8")
    return setup


def _existing(tmp: Path) -> None:
    (tmp / "f.csv").write_text("kept\n", encoding="utf-8")


CASES = [
    # --- kin: no assembly, wrong actuator values, constraints --------------------------------
    Case("rps-lengths-cannot-close", ["kin", "fk", "--rig", "rps3_bench", "--lengths", "1", "1", "300", "--ignore-limits"],
         "hil: lengths [1.0, 1.0, 300.0] mm: no real assembly mode (the legs cannot close)", code=1),
    Case("rrs-angles-cannot-close", ["kin", "fk", "--rig", "rrs3_bench", "--angles", "31", "31", "150"],
         "hil: angles [31.0, 31.0, 150.0]°: no real assembly mode (the legs cannot close)", code=1),
    Case("rrs-angle-outside-servo", ["kin", "fk", "--rig", "rrs3_bench", "--angles", "10", "100", "100"],
         "hil: error: angle of knee1 = 10° is outside its actuator range [30, 150]° "
         "(--ignore-limits to solve the geometry anyway)"),
    Case("rrs-given-lengths", ["kin", "fk", "--rig", "rrs3_bench", "--lengths", "200", "200", "200"],
         "hil: error: --lengths: rig '3rrs-desk' (3rrs) drives knee1 by angle, not length (give --angles, degrees)"),
    Case("rps-given-angles", ["kin", "fk", "--rig", "rps3_bench", "--angles", "90", "90", "90"],
         "hil: error: --angles: rig '3rps-desk' (3rps) drives leg1 by length, not angle (give --lengths, mm)"),
    Case("lengths-and-angles", ["kin", "fk", "--rig", "rps3_bench", "--lengths", "200", "200", "200",
                                "--angles", "90", "90", "90"],
         "hil: error: give --lengths (mm, prismatic actuators) or --angles (degrees, rotary actuators), not both"),
    Case("rps-angle-nan", ["kin", "fk", "--rig", "rrs3_bench", "--angles", "nan", "90", "90"],
         "hil kin fk: error: argument --angles: must be a finite number of degrees in [-360, 360], got 'nan'"),
    Case("rps-full-pose-off-the-constraints", ["kin", "ik", "--rig", "rps3_bench", "--pose", "0", "0", "220", "10", "-15", "0"],
         "hil: error: pose (0 mm, 0 mm, 220 mm, 10°, -15°, 0°) is unreachable: the 3rps cannot assemble it "
         "(x_mm, y_mm, yaw_deg follow from the others: give z_mm roll_deg pitch_deg with --constrained)"),
    Case("constrained-two-values", ["kin", "ik", "--rig", "rps3_bench", "--pose", "220", "10", "--constrained"],
         "hil: error: --pose --constrained: rig '3rps-desk' (3rps) takes its 3 independent coordinates "
         "z_mm roll_deg pitch_deg, got 2"),
    Case("constrained-nan", ["kin", "ik", "--rig", "rps3_bench", "--pose", "220", "nan", "0", "--constrained"],
         "hil kin ik: error: argument --pose: must be a finite number of mm or degrees in [-1e+06, 1e+06], got 'nan'"),
    Case("constrained-kind-without-coupling", ["kin", "ik", "--rig", "stewart_6ups_bench", "--pose", "200", "0", "0",
                                               "--constrained"],
         "hil: error: --constrained: rig '6ups-desk' (6ups) has no coupled pose coordinates; give the full --pose"),
    Case("rps-tilt-beyond-stroke", ["kin", "ik", "--rig", "rps3_bench", "--pose", "220", "60", "60", "--constrained"],
         "hil: error: pose (13.5 mm, 18 mm, 220 mm, 60°, 60°, 36.8699°) needs leg2 286.310 mm, outside the "
         "actuator range [168, 268] mm (--ignore-limits to print it anyway)"),
    Case("rrs-too-high-for-the-links", ["kin", "ik", "--rig", "rrs3_bench", "--pose", "260", "0", "0", "--constrained"],
         "hil: error: pose (0 mm, 0 mm, 260 mm, 0°, 0°, 0°) is unreachable: the 3rrs cannot assemble it"),
    Case("normal-with-two-values", ["kin", "ik", "--rig", "rps3_bench", "--pose", "220", "1", "--normal", "0.5", "0", "0.8"],
         "hil: error: --pose --normal: give only the platform height Z_MM, got 2 values"),
    Case("normal-pointing-down", ["kin", "ik", "--rig", "rps3_bench", "--pose", "220", "--normal", "0", "0", "-1"],
         "hil: error: --normal 0 0 -1: the platform normal must point up (z > 0) and not be the zero vector"),
    Case("normal-nan", ["kin", "ik", "--rig", "rps3_bench", "--pose", "220", "--normal", "0", "nan", "1"],
         "hil kin ik: error: argument --normal: must be a finite number of mm or degrees in [-1e+06, 1e+06], got 'nan'"),
    Case("normal-on-a-6ups", ["kin", "ik", "--rig", "stewart_6ups_bench", "--pose", "220", "--normal", "0", "0", "1"],
         "hil: error: --normal: rig '6ups-desk' (6ups) takes no platform normal; give the full --pose"),
    # --- dyn forces -------------------------------------------------------------------------
    Case("dyn-mass-zero", DYN + ["--rig", "rps3_bench", "--masses", "0", "0.3", "0.1", "--out", "{tmp}/f.csv"],
         "hil: error: --masses: M = 0 kg must be a positive finite mass"),
    Case("dyn-mass-negative", DYN + ["--rig", "rrs3_bench", "--masses", "0.8", "0.3", "-0.1", "--out", "{tmp}/f.csv"],
         "hil: error: --masses: m2 = -0.1 kg must be a positive finite mass"),
    Case("dyn-mass-nan", DYN + ["--rig", "rps3_bench", "--masses", "nan", "0.3", "0.1", "--out", "{tmp}/f.csv"],
         "hil dyn forces: error: argument --masses: must be a finite number of kg in [-1e+06, 1e+06], got 'nan'"),
    Case("dyn-trajectory-typo", ["dyn", "forces", "--rig", "rps3_bench", "--trajectory", "cnoe", "--duration", "12",
                                 "--out", "{tmp}/f.csv"],
         "hil dyn forces: error: argument --trajectory: invalid choice: 'cnoe' (choose from 'cone', 'ellipse')"),
    Case("dyn-duration-zero", ["dyn", "forces", "--rig", "rps3_bench", "--trajectory", "cone", "--duration", "0",
                               "--out", "{tmp}/f.csv"],
         "hil dyn forces: error: argument --duration: must be a finite number of seconds in (0, 3600], got '0'"),
    Case("dyn-kind-without-dynamics", DYN + ["--rig", "planar_3rpr_paper", "--out", "{tmp}/f.csv"],
         "re:hil: error: --rig: the planar_3rpr kind has no dynamics model \\(kinds with one: .*3rps, 3rrs.*\\)"),
    Case("dyn-rig-missing", DYN + ["--rig", "{tmp}/nope.toml", "--out", "{tmp}/f.csv"],
         "hil: error: {tmp}/nope.toml: (file): cannot read: No such file or directory"),
    Case("dyn-rig-not-toml", DYN + ["--rig", "{rigs}/README.md", "--out", "{tmp}/f.csv"],
         "hil: error: {rigs}/README.md: (syntax): not valid TOML: Expected '=' after a key in a key/value pair "
         "(at line 3, column 3)"),
    Case("dyn-out-exists", DYN + ["--rig", "rps3_bench", "--out", "{tmp}/f.csv"],
         "hil: error: {tmp}/f.csv: the file exists; give --force to replace it", setup=_existing),
    Case("dyn-out-not-csv", DYN + ["--rig", "rps3_bench", "--out", "{tmp}/f.txt"],
         "hil: error: --out {tmp}/f.txt: expected a .csv file (the plot goes beside it as .png)"),
    Case("dyn-trajectory-outside-workspace", DYN + ["--rig", "rps3_bench", "--z-mm", "300", "--out", "{tmp}/f.csv"],
         "hil: error: --trajectory: sample 0 (t = 0.0000 s) needs leg1 at 287.793 mm, outside its range [168, 268] mm"),
    Case("dyn-trajectory-beyond-the-links", DYN + ["--rig", "rrs3_bench", "--z-mm", "300", "--out", "{tmp}/f.csv"],
         "hil: error: --trajectory: sample 0 (t = 0.0000 s) is outside the workspace: the 3rrs cannot assemble it"),
    # --- rig files ----------------------------------------------------------------------------
    Case("rig-mass-missing", DYN + ["--rig", "{tmp}/rig.toml", "--out", "{tmp}/f.csv"],
         "hil: error: {tmp}/rig.toml: mechanism.platform_mass_kg: missing: the dynamics need all of platform_mass_kg, "
         "link1_mass_kg, link2_mass_kg", setup=_rig(RPS, "platform_mass_kg = 0.8\n", "")),
    Case("rig-mass-negative", DYN + ["--rig", "{tmp}/rig.toml", "--out", "{tmp}/f.csv"],
         "hil: error: {tmp}/rig.toml: mechanism.link1_mass_kg: -0.3 outside the allowed range (0.0, 10000.0]",
         setup=_rig(RPS, "link1_mass_kg = 0.3", "link1_mass_kg = -0.3")),
    Case("rig-no-masses-no-option", DYN + ["--rig", "{tmp}/rig.toml", "--out", "{tmp}/f.csv"],
         "hil: error: --masses: missing, and {tmp}/rig.toml gives no masses in [mechanism]",
         setup=_rig(RRS, "platform_mass_kg = 0.8\ncrank_mass_kg = 0.3\ncoupler_mass_kg = 0.1\n", "")),
    Case("rig-servo-span-disagrees", ["kin", "ik", "--rig", "{tmp}/rig.toml", "--pose", "200", "0", "0", "--constrained"],
         "hil: error: {tmp}/rig.toml: actuators: knee1: min_length_mm = 60 mm, but eq. (1) at servo_range_deg gives "
         "67.29 mm (the equivalent leg's span)",
         setup=_rig(RRS, 'name = "knee1"\nmodel = "MG996R hobby servo, potentiometer feedback"\nmin_length_mm = 67.293',
                    'name = "knee1"\nmodel = "MG996R hobby servo, potentiometer feedback"\nmin_length_mm = 60.0')),
    Case("rig-servo-range-beyond-180", ["kin", "ik", "--rig", "{tmp}/rig.toml", "--pose", "200", "0", "0", "--constrained"],
         "hil: error: {tmp}/rig.toml: mechanism.servo_range_deg: [30.0, 200.0] not within [0.0, 180.0]",
         setup=_rig(RRS, "servo_range_deg = [30.0, 150.0]", "servo_range_deg = [30.0, 200.0]")),
    Case("rig-radius-typo", ["kin", "ik", "--rig", "{tmp}/rig.toml", "--pose", "220", "0", "0", "--constrained"],
         "hil: error: {tmp}/rig.toml: mechanism.base_radius_mm: missing (required)",
         setup=_rig(RPS, "base_radius_mm = 100.0", "base_radius_m = 0.1")),
    Case("rig-crank-missing", ["kin", "ik", "--rig", "{tmp}/rig.toml", "--pose", "200", "0", "0", "--constrained"],
         "hil: error: {tmp}/rig.toml: mechanism.crank_length_mm: missing (required)",
         setup=_rig(RRS, "crank_length_mm = 130.0\n", "")),
    Case("rig-radius-and-joints", ["kin", "ik", "--rig", "{tmp}/rig.toml", "--pose", "220", "0", "0", "--constrained"],
         "hil: error: {tmp}/rig.toml: mechanism.base_joints_mm: give either base_radius_mm or base_joints_mm, not both",
         setup=_rig(RPS, "base_radius_mm = 100.0", "base_radius_mm = 100.0\nbase_joints_mm = [[1.0, 0.0, 0.0], "
                    "[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]")),
    Case("rig-collinear-joints", ["kin", "ik", "--rig", "{tmp}/rig.toml", "--pose", "220", "0", "0", "--constrained"],
         "hil: error: {tmp}/rig.toml: mechanism.base_joints_mm: the three joints are collinear",
         setup=_rig(RPS, "base_radius_mm = 100.0", "base_joints_mm = [[100.0, 0.0, 0.0], [0.0, 100.0, 0.0], "
                    "[-100.0, 200.0, 0.0]]")),
    Case("rig-link-length-in-metres", ["kin", "ik", "--rig", "{tmp}/rig.toml", "--pose", "220", "0", "0", "--constrained"],
         "hil: error: {tmp}/rig.toml: mechanism.link1_length_m: unknown key (misspelt?)",
         setup=_rig(RPS, "link1_length_mm = 150.0", "link1_length_m = 0.15")),
]


@parametrize(CASES)
def test_bad_3rps_3rrs_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
