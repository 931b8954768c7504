"""Bad error-model parameters: the rig file's [emulator] table and the matching emulator options
(hil.core.error_model): each refused in one line naming the file and key, or the option, with
its unit, before any file is created."""

from tests.badinput.conftest import RIGS, Case, check_case, parametrize

RIG_TEXT = (RIGS / "planar_3rpr_paper.toml").read_text(encoding="utf-8")
RUN = ["run", "--emulate", "--rig", "{tmp}/rig.toml", "--out", "{tmp}/s.mcap", "--no-progress"]
RUN_PAPER = ["run", "--emulate", "--rig", "planar_3rpr_paper", "--out", "{tmp}/s.mcap", "--no-progress"]


def _table(body: str):
    def setup(tmp):
        (tmp / "rig.toml").write_text(RIG_TEXT + "\n[emulator]\n" + body + "\n", encoding="utf-8")
    return setup


def _key(id_, body, message):
    return Case(id_, RUN, f"hil: error: {{tmp}}/rig.toml: emulator.{message}", setup=_table(body))


CASES = [
    _key("rig-key-typo", "pot_ofset_mm = 0.1", "pot_ofset_mm: unknown key (misspelt?)"),
    _key("rig-key-nan", "pot_offset_mm = nan", "pot_offset_mm: must be finite, got nan"),
    _key("rig-key-out-of-range", "pot_offset_mm = 20.0", "pot_offset_mm: 20 mm outside the allowed range [0, 10] mm"),
    _key("rig-key-not-a-bool", "dlpf = 1", "dlpf: expected true or false, got 1"),
    _key("rig-key-dlpf-setting", "dlpf_cfg = 8", "dlpf_cfg: 8 outside the allowed range [0, 7]"),
    _key("rig-key-vibration-shape", "vibration_mps2 = [1.0, 2.0]", "vibration_mps2: expected shape [4], got [2]"),
    _key("rig-key-text", 'i2c_clock_khz = "fast"', "i2c_clock_khz: expected a number, got 'fast'"),
    _key("rig-key-negative-seed", "geometry_seed = -1", "geometry_seed: -1 outside the allowed range [0, 4294967295]"),
    Case("fidelity-rig-missing", ["bench", "fidelity", "--seeds", "1", "--rig", "{tmp}/nope.toml"],
         "hil: error: {tmp}/nope.toml: (file): cannot read: No such file or directory"),
    Case("fidelity-rig-of-another-kind", ["bench", "fidelity", "--seeds", "1", "--rig", "stewart_6ups_bench"],
         "hil: error: --rig stewart_6ups_bench: a 6ups rig; the paper's claims are of its planar_3rpr bench "
         "(give a rig file of that kind, e.g. planar_3rpr_paper with an [emulator] table)"),
    Case("fidelity-rig-bad-key", ["bench", "fidelity", "--seeds", "1", "--rig", "{tmp}/rig.toml"],
         "hil: error: {tmp}/rig.toml: emulator.dlpf_cfg: 8 outside the allowed range [0, 7]",
         setup=_table("dlpf_cfg = 8")),
    Case("option-dlpf-setting", [*RUN_PAPER, "--dlpf-cfg", "9"],
         "hil run: error: argument --dlpf-cfg: must be an integer in [0, 7], got '9'"),
    Case("option-dlpf-switch", [*RUN_PAPER, "--dlpf", "maybe"],
         "hil run: error: argument --dlpf: expected on or off (1/0), got 'maybe'"),
    Case("option-i2c-nan", [*RUN_PAPER, "--i2c-clock-khz", "nan"],
         "hil run: error: argument --i2c-clock-khz: must be a finite number of kHz in [10, 1000], got 'nan'"),
    Case("option-vibration-count", [*RUN_PAPER, "--vibration-mps2", "1,2"],
         "hil run: error: argument --vibration-mps2: expected 4 comma-separated values, got '1,2'"),
    Case("option-smplrt-div-fraction", [*RUN_PAPER, "--smplrt-div", "1.5"],
         "hil run: error: argument --smplrt-div: must be an integer in [0, 255], got '1.5'"),
    Case("option-pot-noise-negative", [*RUN_PAPER, "--pot-noise-lsb", "-1"],
         "hil run: error: argument --pot-noise-lsb: must be a finite number of counts in [0, 100], got '-1'"),
]


@parametrize(CASES)
def test_bad_error_model(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
