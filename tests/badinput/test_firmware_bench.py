"""Bad input to `hil bench firmware` (hil/perf/firmware.py): each is one line and exit 2,
before any board runs, and writes nothing."""

from __future__ import annotations

import pytest

from .conftest import Case, check_case, parametrize


def _text(name: str, content: str):
    def setup(tmp):
        (tmp / name).write_text(content)
    return setup


BENCH = ["bench", "firmware", "--samples", "10", "--repeats", "1"]
ROWS = "1, 2, 3, 4, 5a, 5b, 5c, 6a, 6b, 6c, 7"

CASES = [
    Case("modes-typo", BENCH + ["--modes", "4,6d"], f"hil: error: --modes: unknown row(s) 6d (rows: {ROWS})"),
    Case("modes-typo-6ups", BENCH + ["--rig", "stewart_6ups_bench", "--modes", "row4"],
         f"hil: error: --modes: unknown row(s) row4 (rows: {ROWS})"),
    Case("modes-empty-item", BENCH + ["--modes", "1,,4"], f"hil: error: --modes: unknown row(s)  (rows: {ROWS})"),
    Case("samples-nan", BENCH + ["--samples", "nan"],
         "hil perf firmware: error: argument --samples: must be an integer in [1, 1000000000], got 'nan'"),
    Case("samples-zero", BENCH + ["--samples", "0"],
         "hil perf firmware: error: argument --samples: must be an integer in [1, 1000000000], got '0'"),
    Case("repeats-negative", BENCH + ["--repeats", "-2"],
         "hil perf firmware: error: argument --repeats: must be an integer in [1, 1000000000], got '-2'"),
    Case("rig-missing", BENCH + ["--rig", "{tmp}/nosuch.toml"],
         "hil: error: {tmp}/nosuch.toml: (file): cannot read: No such file or directory"),
    Case("rig-malformed", BENCH + ["--rig", "{tmp}/bad.toml"],
         "hil: error: {tmp}/bad.toml: (syntax): not valid TOML: Expected ']' at the end of a table declaration "
         "(at line 1, column 5)", setup=_text("bad.toml", "[rig\nname = 1\n")),
    Case("rig-image-not-built", BENCH + ["--rig", "stewart_6ups_dietmaier40"],
         "re:hil: error: --rig stewart_6ups_dietmaier40: .*/firmware_proto/firmware/build/stewart_6ups_dietmaier40/"
         "firmware\\.elf: firmware not found; run `make -C firmware_proto/firmware RIG=stewart_6ups_dietmaier40`"),
    Case("firmware-missing", BENCH + ["--firmware", "{tmp}/nope.elf"],
         "hil: error: --firmware {tmp}/nope.elf: {tmp}/nope.elf: firmware not found; run `make build`"),
    Case("firmware-not-an-image", BENCH + ["--firmware", "{tmp}/notes.elf"],
         "hil: error: --firmware {tmp}/notes.elf: {tmp}/notes.elf: not an AVR ELF image (build one with `make build`)",
         setup=_text("notes.elf", "not firmware\n")),
]


@parametrize(CASES)
def test_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
