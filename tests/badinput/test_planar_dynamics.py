"""Bad input for the planar 3-RPR's rig-switched dynamics and `hil dyn forces` on it: masses
≤ 0 or not finite, a dynamics key missing beside the others (named), a centre off its link, a
force limit without the model, a typo'd key, and the command's options that do not fit the
kind (the cone, --z-mm, a planar rig without the keys). Each gives one line and exit 2, and
writes nothing."""

from __future__ import annotations

from pathlib import Path

from tests.badinput.conftest import RIGS, Case, check_case, parametrize

DYN_RIG = (RIGS / "planar_3rpr_paper_dynamics.toml").read_text(encoding="utf-8")
PAPER = (RIGS / "planar_3rpr_paper.toml").read_text(encoding="utf-8")
FORCES = ["dyn", "forces", "--rig", "{tmp}/rig.toml", "--trajectory", "ellipse", "--duration", "10",
          "--out", "{tmp}/f.csv"]
SHIPPED = ["dyn", "forces", "--rig", "planar_3rpr_paper_dynamics", "--duration", "10", "--out", "{tmp}/f.csv"]
RUN = ["run", "--emulate", "--rig", "{tmp}/rig.toml", "--duration", "2", "--out", "{tmp}/a.mcap"]
ALL_KEYS = "platform_mass_kg, link1_mass_kg, link2_mass_kg, link1_length_mm, link2_length_mm"


def _rig(text, old, new):
    assert text.count(old) == 1, old

    def setup(tmp: Path) -> None:
        (tmp / "rig.toml").write_text(text.replace(old, new), encoding="utf-8")
    return setup


