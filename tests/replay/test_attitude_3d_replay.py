"""`hil replay` of an emulated 6-UPS session compares the orientation-based pose with the
platform's 3-D attitude filter (Mahony) beside the per-angle filters (issue 11, item 3): its
legs keep the configured filter's angles, its platform angles are Mahony's own run of the chain,
and its poses are evaluated against the simulation truth like every other method."""

from __future__ import annotations

import json

from hil.cli import main as hil_main


def test_replay_evaluates_the_3d_attitude_filter_on_the_6ups(tmp_path, capfd):
    session = tmp_path / "s6.mcap"
    assert hil_main(["run", "--emulate", "--rig", "stewart_6ups_bench", "--trajectory", "random", "--duration", "1",
                     "--rate", "100", "--out", str(session)]) == 0
    assert hil_main(["replay", str(session), "--out", str(tmp_path / "rep")]) == 0
    assert hil_main(["report", str(session), "--out", str(tmp_path / "report")]) == 0
    capfd.readouterr()
    metrics = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    assert set(metrics["orientation"]) == {"accel", "complementary", "kalman", "mahony"}
    for legs in ("lls_135", "lls_123456"):
        assert {f"{legs}_{f}" for f in ("accel", "complementary", "kalman", "mahony")} <= set(metrics["pose"])
    orient = metrics["orientation"]
    # the legs' columns are the configured filter's; the platform's come from the 3-D filter
    for leg in range(1, 7):
        for a in ("u1", "u2"):
            assert orient["mahony"][f"leg{leg}.{a}"] == orient["kalman"][f"leg{leg}.{a}"]
    assert orient["mahony"]["platform.roll"] != orient["kalman"]["platform.roll"]
    # a degree-level platform error, as the per-angle filters' (a wrong axis or sign convention
    # would be tens of degrees off)
    for a in ("roll", "pitch"):
        assert orient["mahony"][f"platform.{a}"]["rmse"] < 10.0
        assert metrics["pose"]["lls_123456_mahony"][f"{a}_deg"]["n"] > 0
    report = "\n".join(p.read_text() for p in (tmp_path / "report").glob("*.md"))
    assert "| lls_123456_mahony | roll_deg |" in report
