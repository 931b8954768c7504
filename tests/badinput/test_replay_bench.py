"""Bad inputs of `hil perf replay` (alias `hil bench replay`), whose --minutes runs the long-
recording benchmark: refused at once with one line, exit 2, nothing written."""

from tests.badinput.conftest import Case, check_case, parametrize

USAGE = "hil perf replay: error: "
MINUTES = "argument --minutes: must be a finite number of minutes in (0, 1440], got "

CASES = [
    Case("rate-without-minutes", ["perf", "replay", "--rate", "500"],
         "hil: error: --rate: only with --minutes (the 14 s session runs at the paper's 57.85 Hz)"),
    Case("minutes-nan", ["perf", "replay", "--minutes", "nan"], USAGE + MINUTES + "'nan'"),
    Case("minutes-typo", ["perf", "replay", "--minutes", "6o"], USAGE + MINUTES + "'6o'"),
    Case("minutes-zero", ["perf", "replay", "--minutes", "1,0"], USAGE + MINUTES + "'0'"),
    Case("rate-nan", ["perf", "replay", "--minutes", "60", "--rate", "nan"],
         USAGE + "argument --rate: must be a finite number of Hz in [1, 10000], got 'nan'"),
]


@parametrize(CASES)
def test_bad_replay_bench_input_is_one_line_and_changes_nothing(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
