"""Bad input to `hil perf orientation` (the 6-UPS orientation DK and its 7-IMU streaming chain):
typo'd and out-of-range counts, NaN, a missing, a wrong and a malformed rig file, and a planar
rig (in test_6ups_modes.py). Each a one-line error, exit 2, no file touched."""

from __future__ import annotations

from tests.badinput.conftest import Case, check_case, parametrize

PERF = ["perf", "orientation"]


def _not_toml(tmp):
    (tmp / "rig.toml").write_text("[mechanism\nkind = 6ups\n")


def _binary(tmp):
    (tmp / "rig.toml").write_bytes(b"\x89MCAP0\r\n\x00\x01\x02")


CASES = [
    Case("n-zero", PERF + ["--n", "0"],
         "hil perf orientation: error: argument --n: must be an integer in [1, 1000000000], got '0'"),
    Case("n-nan", PERF + ["--n", "nan"],
         "hil perf orientation: error: argument --n: must be an integer in [1, 1000000000], got 'nan'"),
    Case("stream-samples-negative", PERF + ["--stream-samples", "-3"],
         "hil perf orientation: error: argument --stream-samples: must be an integer in [1, 1000000000], got '-3'"),
    Case("repeat-typo", PERF + ["--repeat", "x"],
         "hil perf orientation: error: argument --repeat: must be an integer in [1, 1000000000], got 'x'"),
    Case("option-typo", PERF + ["--rgi", "stewart_6ups_bench"], "hil: error: unrecognized arguments: --rgi stewart_6ups_bench"),
    Case("rig-missing", PERF + ["--rig", "{tmp}/none.toml"],
         "hil: error: {tmp}/none.toml: (file): cannot read: No such file or directory"),
    Case("rig-malformed", PERF + ["--rig", "{tmp}/rig.toml"], "re:hil: error: .*rig\\.toml.*", setup=_not_toml),
    Case("rig-binary", PERF + ["--rig", "{tmp}/rig.toml"], "re:hil: error: .*rig\\.toml.*", setup=_binary),
]


@parametrize(CASES)
def test_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
