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


@pytest.mark.parametrize("rig,values", [("planar_3rpr_paper", ["--lengths", "10", "10", "10"]),
                                         ("rps3_bench", ["--lengths", "1", "1", "300"]),
                                         ("rrs3_bench", ["--angles", "31", "31", "150"])])
def test_fk_all_of_values_no_pose_assembles_is_the_empty_list_with_exit_code_1(capsys, rig, values):
    # an answer, not a bad input: every kind prints the empty solution list, says why, exits 1
    code, fk, err = run(capsys, "kin", "fk", "--rig", rig, *values, "--ignore-limits", "--method", "all")
    assert code == 1 and fk["solutions"] == [] and "the legs cannot close" in fk["note"]
    assert err.count("\n") == 1 and "no real assembly mode" in err and "error" not in err


@pytest.mark.parametrize(
    "argv,message",
    [
        (["fk", "--lengths", "100", "200", "200"], "outside its actuator range"),
        (["fk", "--lengths", "200", "200", "200", "--method", "nr"], "needs --guess"),
        (["fk", "--lengths", "10", "10", "10", "--ignore-limits", "--method", "nr", "--guess", "200", "150", "30"],
         "no real assembly mode"),
        (["ik", "--pose", "0", "0", "0"], "outside the actuator range"),
    ],
)
def test_bad_input_is_a_one_line_error(capsys, argv, message):
    code, out, err = run(capsys, "kin", argv[0], "--rig", "planar_3rpr_paper", *argv[1:])
    assert code == 2 and out is None and message in err and err.count("\n") == 1


@pytest.mark.parametrize("argv", [["fk", "--lengths", "nan", "200", "200"], ["ik", "--pose", "200", "inf", "0"]])
def test_non_finite_numbers_are_refused_by_the_argument_parser(capsys, argv):
    # argparse's own error: the usage, then one line naming the option, exit 2
    with pytest.raises(SystemExit) as info:
        main(["kin", argv[0], "--rig", "planar_3rpr_paper", *argv[1:]])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "Traceback" not in err
    assert err.splitlines()[-1].startswith(f"hil kin {argv[0]}: error: argument {argv[1]}: must be a finite number")


def test_bad_rig_file_is_reported_with_key(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[rig]\nname = 'x'\n")
    code, _, err = run(capsys, "kin", "ik", "--rig", str(bad), "--pose", "200", "150", "30")
    assert code == 2 and "bad.toml: rig.id: missing" in err


def test_kin_config_prints_a_loadable_default_and_checks_files(capsys, tmp_path):
    from hil.core.estimation.config import EstimatorConfig

    assert main(["kin", "config"]) == 0
    text = capsys.readouterr().out
    assert EstimatorConfig.from_toml(text) == EstimatorConfig()
    good = tmp_path / "est.toml"
    good.write_text(text.replace('filter = "kalman"', 'filter = "complementary"'))
    assert main(["kin", "config", "--check", str(good)]) == 0
    assert "filter complementary" in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text("[kalman]\nr = [1.0]\n")
    assert main(["kin", "config", "--check", str(bad)]) == 2
    assert "bad.toml: kalman.r" in capsys.readouterr().err


def test_pipeline_refuses_a_rig_without_an_imu_on_every_body():
    from pathlib import Path

    from hil.core.estimation.config import EstimatorConfig
    from hil.core.estimation.pipeline import StreamingEstimator
    from hil.core.rig import RigFileError, loads_rig

    text = (Path(__file__).resolve().parents[2] / "rigs" / "planar_3rpr_paper.toml").read_text()
    cut = text.rindex("[[imus]]")  # the platform IMU is the last one
    rig = loads_rig(text[:cut] + text[text.index("# 60 fps"):], "three_imus.toml")
    with pytest.raises(RigFileError, match="three_imus.toml: imus: .*platform"):
        StreamingEstimator(rig, EstimatorConfig())
