"""`hil kin drive` and hil.core.drive: the direct kinematics along the paper's drive pattern
(section 4.2.1: drive components moving together, one alternating), warm-started per step,
against the tripod's closed-form inverse kinematics, and the CSV and plot it writes."""

from __future__ import annotations

import csv
import json

import numpy as np

from hil.cli import main as hil_main
from hil.core.drive import drive_actuators, home_pose, solve_along
from hil.core.kinematics.interface import DK_OK, rotation_rpy
from hil.core.loops.examples import tripod_geometry, tripod_inverse
from hil.core.rig import resolve_rig


def test_drive_pattern_ramps_together_and_alternates_one():
    t = np.linspace(0.0, 4.0, 401)
    acts = drive_actuators(np.array([10.0, 20.0, 30.0]), np.array([100.0, 50.0, 10.0]), t, 0.1, 1)
    np.testing.assert_allclose(acts[0], [10, 20, 30])
    np.testing.assert_allclose(acts[-1], [10, 20, 30], atol=1e-9)
    np.testing.assert_allclose(acts[200], [20.0, 20.0, 31.0], atol=1e-9)  # half way: the ramps at their top
    np.testing.assert_allclose(acts[:, 1].max(), 25.0, atol=1e-3)  # the alternating one swings ±5 mm
    np.testing.assert_allclose(acts[:, 1].min(), 15.0, atol=1e-3)


def test_tripod_drive_solves_every_step_against_the_closed_form():
    rig = resolve_rig("tripod_gimbal")
    mech = rig.mechanism
    g = tripod_geometry(100.0, 10.0, 50.0, -60.0)
    lim = rig.length_limits_mm()
    t = np.linspace(0.0, 5.0, 251)
    acts = drive_actuators(mech.inverse(home_pose(rig)).actuators, lim[:, 1] - lim[:, 0], t, 0.02, 1)
    result = solve_along(mech, acts, home_pose(rig))
    assert np.all(result.status == DK_OK) and result.iterations[1:].max() <= 3
    rot = rotation_rpy(result.pose[:, 3], result.pose[:, 4], result.pose[:, 5])
    joints = np.einsum("nij,kj->nki", rot, g["platform"]) + result.pose[:, None, :3]
    np.testing.assert_allclose(tripod_inverse(g, joints), acts, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.joints_mm, joints, rtol=0, atol=1e-12)
    assert np.degrees(np.ptp(result.pose[:, 3:], axis=0)).max() > 5.0  # the platform really tilts


def test_kin_drive_writes_the_table_and_its_plot(tmp_path, capsys):
    out = tmp_path / "drive.csv"
    code = hil_main(["kin", "drive", "--rig", "tripod_gimbal", "--duration", "1", "--rate", "50", "--out", str(out)])
    summary = json.loads(capsys.readouterr().out)
    assert code == 0 and summary["samples"] == 51 == summary["converged"] and summary["singular"] == 0
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 51 and {"iterations", "residual_mm", "status", "B3_z_mm", "roll_deg"} <= set(rows[0])
    assert all(r["status"] == "0" and float(r["residual_mm"]) < 1e-9 for r in rows)
    assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
