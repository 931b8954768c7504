"""Bad input to `hil bench loops-onboard` (the on-board loop solve's cost, hil/perf/loops_onboard.py)
and to the firmware generator behind it: a typo'd or missing rig, a file that is not a rig, a rig
whose firmware has no loop solve, potentiometers the firmware cannot read (adc_bits beyond the
ADC's 10 bits plus 2 by oversampling), a count that is not one: each is one line and exit 2, and
writes nothing."""

from __future__ import annotations

from .conftest import RIGS, Case, check_case, parametrize

BENCH = ["bench", "loops-onboard"]
SHIPPED = ("planar_3rpr_loops, planar_3rpr_paper, planar_3rpr_paper_dynamics, rps3_bench, rps3_loops, rrs3_bench, "
           "stewart_6ups_bench, stewart_6ups_dietmaier40, tripod_gimbal, tripod_gimbal_eq15")


def _tripod_first_pot_13_bits(tmp):
    text = (RIGS / "tripod_gimbal.toml").read_text(encoding="utf-8")
    assert "adc_bits = 12" in text
    (tmp / "tripod.toml").write_text(text.replace("adc_bits = 12", "adc_bits = 13", 1), encoding="utf-8")


def _not_a_rig(tmp):
    (tmp / "notes.toml").write_text("this is not TOML\n", encoding="utf-8")


CASES = [
    Case("rig-typo", BENCH + ["--rig", "tripod_gimbl"],
         f"hil: error: tripod_gimbl: (file): no such rig file, nor a rig of that name in rigs/; did you mean "
         f"tripod_gimbal? the shipped rigs are {SHIPPED}"),
    Case("rig-missing-file", BENCH + ["--rig", "{tmp}/absent.toml"],
         "hil: error: {tmp}/absent.toml: (file): cannot read: No such file or directory"),
    Case("rig-not-toml", BENCH + ["--rig", "{tmp}/notes.toml"],
         "re:hil: error: {tmp}/notes.toml: \\(syntax\\): not valid TOML: .*", setup=_not_a_rig),
    Case("rig-without-loop-solve", BENCH + ["--rig", "planar_3rpr_paper"],
         "hil: error: --rig planar_3rpr_paper: its firmware has no on-board loop solve (a loop file's direct "
         "kinematics, estimators_loops.c)"),
    Case("adc-bits-beyond-oversampling", BENCH + ["--rig", "{tmp}/tripod.toml"],
         "hil: error: --rig {tmp}/tripod.toml: {tmp}/tripod.toml: adc_bits [12, 13]: the firmware reads every "
         "potentiometer with one resolution, 10 bits (the Mega's ADC) or 11-12 by oversampling",
         setup=_tripod_first_pot_13_bits),
    Case("nudge-zero", BENCH + ["--nudge", "0"],
         "hil perf loops-onboard: error: argument --nudge: must be an integer in [1, 1000000000], got '0'"),
    Case("nudge-nan", BENCH + ["--nudge", "nan"],
         "hil perf loops-onboard: error: argument --nudge: must be an integer in [1, 1000000000], got 'nan'"),
]


@parametrize(CASES)
def test_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
