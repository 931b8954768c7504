"""Bad input to `hil bench firmware --profile` (hil/perf/firmware_paper.py): each is one line and
exit 2, and writes nothing. The wrong-image cases run a board for a moment (no samples measured)."""

from __future__ import annotations

from .conftest import ROOT, Case, check_case, parametrize

BENCH = ["bench", "firmware", "--samples", "5", "--repeats", "1"]
PAPER = BENCH + ["--profile", "paper"]
FAST_IMAGE = str(ROOT / "firmware_proto/firmware/build/firmware.elf")
PAPER_IMAGE = str(ROOT / "firmware_proto/firmware/build/paper/firmware.elf")


def _text(name: str, content: str):
    def setup(tmp):
        (tmp / name).write_text(content)
    return setup


CASES = [
    Case("profile-typo", BENCH + ["--profile", "papr"],
         "hil perf firmware: error: argument --profile: invalid choice: 'papr' (choose from 'fast', 'paper')"),
    Case("profile-another-kind", PAPER + ["--rig", "stewart_6ups_bench"],
         "hil: error: --profile paper: the paper's Table 2 is of its planar bench; rig 6ups-desk "
         "(--rig stewart_6ups_bench) is another kind (use --profile fast)"),
    Case("profile-modes-typo", PAPER + ["--modes", "5d"],
         "hil: error: --modes: unknown row(s) 5d (rows: 1, 2, 3, 4, 5a, 5b, 5c, 6a, 6b, 6c, 7)"),
    Case("profile-samples-nan", PAPER + ["--samples", "nan"],
         "hil perf firmware: error: argument --samples: must be an integer in [1, 1000000000], got 'nan'"),
    Case("profile-rig-missing", PAPER + ["--rig", "{tmp}/nosuch.toml"],
         "hil: error: {tmp}/nosuch.toml: (file): cannot read: No such file or directory"),
    Case("profile-firmware-missing", PAPER + ["--firmware", "{tmp}/nope.elf"],
         "hil: error: --firmware {tmp}/nope.elf: {tmp}/nope.elf: firmware not found; run `make build`"),
    Case("profile-firmware-not-elf", PAPER + ["--firmware", "{tmp}/notes.elf"],
         "hil: error: --firmware {tmp}/notes.elf: {tmp}/notes.elf: not an AVR ELF image (build one with `make build`)",
         setup=_text("notes.elf", "not an image\n")),
    Case("profile-paper-given-the-fast-image", PAPER + ["--modes", "1", "--firmware", FAST_IMAGE],
         f"hil: error: --firmware {FAST_IMAGE}: streams binary frames, not the paper profile's text lines "
         "(build it: make -C firmware_proto/firmware PROFILE=paper)"),
    Case("profile-fast-given-the-paper-image", BENCH + ["--modes", "1", "--firmware", PAPER_IMAGE],
         f"hil: error: --firmware {PAPER_IMAGE}: no SAMPLE frame within 1 s of START in row 1 "
         "(a paper-profile image? use --profile paper)"),
]


@parametrize(CASES)
def test_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
