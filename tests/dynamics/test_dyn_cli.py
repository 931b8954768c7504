"""`hil dyn forces` end to end: the CSV holds the pose, actuator values and forces the library
computes for the paper's cone, the plot is a PNG beside it, and an existing output needs
--force."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hil.cli import main
from hil.core.dynamics.inverse import actuator_forces
from hil.core.dynamics.trajectories import cone
from hil.core.rig import load_rig

ROOT = Path(__file__).resolve().parents[2]


def test_forces_csv_and_plot_follow_the_library_on_the_papers_case_ii(tmp_path, capfd):
    out = tmp_path / "forces.csv"
    code = main(["dyn", "forces", "--rig", "rps3_bench", "--trajectory", "cone", "--duration", "1.2",
                 "--masses", "0.1", "0.3", "0.5", "--rate", "100", "--out", str(out)])
    assert code == 0
    summary = json.loads(capfd.readouterr().out)
    data = np.genfromtxt(out, delimiter=",", names=True)
    rig = load_rig(ROOT / "rigs" / "rps3_bench.toml")
    t, s, sd, sdd = cone(rig.mechanism, 1.2, 100.0, 220.0)
    F = actuator_forces(rig.mechanism, (0.1, 0.3, 0.5), s, sd, sdd, rig.gravity_base)
    np.testing.assert_allclose(data["t_s"], t, atol=1e-12)
    np.testing.assert_allclose(np.column_stack([data[f"leg{k}_force_N"] for k in (1, 2, 3)]), F, rtol=1e-8)
    # the normal's tilt is 30° all along: cos(tilt) = cos roll cos pitch
    tilt = np.degrees(np.arccos(np.cos(np.radians(data["roll_deg"])) * np.cos(np.radians(data["pitch_deg"]))))
    np.testing.assert_allclose(tilt, 30.0, atol=1e-6)
    assert summary["samples"] == 121 and summary["saturated_samples"] == 0 and summary["limit"] == 75.0
    assert (tmp_path / "forces.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # again: refused without --force, replaced with it
    assert main(["dyn", "forces", "--rig", "rps3_bench", "--trajectory", "cone", "--duration", "1.2",
                 "--out", str(out)]) == 2
    assert main(["dyn", "forces", "--rig", "rps3_bench", "--trajectory", "cone", "--duration", "1.2",
                 "--out", str(out), "--force"]) == 0


def test_forces_beyond_the_actuators_limit_are_flagged_per_sample(tmp_path, capfd):
    text = (ROOT / "rigs" / "rps3_bench.toml").read_text(encoding="utf-8").replace("force_limit_n = 75.0",
                                                                                    "force_limit_n = 4.0")
    (tmp_path / "rig.toml").write_text(text, encoding="utf-8")
    out = tmp_path / "f.csv"
    assert main(["dyn", "forces", "--rig", str(tmp_path / "rig.toml"), "--trajectory", "cone", "--duration", "12",
                 "--rate", "20", "--out", str(out)]) == 0
    summary = json.loads(capfd.readouterr().out)
    data = np.genfromtxt(out, delimiter=",", names=True)
    F = np.column_stack([data[f"leg{k}_force_N"] for k in (1, 2, 3)])
    over = np.any(np.abs(F) > 4.0, axis=1)
    assert 0 < over.sum() < len(over)
    np.testing.assert_array_equal(data["saturated"].astype(bool), over)
    assert summary["saturated_samples"] == int(over.sum())
