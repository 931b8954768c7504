"""Replay, report and tuning on a real emulated session (emulator, pty, session runner, MCAP)."""

import json

import numpy as np
import pytest

from hil.cli import main as hil_main
from hil.host.replay import replay_session
from hil.host.replay_outputs import write_replay_outputs


@pytest.fixture(scope="module")
def replayed(emulated_session):
    return replay_session(emulated_session)


def test_replay_reproduces_the_live_estimates_sample_for_sample(replayed):
    live = replayed.live_check
    n = replayed.samples.t_us.size
    assert live is not None and live["unmatched"] == 0
    # every sample carried LLS {1,3}, LLS {1,2,3} and NR estimates live
    assert live["methods"] == {"lls2": n, "lls3": n, "nr": n}
    assert live["max_abs_diff"] < 1e-9


def test_replay_says_which_ground_truth_and_configuration_it_used(replayed):
    src = replayed.session.metrics["source"]
    assert src["ground_truth"] == "simulation"
    assert src["configuration"]["origin"] == "the recorded live configuration"
    assert "[kalman]" in src["configuration"]["toml"]


def test_emulated_session_shows_the_papers_qualitative_results(replayed):
    m = replayed.session.metrics
    for imu in ("leg1", "leg2", "leg3", "platform"):
        accel = m["orientation"]["accel"][imu]["variance"]
        for filt in ("complementary", "kalman"):
            # Section 3.2: filtering reduces the variances by 93-97 %
            assert m["orientation"][filt][imu]["variance"] < 0.25 * accel, (imu, filt)
    for filt in ("complementary", "kalman"):
        for axis in ("x_mm", "y_mm"):
            # Fig. 10: fusing all three legs beats legs {1, 3} in position
            assert m["pose"][f"lls3_{filt}"][axis]["rmse"] < m["pose"][f"lls2_{filt}"][axis]["rmse"], (filt, axis)
        # filtered orientations beat raw accelerometer angles in the LLS pose (Section 3.3)
        assert m["pose"][f"lls2_{filt}"]["x_mm"]["rmse"] < 0.5 * m["pose"]["lls2_accel"]["x_mm"]["rmse"]
    assert m["sampling"]["rate_hz"] == pytest.approx(57.85, rel=0.01)
    assert m["sampling"]["lost"] == 0 and m["sampling"]["crc_errors"] == 0


def test_replay_outputs_csv_mcap_and_metrics(replayed, tmp_path):
    paths = write_replay_outputs(replayed, tmp_path)
    n = replayed.samples.t_us.size
    rows = paths["estimates_csv"].read_text().splitlines()
    assert len(rows) == n + 1
    metrics = json.loads(paths["metrics"].read_text())
    # an unconverged NR sample is NaN, counted and left out (issue 15, item 8)
    unconverged = int(np.sum(~replayed.estimates.by_filter[replayed.config.filter].nr_converged))
    assert metrics["invalid_samples"]["pose"]["nr"]["excluded"] == unconverged
    assert metrics["pose"]["nr"]["x_mm"]["n"] == n - unconverged
    from mcap.reader import make_reader

    with open(paths["overlay_mcap"], "rb") as f:
        summary = make_reader(f).get_summary()
    topics = {c.topic for c in summary.channels.values()}
    assert "/replay/pose/lls3_kalman" in topics and "/replay/orientation/accel" in topics
    counts = summary.statistics.channel_message_counts
    assert all(v == n for v in counts.values())


def test_hil_report_and_tune_on_the_recording(emulated_session, tmp_path, capsys):
    est = tmp_path / "tuned.toml"
    assert hil_main(["tune", str(emulated_session), "--out", str(est)]) == 0
    assert hil_main(["report", str(emulated_session), "--config", str(est), "--out", str(tmp_path / "rep")]) == 0
    out = capsys.readouterr().out
    assert f"report: {tmp_path / 'rep' / 'report.html'}" in out
    tuned = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    assert tuned["source"]["configuration"]["origin"] == str(est)
    default = replay_session(emulated_session).session.metrics
    # the tuned filters fit this ground truth at least as well as the paper's values
    for imu in ("leg1", "leg2", "leg3", "platform"):
        for filt in ("complementary", "kalman"):
            assert tuned["orientation"][filt][imu]["rmse"] <= default["orientation"][filt][imu]["rmse"] * 1.01


def test_missing_recording_is_a_clear_error(tmp_path, capsys):
    assert hil_main(["replay", str(tmp_path / "nope.mcap"), "--out", str(tmp_path)]) == 2
    assert "nope.mcap: no such recording" in capsys.readouterr().err


def test_live_estimates_are_checked_with_the_live_configuration_whatever_replay_uses(emulated_session, tmp_path):
    from hil.core.estimation.config import EstimatorConfig

    other = tmp_path / "other.toml"
    EstimatorConfig(filter="complementary", tau=(0.8, 0.8, 0.8, 0.8)).save(other)
    result = replay_session(emulated_session, config_path=other)
    assert result.session.metrics["source"]["configuration"]["origin"] == str(other)
    assert result.live_check["filter"] == "kalman"  # the session's live filter
    assert result.live_check["unmatched"] == 0 and result.live_check["max_abs_diff"] < 1e-9
