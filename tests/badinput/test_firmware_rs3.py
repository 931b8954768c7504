"""Bad input to `hil bench firmware` for the 3-RPS and 3-RRS rigs, whose images now run rows 5-7
(estimators_rs3.c): each is one line and exit 2, before the benchmark's progress starts, and
writes nothing. An image built for another rig with the same counts (the planar bench's 4 IMUs
and 3 pots) would run and time another rig's work, so it is refused by the rig id its INFO
reports."""

from __future__ import annotations

import shutil

import pytest

from hil.devices.virtual_board import DEFAULT_FIRMWARE

from .conftest import Case, check_case, parametrize

BENCH = ["bench", "firmware", "--samples", "10", "--repeats", "1"]
ROWS = "1, 2, 3, 4, 5a, 5b, 5c, 6a, 6b, 6c, 7"


def _planar_image(tmp):
    if not DEFAULT_FIRMWARE.exists():
        pytest.fail(f"{DEFAULT_FIRMWARE} is not built: run `make build`")
    shutil.copy(DEFAULT_FIRMWARE, tmp / "planar.elf")


CASES = [
    Case("rrs3-modes-typo", BENCH + ["--rig", "rrs3_bench", "--modes", "6a,7b"],
         f"hil: error: --modes: unknown row(s) 7b (rows: {ROWS})"),
    Case("rps3-modes-nan", BENCH + ["--rig", "rps3_bench", "--modes", "nan"],
         f"hil: error: --modes: unknown row(s) nan (rows: {ROWS})"),
    Case("rps3-image-of-another-rig", BENCH + ["--rig", "rps3_bench", "--firmware", "{tmp}/planar.elf", "--modes", "6a"],
         "hil: error: --firmware {tmp}/planar.elf: the image reports rig id '3rpr-paper', not '3rps-desk' "
         "(--rig rps3_bench); build the rig's image (`make -C firmware_proto/firmware RIG=name`)",
         setup=_planar_image),
]


@parametrize(CASES)
def test_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
