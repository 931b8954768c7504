"""`hil replay` of an emulated 6-UPS session writes the assembly-modes section (issue 11, item
3): the modes along the trajectory hold the simulation truth, NR warm-started in a wrong mode
stays there, the orientation-based pose never does."""

from __future__ import annotations

import json

import pytest

import hil.core.kinematics.stewart_6ups_modes as modes
from hil.cli import main as hil_main
from hil.core.kinematics.stewart_6ups import Stewart6UPS


@pytest.fixture(autouse=True)
def forward_all_hook(monkeypatch):
    # Until the 6-UPS kind delegates `forward_all` to stewart_6ups_modes (a two-line hook in
    # stewart_6ups.py, owned by another change), the test gives it that delegation.
    if "forward_all" not in Stewart6UPS.capabilities:
        monkeypatch.setattr(Stewart6UPS, "capabilities", Stewart6UPS.capabilities | {"forward_all"})
        monkeypatch.setattr(Stewart6UPS, "forward_all", lambda self, lengths: modes.forward_all(self, lengths))


def test_replay_reports_modes_and_wrong_mode_starts(tmp_path, capfd):
    session = tmp_path / "s6.mcap"
    assert hil_main(["run", "--emulate", "--rig", "stewart_6ups_bench", "--trajectory", "random", "--duration", "1",
                     "--rate", "100", "--out", str(session)]) == 0
    assert hil_main(["replay", str(session), "--out", str(tmp_path / "rep")]) == 0
    assert hil_main(["report", str(session), "--out", str(tmp_path / "report")]) == 0
    capfd.readouterr()
    section = json.loads((tmp_path / "rep" / "metrics.json").read_text())["assembly_modes"]
    assert len(section["instants"]) == 5 and all(section["truth_among_modes"])
    assert all(n >= 2 and n % 2 == 0 for n in section["real_modes"])  # the planar plates' mirror pairs
    nr, orient = section["wrong_mode_starts"]["nr"], section["wrong_mode_starts"]["orientation"]
    assert nr["starts"] == orient["starts"] > 0
    assert nr["stays_fraction"] >= 0.5 and orient["stays"] == 0 and orient["recovers"] == orient["starts"]
    report = "\n".join(p.read_text() for p in (tmp_path / "report").glob("*.md"))
    assert (f"NR (3 iterations per sample) stayed there in {nr['stays']} of {nr['starts']} starts after 20 samples, "
            f"the orientation-based pose in 0 of {orient['starts']}") in report
