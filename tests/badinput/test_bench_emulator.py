"""Bad inputs of `hil bench emulator`: refused at once with one line, exit 2, nothing written."""

from tests.badinput.conftest import Case, check_case, parametrize

# the cases run `hil bench ...`, the alias; argparse names the command `hil perf`
USAGE = "hil perf emulator: error: "

CASES = [
    Case("emulator-rate-not-a-number", ["bench", "emulator", "--rates", "200,abc"],
         USAGE + "argument --rates: must be a finite number of Hz in [1, 10000], got 'abc' (in '200,abc')"),
    Case("emulator-rates-empty", ["bench", "emulator", "--rates", ","],
         USAGE + "argument --rates: must be a comma-separated list, got ','"),
    Case("emulator-setpoint-zero", ["bench", "emulator", "--setpoint-ms", "20,0"],
         USAGE + "argument --setpoint-ms: must be a finite number of ms in (0, 3.6e+06], got '0' (in '20,0')"),
    Case("emulator-unknown-stage", ["bench", "emulator", "--stage", "encoder"],
         USAGE + "argument --stage: invalid choice: 'encoder' (choose from 'device', 'sensors')"),
    Case("emulator-seconds-nan", ["bench", "emulator", "--seconds", "nan"],
         USAGE + "argument --seconds: must be a finite number of seconds in (0, 604800], got 'nan'"),
]


@parametrize(CASES)
def test_bench_emulator_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