CASES = [
    # --- the rig file's dynamics keys ----------------------------------------------------------
    Case("platform-mass-zero", FORCES, "hil: error: {tmp}/rig.toml: mechanism.platform_mass_kg: 0 outside the "
         "allowed range (0.0, 10000.0]", setup=_rig(DYN_RIG, "platform_mass_kg = 0.12", "platform_mass_kg = 0.0")),
    Case("link1-mass-negative", FORCES, "hil: error: {tmp}/rig.toml: mechanism.link1_mass_kg: -0.058 outside the "
         "allowed range (0.0, 10000.0]", setup=_rig(DYN_RIG, "link1_mass_kg = 0.058", "link1_mass_kg = -0.058")),
    Case("link2-mass-nan", FORCES, "hil: error: {tmp}/rig.toml: mechanism.link2_mass_kg: must be finite, got nan",
         setup=_rig(DYN_RIG, "link2_mass_kg = 0.016", "link2_mass_kg = nan")),
    Case("link2-mass-text", FORCES, "hil: error: {tmp}/rig.toml: mechanism.link2_mass_kg: expected a number, got '16 g'",
         setup=_rig(DYN_RIG, "link2_mass_kg = 0.016", "link2_mass_kg = \"16 g\"")),
    Case("link-length-missing", FORCES, f"hil: error: {{tmp}}/rig.toml: mechanism.link2_length_mm: missing: the "
         f"dynamics need all of {ALL_KEYS}", setup=_rig(DYN_RIG, "link2_length_mm = 120.0\n", "")),
    Case("mass-missing", RUN, f"hil: error: {{tmp}}/rig.toml: mechanism.platform_mass_kg: missing: the dynamics need "
         f"all of {ALL_KEYS}", setup=_rig(DYN_RIG, "platform_mass_kg = 0.12\n", "")),
    Case("mass-key-typo", FORCES, f"hil: error: {{tmp}}/rig.toml: mechanism.link1_mass_kg: missing: the dynamics need "
         f"all of {ALL_KEYS}", setup=_rig(DYN_RIG, "link1_mass_kg = 0.058", "link1_mas_kg = 0.058")),
    Case("link-length-zero", RUN, "hil: error: {tmp}/rig.toml: mechanism.link1_length_mm: 0 outside the allowed range "
         "(0.0, 10000.0]", setup=_rig(DYN_RIG, "link1_length_mm = 150.0", "link1_length_mm = 0.0")),
    Case("centre-off-its-link", FORCES, "hil: error: {tmp}/rig.toml: mechanism.link1_centre_mm: 200 outside the "
         "allowed range [0.0, 150.0]", setup=_rig(DYN_RIG, "link1_centre_mm = 55.0", "link1_centre_mm = 200.0")),
    Case("force-limit-zero", RUN, "hil: error: {tmp}/rig.toml: mechanism.force_limit_n: 0 outside the allowed range "
         "(0.0, 1000000.0]", setup=_rig(DYN_RIG, "force_limit_n = 50.0", "force_limit_n = 0")),
    Case("force-limit-without-the-model", RUN, f"hil: error: {{tmp}}/rig.toml: mechanism.force_limit_n: given without "
         f"the dynamic model: the dynamics need all of {ALL_KEYS}",
         setup=_rig(PAPER, "platform_joints_mm = [[0.0, 0.0], [60.0, 0.0], [0.0, 60.0]]\n",
                    "platform_joints_mm = [[0.0, 0.0], [60.0, 0.0], [0.0, 60.0]]\nforce_limit_n = 50.0\n")),
    # --- hil dyn forces on the planar kind ----------------------------------------------------------
    Case("no-model-on-the-paper-rig", ["dyn", "forces", "--rig", "planar_3rpr_paper", "--trajectory", "ellipse",
                                       "--duration", "10", "--out", "{tmp}/f.csv"],
         f"hil: error: --rig: the planar_3rpr kind has no dynamics model (kinds with one: 3rps, 3rrs, planar_3rpr "
         f"where the rig file gives {ALL_KEYS})"),
    Case("cone-on-a-planar-rig", SHIPPED + ["--trajectory", "cone"],
         "hil: error: --trajectory cone: the planar_3rpr kind has no platform normal to sweep (give --trajectory ellipse)"),
    Case("z-with-the-ellipse", SHIPPED + ["--trajectory", "ellipse", "--z-mm", "220"],
         "hil: error: --z-mm: only for --trajectory cone (the ellipse fills the rig's [workspace])"),
    Case("masses-override-zero", SHIPPED + ["--trajectory", "ellipse", "--masses", "0.1", "0", "0.02"],
         "hil: error: --masses: m1 = 0 kg must be a positive finite mass"),
    Case("masses-override-nan", SHIPPED + ["--trajectory", "ellipse", "--masses", "0.1", "nan", "0.02"],
         "hil dyn forces: error: argument --masses: must be a finite number of kg in [-1e+06, 1e+06], got 'nan'"),
    Case("trajectory-typo", SHIPPED + ["--trajectory", "elipse"],
         "hil dyn forces: error: argument --trajectory: invalid choice: 'elipse' (choose from 'cone', 'ellipse')"),
    Case("ellipse-without-workspace", FORCES, "hil: error: --trajectory ellipse: {tmp}/rig.toml has no [workspace] "
         "x_mm to fill",
         setup=_rig(DYN_RIG, "[workspace]\nx_mm = [185.0, 240.0]\ny_mm = [145.0, 160.0]\ngamma_deg = [10.0, 46.0]\n", "")),
    # --- hil perf planar-dyn ---------------------------------------------------------------------
    Case("perf-without-the-model", ["perf", "planar-dyn", "--rig", "planar_3rpr_paper"],
         "hil: error: --rig planar_3rpr_paper: its planar_3rpr has no dynamic model with an actuator limit (the rig "
         "file's dynamics keys switch it on)"),
    Case("perf-too-many-samples", ["perf", "planar-dyn", "--n", "3000000"],
         "hil perf planar-dyn: error: argument --n: must be an integer of samples in [1, 2000000], got '3000000'"),
    Case("rig-missing", SHIPPED[:2] + ["--rig", "{tmp}/nope.toml", "--trajectory", "ellipse", "--duration", "10",
                                       "--out", "{tmp}/f.csv"],
         "hil: error: {tmp}/nope.toml: (file): cannot read: No such file or directory"),
]


@parametrize(CASES)
def test_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
