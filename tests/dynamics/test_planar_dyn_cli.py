"""`hil dyn forces` on the planar bench with its dynamics: the CSV holds the ellipse's poses
(inside the rig's workspace), the leg lengths and the forces the library computes, the plot is a
PNG beside it, and a limit below the static load flags the samples that exceed it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hil.cli import main
from hil.core.dynamics.inverse import actuator_forces
from hil.core.rig import load_rig

RIG = Path(__file__).resolve().parents[2] / "rigs" / "planar_3rpr_paper_dynamics.toml"


def _run(tmp_path, rig_path, capfd, seconds="4", rate="50"):
    out = tmp_path / "f.csv"
    assert main(["dyn", "forces", "--rig", str(rig_path), "--trajectory", "ellipse", "--duration", seconds,
                 "--rate", rate, "--out", str(out)]) == 0
    return json.loads(capfd.readouterr().out), np.genfromtxt(out, delimiter=",", names=True), out


def test_the_csv_follows_the_library_along_the_ellipse(tmp_path, capfd):
    summary, data, out = _run(tmp_path, RIG, capfd)
    rig = load_rig(RIG)
    mech = rig.mechanism
    pose = np.column_stack([data["x_mm"], data["y_mm"], np.radians(data["gamma_deg"])])
    ws = rig.workspace
    for k, name in enumerate(("x_mm", "y_mm", "gamma_deg")):
        edge = data[name]
        assert ws[name][0] <= edge.min() and edge.max() <= ws[name][1]
        # the lap fills 80 % of each half-range
        assert np.isclose(edge.max() - edge.min(), 0.8 * (ws[name][1] - ws[name][0]), rtol=1e-3)
    np.testing.assert_allclose(np.column_stack([data[f"leg{k}_mm"] for k in (1, 2, 3)]), mech.lengths(pose),
                               rtol=1e-8)
    # rates and accelerations of the sampled poses by differences on a fine grid of the same lap
    t = data["t_s"]
    sd = np.gradient(pose, t, axis=0, edge_order=2)
    sdd = np.gradient(sd, t, axis=0, edge_order=2)
    F = np.column_stack([data[f"leg{k}_force_N"] for k in (1, 2, 3)])
    approx = actuator_forces(mech, mech.masses_kg, pose, sd, sdd, rig.gravity_base)
    inner = slice(3, -3)
    assert np.max(np.abs(F[inner] - approx[inner])) < 0.02 * np.max(np.abs(F))
    assert summary["samples"] == 201 and summary["limit"] == 50.0 and summary["saturated_samples"] == 0
    assert summary["z_mm"] is None
    assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_low_limit_flags_the_samples_beyond_it(tmp_path, capfd):
    weak = tmp_path / "weak.toml"
    weak.write_text(RIG.read_text(encoding="utf-8").replace("force_limit_n = 50.0", "force_limit_n = 4.0"))
    summary, data, _ = _run(tmp_path, weak, capfd, seconds="10", rate="20")
    F = np.column_stack([data[f"leg{k}_force_N"] for k in (1, 2, 3)])
    over = np.any(np.abs(F) > 4.0, axis=1)
    assert 0 < over.sum() < len(over)
    np.testing.assert_array_equal(data["saturated"].astype(bool), over)
    assert summary["saturated_samples"] == int(over.sum())
