"""Bad loop files and bad input to the loop-closure commands (hil kin on a loop file, hil perf
loops --rig): an unclosed circuit, a pair referenced but not defined, too few or too many
actuated variables for the mobility, a variable a pair does not have, an element a link does
not have, NaN and typo'd keys in a loop file, a pose or lengths of the wrong count, a NaN pose,
lengths outside the actuators' range, a missing rig, a benchmark rig without a workspace, bad
`hil kin drive` options.
Each is one line naming the file and item, exit 2."""

from __future__ import annotations

from pathlib import Path

from tests.badinput.conftest import RIGS, Case, check_case, parametrize

TRIPOD = (RIGS / "tripod_gimbal.toml").read_text(encoding="utf-8")
CIRCUIT_2 = '["C1", "P1", "S1", "S3", "P3", "C3"]'
ACTUATED = 'actuated = ["C1.c", "C2.c", "C3.c", "P1", "P2", "P3"]'
IK = ["kin", "ik", "--rig", "{tmp}/rig.toml", "--pose", "0", "0", "100", "0", "0", "0"]
SIX = ["50", "50", "50", "206", "206", "206"]


def _tripod(old: str, new: str):
    assert TRIPOD.count(old) == 1, old

    def setup(tmp: Path) -> None:
        (tmp / "rig.toml").write_text(TRIPOD.replace(old, new), encoding="utf-8")
    return setup


def _no_workspace(tmp: Path) -> None:
    (tmp / "rig.toml").write_text(TRIPOD[: TRIPOD.index("[workspace]")], encoding="utf-8")


