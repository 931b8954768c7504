"""Unconverged NR samples in replay (issue 15, item 8): NaN in the outputs, counted in
metrics.json's invalid_samples by status, excluded from the NR statistics, the same in a
one-pass replay, a replay in blocks, the live session's /estimate/live and the live check."""

import dataclasses

import numpy as np
import pytest

from hil.core.estimation.chain import STATUS_NR_NOT_CONVERGED
from hil.core.estimation.config import EstimatorConfig
from hil.core.evaluation.stats import WHISKER_HIGH_PCT, WHISKER_LOW_PCT
from hil.core.rig import resolve_rig
from hil.host.live_check import compare_live
from hil.host.mcap_json import read_topics
from hil.host.recorded import read_recording
from hil.host.recorded_samples import decode_samples
from hil.host.replay import replay_session
from hil.host.replay_blocks import WARMUP_SAMPLES
from hil.host.replay_estimators import run_estimators
from hil.host.replay_stream import StreamSettings

AXES = ("x_mm", "y_mm", "gamma_deg")


@pytest.fixture(scope="module")
def one_iteration(tmp_path_factory):
    """A configuration whose NR (1 iteration, 1e-6 mm) leaves many samples unconverged."""
    path = tmp_path_factory.mktemp("nr_invalid") / "nr1.toml"
    config = EstimatorConfig.for_rig(resolve_rig("planar_3rpr_paper")).with_(nr_iterations=1)
    path.write_text(config.to_toml())
    return path, config


@pytest.fixture(scope="module")
def replayed(emulated_session, one_iteration):
    return replay_session(emulated_session, config_path=one_iteration[0], truth="simulation")


def test_unconverged_samples_are_nan_counted_and_left_out_of_the_statistics(replayed):
    est = replayed.estimates.by_filter[replayed.config.filter]
    unconverged = ~est.nr_converged
    assert 20 < unconverged.sum() < unconverged.size
    pose = replayed.session.poses["nr"]
    np.testing.assert_array_equal(~np.isfinite(pose).all(axis=1), unconverged)
    metrics = replayed.session.metrics
    assert metrics["invalid_samples"]["pose"]["nr"] == {"excluded": int(unconverged.sum()),
                                                         "nr_not_converged": int(unconverged.sum()),
                                                         "length_out_of_range": 0}
    truth = replayed.session.truth_pose
    use = est.nr_converged & np.isfinite(truth).all(axis=1)
    for k, axis in enumerate(AXES):
        err = pose[use, k] - truth[use, k]
        if axis == "gamma_deg":
            err = (err + 180.0) % 360.0 - 180.0
        stats = metrics["pose"]["nr"][axis]
        assert stats["n"] == int(use.sum())
        lo, med, hi = np.percentile(err, [WHISKER_LOW_PCT, 50.0, WHISKER_HIGH_PCT])
        assert stats["p0_35"] == pytest.approx(lo, abs=1e-12) and stats["p99_65"] == pytest.approx(hi, abs=1e-12)
        assert stats["median"] == pytest.approx(med, abs=1e-12)
        assert stats["rmse"] == pytest.approx(float(np.sqrt(np.mean(err * err))), rel=1e-12)
    assert any("NaN and excluded from statistics" in n and f"nr_not_converged {int(unconverged.sum())}" in n
               for n in replayed.session.notes)
    # the report side's nr_status says the same
    assert metrics["nr_status"]["not_converged"]["samples"] == int(unconverged.sum())


def test_a_replay_in_blocks_counts_and_excludes_the_same_samples(emulated_session, one_iteration, replayed):
    settings = StreamSettings(block_bytes=4096, warmup=WARMUP_SAMPLES)
    blocks = replay_session(emulated_session, config_path=one_iteration[0], stream=True, stream_settings=settings)
    m, b = replayed.session.metrics, blocks.session.metrics
    assert b["invalid_samples"] == m["invalid_samples"]
    for axis in AXES:
        for key, value in m["pose"]["nr"][axis].items():
            assert b["pose"]["nr"][axis][key] == pytest.approx(value, abs=1e-9), (axis, key)


def test_live_nr_estimates_are_null_where_replay_flags_them(emulated_session):
    """The session recorded its live estimates with the streaming form: an unconverged live NR
    sample has no pose and the flag, as replay's batch form computes."""
    result = replay_session(emulated_session, truth="simulation")
    est = result.estimates.by_filter[result.config.filter]
    _, messages = read_topics(emulated_session, ["/estimate/live"])
    live = {m.data["t_us"]: m.data for m in messages if m.data["method"] == "nr"}
    for i, t in enumerate(result.samples.t_us.tolist()):
        msg = live[t]
        assert msg["status"] == int(est.nr_status[i])
        assert (msg["x_mm"] is None) == (not est.nr_converged[i]) == bool(msg["status"] & STATUS_NR_NOT_CONVERGED)
    assert result.live_check["max_abs_diff"] < 1e-9 and result.live_check["validity_differs"] == 0


def test_the_live_check_accepts_a_flagged_iterate_of_an_older_recording(emulated_session, one_iteration):
    """Recordings made before this change kept an unconverged NR iterate in /estimate/live (with
    the flag): replay's NaN agrees with it; the same iterate without the flag does not."""
    rig = resolve_rig("planar_3rpr_paper")
    config = one_iteration[1]
    recorded = read_recording(emulated_session, with_frames=False)
    samples = decode_samples(recorded.rx_bytes, str(emulated_session), rig)
    run = run_estimators(rig, config, samples)
    est = run.by_filter[config.filter]
    assert (~est.nr_converged).sum() > 20

    def live(flag: bool):
        out = []
        for i, t in enumerate(samples.t_us.tolist()):
            x, y, g = est.nr_x_mm[i], est.nr_y_mm[i], est.nr_gamma_deg[i]
            if est.nr_converged[i]:
                out.append({"t_us": t, "method": "nr", "x_mm": x, "y_mm": y, "gamma_deg": g, "status": 0})
            else:  # an iterate near the track, as the old live estimator kept it
                out.append({"t_us": t, "method": "nr", "x_mm": 230.0, "y_mm": 150.0, "gamma_deg": 20.0,
                            "status": STATUS_NR_NOT_CONVERGED if flag else 0})
        return dataclasses.replace(recorded, live_estimates=out)

    flagged = compare_live(live(True), config, run, config, rig, samples)
    assert flagged["compared"] == samples.t_us.size and flagged["max_abs_diff"] == 0.0
    assert flagged["validity_differs"] == 0
    unflagged = compare_live(live(False), config, run, config, rig, samples)
    assert unflagged["validity_differs"] == int((~est.nr_converged).sum())
