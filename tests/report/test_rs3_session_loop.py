"""The whole loop for the 3-RPS and 3-RRS: `hil run --emulate`, `hil replay` and `hil report`
with simulation truth; the estimators track the truth, the forces needed and got agree with the
inverse dynamics of the recorded truth, and a rig whose actuators are too weak saturates and is
flagged."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from hil.cli import main
from hil.core.dynamics.inverse import track_forces
from hil.core.rig import load_rig

RIGS = Path(__file__).resolve().parents[2] / "rigs"


def _loop(tmp_path, rig_arg, seconds=2.0, trajectory="random"):
    rec = tmp_path / "a.mcap"
    assert main(["run", "--emulate", "--rig", str(rig_arg), "--duration", str(seconds), "--trajectory", trajectory,
                 "--out", str(rec), "--no-progress"]) == 0
    assert main(["replay", str(rec), "--out", str(tmp_path / "r")]) == 0
    assert main(["report", str(rec), "--out", str(tmp_path / "rep")]) == 0
    return json.loads((tmp_path / "r" / "metrics.json").read_text()), tmp_path


@pytest.mark.parametrize("rig_name", ["rps3_bench", "rrs3_bench"])
def test_run_replay_and_report_with_simulation_truth(rig_name, tmp_path, capfd):
    metrics, out = _loop(tmp_path, RIGS / f"{rig_name}.toml")
    capfd.readouterr()
    assert metrics["source"]["ground_truth"] == "simulation"
    # the live streaming chain (hinged legs, the kind's one-sample forms) equals replay's batch
    assert metrics["source"]["live_check"]["compared"] > 0
    assert metrics["source"]["live_check"]["max_abs_diff"] < 1e-9
    # the emulator's 0.5 mm joint errors against the nominal geometry: NR on the pots within a few mm
    nr = metrics["pose"]["nr"]
    assert nr["z_mm"]["rmse"] < 3.0 and nr["roll_deg"]["rmse"] < 4.0 and nr["pitch_deg"]["rmse"] < 4.0
    # the hinged legs' angles from gravity (Kalman-filtered) follow the truth
    legs = [k for k in metrics["orientation"]["kalman"] if not k.startswith("platform")]
    rmse = [metrics["orientation"]["kalman"][k]["rmse"] for k in legs]
    # (a wrong hinge frame or sign would be tens of degrees off; the 3-RRS's fast servos shake the
    # cranks' accelerometers most)
    assert all(r < 5.0 for r in rmse if r is not None) and any(r is not None for r in rmse), rmse
    dyn = metrics["dynamics"]
    assert dyn["saturated_samples"] == 0
    needed = np.array([v["peak_abs"] for v in dyn["needed"].values()])
    got = np.array([v["peak_abs"] for v in dyn["got"].values()])
    # the true motion holds the platform as the commanded one does (gravity dominates on the
    # 3-RPS; the 3-RRS's fast servos add their own start-stop accelerations between setpoints)
    assert np.all(got > 0.5 * needed)
    assert np.all(needed < dyn["limit"]) and np.all(got < dyn["limit"])
    report = (out / "rep" / "report.md").read_text()
    assert "figures/actuator_forces.png" in report and "no saturation" in report
    assert (out / "rep" / "figures" / "actuator_forces.png").stat().st_size > 1000


def test_the_forces_got_are_the_inverse_dynamics_of_the_recorded_truth(tmp_path, capfd):
    """An independent check of replay's `got`: the paper's model along the truth read back from
    estimates.csv (its truth columns), differentiated here."""
    metrics, out = _loop(tmp_path, RIGS / "rps3_bench.toml", seconds=2.0)
    capfd.readouterr()
    rig = load_rig(RIGS / "rps3_bench.toml")
    rows = list(csv.DictReader((out / "r" / "estimates.csv").open()))
    names = ["x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg"]
    truth_keys = [next(k for k in rows[0] if k.startswith("truth") and k.endswith(n)) for n in names]
    t = np.array([float(r["t_s"]) for r in rows])
    pose = np.array([[float(r[k]) for k in truth_keys] for r in rows])
    pose[:, 3:] = np.radians(pose[:, 3:])
    forces = track_forces(rig.mechanism, rig.mechanism.masses_kg, t, pose, rig.gravity_base)
    peak = np.nanmax(np.abs(forces), axis=0)
    got = np.array([v["peak_abs"] for v in metrics["dynamics"]["got"].values()])
    np.testing.assert_allclose(got, peak, rtol=2e-2)


def test_actuators_too_weak_for_the_platform_saturate_and_the_report_flags_it(tmp_path, capfd):
    text = (RIGS / "rps3_bench.toml").read_text().replace("force_limit_n = 75.0", "force_limit_n = 1.0")
    rig_path = tmp_path / "weak.toml"
    rig_path.write_text(text)
    metrics, out = _loop(tmp_path, rig_path, seconds=2.0)
    capfd.readouterr()
    dyn = metrics["dynamics"]
    assert dyn["limit"] == 1.0 and dyn["saturated_samples"] > 0.9 * dyn["samples"]
    # the plant cannot hold the platform's weight (about 3.7 N per leg): it sinks to the legs'
    # lower stops, far below the workspace the trajectory keeps to (z ≥ 210 mm)
    rows = list(csv.DictReader((out / "r" / "estimates.csv").open()))
    assert float(rows[-1]["truth_z_mm"]) < 190.0
    report = (out / "rep" / "report.md").read_text()
    assert "SATURATED" in report
