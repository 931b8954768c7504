"""The planar 3-RPR's rig-switched dynamics through the whole loop: `hil run --emulate`, `hil
replay` and `hil report` on rigs/planar_3rpr_paper_dynamics.toml give the forces section (the
L16s' 50 N hold the vertical bench with room to spare), and the same bench with a 2 N limit,
below the platform's static load on leg 3 (3.6 N at the workspace centre), saturates and the
report says so."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from hil.cli import main
from hil.core.dynamics.inverse import actuator_forces
from hil.core.rig import load_rig
from tests.report.test_browser import CHROMIUM, _chromium

RIGS = Path(__file__).resolve().parents[2] / "rigs"
RIG = RIGS / "planar_3rpr_paper_dynamics.toml"


def _loop(tmp_path, rig_path, seconds=2.0):
    rec = tmp_path / "a.mcap"
    assert main(["run", "--emulate", "--rig", str(rig_path), "--duration", str(seconds), "--out", str(rec),
                 "--no-progress"]) == 0
    assert main(["replay", str(rec), "--out", str(tmp_path / "r")]) == 0
    assert main(["report", str(rec), "--out", str(tmp_path / "rep")]) == 0
    return json.loads((tmp_path / "r" / "metrics.json").read_text()), (tmp_path / "rep" / "report.md").read_text()


def test_the_shipped_bench_holds_its_platform_and_the_report_shows_the_forces(tmp_path, capfd):
    metrics, report = _loop(tmp_path, RIG)
    capfd.readouterr()
    dyn = metrics["dynamics"]
    assert dyn["limit"] == 50.0 and dyn["saturated_samples"] == 0
    # the static load at the start pose is a floor for what the motion needs (gravity dominates)
    rig = load_rig(RIG)
    z = np.zeros(3)
    centre = np.array([212.5, 152.5, np.radians(28.0)])
    static = np.abs(actuator_forces(rig.mechanism, rig.mechanism.masses_kg, centre, z, z, rig.gravity_base))
    needed = np.array([v["peak_abs"] for v in dyn["needed"].values()])
    assert np.all(needed > 0.5 * static) and np.all(needed < dyn["limit"])
    assert "figures/actuator_forces.png" in report and "no saturation" in report
    # the report with its forces figure opens in headless Chromium and every figure decodes
    if not shutil.which(CHROMIUM):
        pytest.fail(f"headless chromium not found at {CHROMIUM} (Debian package 'chromium')")
    dom = _chromium(tmp_path, "--dump-dom", (tmp_path / "rep" / "report.html").as_uri()).stdout
    body = re.search(r"<body[^>]*>", dom).group(0)
    total = int(re.search(r'data-images-total="(\d+)"', body).group(1))
    loaded = int(re.search(r'data-images-loaded="(\d+)"', body).group(1))
    assert 'data-figure="actuator_forces"' in dom and total == report.count("](figures/") and loaded == total


def test_a_weak_actuator_saturates_and_the_report_says_so(tmp_path, capfd):
    weak = tmp_path / "weak.toml"
    weak.write_text(RIG.read_text(encoding="utf-8").replace("force_limit_n = 50.0", "force_limit_n = 2.0"))
    metrics, report = _loop(tmp_path, weak)
    capfd.readouterr()
    dyn = metrics["dynamics"]
    assert dyn["limit"] == 2.0 and dyn["saturated_samples"] > 0
    got = [v["peak_abs"] for v in dyn["got"].values() if v["peak_abs"] is not None]
    assert max(got) <= 2.0 * (1 + 1e-6)
    assert "SATURATED" in report
