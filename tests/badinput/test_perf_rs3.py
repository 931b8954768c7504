"""Bad inputs of `hil perf rs3`: refused at once with one line, exit 2, nothing written."""

from tests.badinput.conftest import Case, check_case, parametrize

USAGE = "hil perf rs3: error: "

CASES = [
    Case("n-zero", ["perf", "rs3", "--n", "0"], USAGE + "argument --n: must be an integer in [1, 1000000000], got '0'"),
    Case("n-nan", ["perf", "rs3", "--n", "nan"], USAGE + "argument --n: must be an integer in [1, 1000000000], got 'nan'"),
    Case("n-all-typo", ["perf", "rs3", "--n-all", "5o"],
         USAGE + "argument --n-all: must be an integer in [1, 1000000000], got '5o'"),
    Case("n-dyn-negative", ["perf", "rs3", "--n-dyn", "-3"],
         USAGE + "argument --n-dyn: must be an integer in [1, 1000000000], got '-3'"),
    Case("repeat-inf", ["perf", "rs3", "--repeat", "inf"],
         USAGE + "argument --repeat: must be an integer in [1, 1000000000], got 'inf'"),
    Case("rig-typo", ["perf", "rs3", "--rigs", "rps3_bnch"],
         # the list of shipped rigs after the suggestion grows with the rigs/ folder
         "re:hil: error: rps3_bnch: \\(file\\): no such rig file, nor a rig of that name in rigs/; did you mean "
         "rps3_bench\\? the shipped rigs are .*"),
    Case("rig-missing-file", ["perf", "rs3", "--rigs", "{tmp}/gone.toml"],
         "hil: error: {tmp}/gone.toml: (file): cannot read: No such file or directory"),
    Case("rig-not-toml", ["perf", "rs3", "--rigs", "{tmp}/notes.toml"],
         "hil: error: {tmp}/notes.toml: (syntax): not valid TOML: Expected '=' after a key in a key/value pair "
         "(at line 1, column 6)",
         setup=lambda tmp: (tmp / "notes.toml").write_text("some notes here\n")),
    Case("rig-of-another-kind", ["perf", "rs3", "--rigs", "planar_3rpr_paper"],
         "hil: error: --rigs planar_3rpr_paper: a planar_3rpr rig; this benchmark needs a kind with all-solutions "
         "direct kinematics and dynamics"),
]


@parametrize(CASES)
def test_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
