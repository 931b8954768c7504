"""`hil kin ik` / `hil kin fk` JSON output and their refusals of bad input."""

import json

import numpy as np
import pytest

from hil.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, (json.loads(out.out) if out.out.strip() else None), out.err


def test_ik_then_fk_all_and_nr_round_trip(capsys):
    code, ik, _ = run(capsys, "kin", "ik", "--rig", "planar_3rpr_paper", "--pose", "210", "152", "25")
    assert code == 0 and len(ik["lengths_mm"]) == 3 and len(ik["leg_angles_deg"]) == 3
    L = [f"{v:.9f}" for v in ik["lengths_mm"]]
    code, fk, _ = run(capsys, "kin", "fk", "--rig", "planar_3rpr_paper", "--lengths", *L, "--method", "all")
    assert code == 0
    d = [np.hypot(s["x_mm"] - 210, s["y_mm"] - 152) + abs(s["gamma_deg"] - 25) for s in fk["solutions"]]
    assert min(d) < 1e-5 and all(s["residual_mm"] < 1e-6 for s in fk["solutions"])
    code, nr, _ = run(capsys, "kin", "fk", "--rig", "planar_3rpr_paper", "--lengths", *L, "--method", "nr",
                      "--guess", "211", "151", "26", "--iterations", "5")
    assert code == 0 and nr["converged"] is True and 1 <= nr["iterations"] <= 5 and len(nr["solutions"]) == 1
    s = nr["solutions"][0]
    assert abs(s["x_mm"] - 210) < 1e-5 and abs(s["gamma_deg"] - 25) < 1e-5


def test_fk_nr_not_converged_is_reported_with_exit_code_1(capsys):
    code, nr, _ = run(capsys, "kin", "fk", "--rig", "planar_3rpr_paper", "--lengths", "206.155", "200.377", "196.244",
                      "--method", "nr", "--guess", "230", "150", "45", "--iterations", "1")
    assert code == 1 and nr["converged"] is False and nr["iterations"] == 1 and "not converged" in nr["note"]


@pytest.mark.parametrize(
    "argv,message",
    [
        (["fk", "--lengths", "100", "200", "200"], "outside its actuator range"),
        (["fk", "--lengths", "nan", "200", "200"], "not a finite number"),
        (["fk", "--lengths", "10", "10", "10", "--ignore-limits"], "no real assembly mode"),
        (["fk", "--lengths", "200", "200", "200", "--method", "nr"], "needs --guess"),
        (["ik", "--pose", "0", "0", "0"], "outside the actuator range"),
        (["ik", "--pose", "200", "inf", "0"], "not a finite number"),
    ],
)
def test_bad_input_is_a_one_line_error(capsys, argv, message):
    code, out, err = run(capsys, "kin", argv[0], "--rig", "planar_3rpr_paper", *argv[1:])
    assert code == 2 and out is None and message in err and err.count("\n") == 1


def test_bad_rig_file_is_reported_with_key(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[rig]\nname = 'x'\n")
    code, _, err = run(capsys, "kin", "ik", "--rig", str(bad), "--pose", "200", "150", "30")
    assert code == 2 and "bad.toml: rig.id: missing" in err