CASES = [
    Case("unclosed-circuit", IK, "hil: error: {tmp}/rig.toml: mechanism.circuits[1]: not closed: the last pair 'P3' "
         "and the first 'C1' share no link", setup=_tripod(CIRCUIT_2, '["C1", "P1", "S1", "S3", "P3"]')),
    Case("circuit-pair-not-defined", IK, "hil: error: {tmp}/rig.toml: mechanism.circuits[1]: pair 'S4' is not defined",
         setup=_tripod(CIRCUIT_2, '["C1", "P1", "S1", "S4", "P3", "C3"]')),
    Case("too-few-actuated", IK, "hil: error: {tmp}/rig.toml: mechanism.actuated: 5 actuated variable(s) for a "
         "mechanism of mobility 6 (18 variables, 12 independent closure equations)",
         setup=_tripod(ACTUATED, 'actuated = ["C1.c", "C2.c", "C3.c", "P1", "P2"]')),
    Case("too-many-actuated", IK, "hil: error: {tmp}/rig.toml: mechanism.actuated: 7 actuated variable(s) for a "
         "mechanism of mobility 6 (18 variables, 12 independent closure equations)",
         setup=_tripod(ACTUATED, 'actuated = ["C1.c", "C2.c", "C3.c", "P1", "P2", "P3", "C1.gamma"]')),
    Case("actuated-pair-not-defined", IK, "hil: error: {tmp}/rig.toml: mechanism.actuated: 'P4': pair 'P4' is not "
         "defined", setup=_tripod(ACTUATED, 'actuated = ["C1.c", "C2.c", "C3.c", "P1", "P2", "P4"]')),
    Case("actuated-slot-not-a-variable", IK, "hil: error: {tmp}/rig.toml: mechanism.actuated: 'P3.gamma': pair 'P3' "
         "(prismatic) has variables c",
         setup=_tripod(ACTUATED, 'actuated = ["C1.c", "C2.c", "C3.c", "P1", "P2", "P3.gamma"]')),
    Case("pair-element-not-defined", IK, "hil: error: {tmp}/rig.toml: mechanism.pairs[2] 'S1'.between: link 'rod1' "
         "has no element 'Q' (its elements: P, S)",
         setup=_tripod('between = ["rod1.S", "platform.B1"]', 'between = ["rod1.Q", "platform.B1"]')),
    Case("pair-link-not-defined", IK, "hil: error: {tmp}/rig.toml: mechanism.pairs[2] 'S1'.between: link 'rod9' is "
         "not defined (links: base, cyl1, cyl2, cyl3, platform, rod1, rod2, rod3)",
         setup=_tripod('between = ["rod1.S", "platform.B1"]', 'between = ["rod9.S", "platform.B1"]')),
    Case("parameter-nan", IK, "hil: error: {tmp}/rig.toml: mechanism.links.base.A1.a_mm: must be finite, got nan",
         setup=_tripod("A1 = { a_mm = -178.205080756888", "A1 = { a_mm = nan")),
    Case("parameter-typo", IK, "hil: error: {tmp}/rig.toml: mechanism.links.rod1.S.gama_deg: unknown key (misspelt?)",
         setup=_tripod("S = { beta_deg = -75.963756532074, gamma_deg = 30 }",
                       "S = { beta_deg = -75.963756532074, gama_deg = 30 }")),
    Case("variable-given-as-constant", IK, "hil: error: {tmp}/rig.toml: mechanism.pairs[1].c_mm: c is the variable of "
         "a prismatic pair: give its start in initial",
         setup=_tripod('between = ["cyl1.P", "rod1.P"]', 'between = ["cyl1.P", "rod1.P"]\nc_mm = 3.0')),
    Case("pose-form-typo", IK, "hil: error: {tmp}/rig.toml: mechanism.pose: 'plane' is not one of 'planar', 'spatial'",
         setup=_tripod('pose = "spatial"', 'pose = "plane"')),
    Case("body-link-not-defined", IK, "hil: error: {tmp}/rig.toml: mechanism.bodies[0].link: link 'rodd1' is not "
         "defined (links: base, cyl1, cyl2, cyl3, platform, rod1, rod2, rod3)",
         setup=_tripod('link = "rod1"', 'link = "rodd1"')),
    Case("tripod-pose-count", ["kin", "ik", "--rig", "tripod_gimbal", "--pose", "0", "0", "100"],
         "hil: error: --pose: rig 'tripod-gimbal' (loop_closure) takes 6 pose values x_mm y_mm z_mm roll_deg "
         "pitch_deg yaw_deg, got 3"),
    Case("tripod-pose-nan", ["kin", "ik", "--rig", "tripod_gimbal", "--pose", "0", "0", "100", "0", "0", "nan"],
         "hil kin ik: error: argument --pose: must be a finite number of mm or degrees in [-1e+06, 1e+06], got 'nan'"),
    Case("tripod-pose-beyond-stroke", ["kin", "ik", "--rig", "tripod_gimbal", "--pose", "0", "0", "500", "0", "0", "0"],
         "hil: error: pose (0 mm, 0 mm, 500 mm, 0°, 0°, 0°) needs slide1 450.000 mm, slide2 450.000 mm, slide3 "
         "450.000 mm, outside the actuator range [20, 80] mm (--ignore-limits to print it anyway)"),
    Case("tripod-lengths-count", ["kin", "fk", "--rig", "tripod_gimbal", "--lengths", "50", "50", "50"],
         "hil: error: --lengths: rig 'tripod-gimbal' (loop_closure) has 6 actuators (slide1 slide2 slide3 leg1 leg2 "
         "leg3), got 3 values"),
    Case("tripod-length-beyond-stroke", ["kin", "fk", "--rig", "tripod_gimbal", "--method", "nr", "--lengths",
                                         "50", "50", "50", "206", "206", "300"],
         "hil: error: length of leg3 = 300 mm is outside its actuator range [190, 225] mm (--ignore-limits to solve "
         "the geometry anyway)"),
    Case("tripod-method-all", ["kin", "fk", "--rig", "tripod_gimbal", "--lengths", *SIX],
         "hil: error: --method all: the loop_closure kind cannot enumerate its assembly modes; use --method nr "
         "--guess X_MM Y_MM Z_MM ROLL_DEG PITCH_DEG YAW_DEG"),
    Case("tripod-rig-typo", ["kin", "fk", "--rig", "tripod_gimbal_eq51", "--method", "nr", "--lengths", *SIX],
         "re:hil: error: tripod_gimbal_eq51: \\(file\\): no such rig file, nor a rig of that name in rigs/; did you "
         "mean tripod_gimbal_eq15\\? the shipped rigs are .*"),
    Case("perf-rig-missing", ["perf", "loops", "--rig", "{tmp}/nope.toml"],
         "hil: error: {tmp}/nope.toml: (file): cannot read: No such file or directory"),
    Case("perf-rig-without-workspace", ["perf", "loops", "--rig", "{tmp}/rig.toml"],
         "hil: error: --rig {tmp}/rig.toml: the rig has no [workspace]: the benchmark's drive motion spans it",
         setup=_no_workspace),
    Case("drive-out-not-csv", ["kin", "drive", "--rig", "tripod_gimbal", "--out", "{tmp}/d.txt"],
         "hil: error: --out {tmp}/d.txt: expected a .csv file (the plot goes beside it as .png)"),
    Case("drive-out-exists", ["kin", "drive", "--rig", "tripod_gimbal", "--out", "{tmp}/d.csv"],
         "hil: error: {tmp}/d.csv: the file exists; give --force to replace it",
         setup=lambda tmp: (tmp / "d.csv").write_text("mine\n", encoding="utf-8")),
    Case("drive-out-folder-missing", ["kin", "drive", "--rig", "tripod_gimbal", "--out", "{tmp}/no/d.csv"],
         "hil: error: {tmp}/no/d.csv: the folder {tmp}/no does not exist"),
    Case("drive-amplitude-nan", ["kin", "drive", "--rig", "tripod_gimbal", "--amplitude", "nan", "--out", "{tmp}/d.csv"],
         "hil kin drive: error: argument --amplitude: must be a finite number in (0, 0.5], got 'nan'"),
    Case("drive-alternate-beyond", ["kin", "drive", "--rig", "tripod_gimbal", "--alternate", "7", "--out",
                                    "{tmp}/d.csv"],
         "hil: error: --alternate 7: rig 'tripod-gimbal' has actuators 1..6 (slide1 slide2 slide3 leg1 leg2 leg3)"),
    Case("drive-too-many-samples", ["kin", "drive", "--rig", "tripod_gimbal", "--duration", "3600", "--rate", "10000",
                                    "--out", "{tmp}/d.csv"],
         "hil: error: --duration 3600 s at --rate 10000 Hz is over 1000000 samples"),
    Case("drive-beyond-stroke", ["kin", "drive", "--rig", "planar_3rpr_paper", "--amplitude", "0.5", "--out",
                                 "{tmp}/d.csv"],
         "re:hil: error: --amplitude 0.5: leg\\d reaches [\\d.]+ mm at t = [\\d.]+ s, outside its range "
         "\\[168, 268\\] mm \\(its home value [\\d.]+ mm\\): a smaller --amplitude"),
    Case("drive-bad-loop-file", ["kin", "drive", "--rig", "{tmp}/rig.toml", "--out", "{tmp}/d.csv"],
         "hil: error: {tmp}/rig.toml: mechanism.circuits[1]: pair 'S4' is not defined",
         setup=_tripod(CIRCUIT_2, '["C1", "P1", "S1", "S4", "P3", "C3"]')),
    Case("perf-steps-zero", ["perf", "loops", "--rig", "tripod_gimbal", "--steps", "0"],
         "hil perf loops: error: argument --steps: must be an integer in [1, 1000000000], got '0'"),
]


@parametrize(CASES)
def test_bad_loop_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
