"""NR's residual and status in replay's outputs (issue 15, item 8): the estimates CSV's
nr_residual_mm column is the estimator's residual, the live session's /estimate/live NR values
carry the residual replay computes (a recording without it replays as before), and a recording
forced into small blocks gives the one-pass nr_status column and metrics.json section, here with
a configuration whose NR leaves many samples unconverged."""

import csv
import dataclasses

import numpy as np
import pytest

from hil.core.estimation.config import EstimatorConfig
from hil.core.evaluation.nr_track import NR_NOT_CONVERGED
from hil.core.rig import resolve_rig
from hil.host.live_check import compare_live
from hil.host.mcap_json import read_topics
from hil.host.recorded import read_recording
from hil.host.recorded_samples import decode_samples
from hil.host.replay import replay_session
from hil.host.replay_blocks import WARMUP_SAMPLES
from hil.host.replay_estimators import run_estimators
from hil.host.replay_outputs import write_replay_outputs
from hil.host.replay_stream import StreamSettings


def _csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) if r[k] != "" else np.nan for r in rows]) for k in ("nr_status", "nr_residual_mm")}


@pytest.fixture(scope="module")
def one_iteration(tmp_path_factory):
    path = tmp_path_factory.mktemp("nr_res") / "nr1.toml"
    path.write_text(EstimatorConfig.for_rig(resolve_rig("planar_3rpr_paper")).with_(nr_iterations=1).to_toml())
    return path


def test_the_csv_column_and_the_live_values_are_the_estimators_residual(emulated_session, tmp_path):
    result = replay_session(emulated_session, truth="simulation")
    write_replay_outputs(result, tmp_path)
    est = result.estimates.by_filter[result.config.filter]
    cols = _csv(tmp_path / "estimates.csv")
    np.testing.assert_array_equal(cols["nr_residual_mm"], est.nr_residual_mm)
    assert np.all(est.nr_residual_mm[est.nr_converged] < result.config.nr_tol_mm)
    _, messages = read_topics(emulated_session, ["/estimate/live"])
    live = {m.data["t_us"]: m.data["residual_mm"] for m in messages if m.data["method"] == "nr"}
    assert all("residual_mm" not in m.data for m in messages if m.data["method"] != "nr")
    got = np.array([np.nan if live[t] is None else live[t] for t in result.samples.t_us.tolist()])
    np.testing.assert_allclose(got, est.nr_residual_mm, rtol=0, atol=1e-12, equal_nan=True)
    # the live check says the same
    check = result.live_check["nr_residual"]
    assert check["compared"] == result.samples.t_us.size and check["validity_differs"] == 0
    assert check["max_abs_diff_mm"] <= 1e-12


def test_a_recording_without_live_residuals_is_checked_as_before(emulated_session):
    rig = resolve_rig("planar_3rpr_paper")
    recorded = read_recording(emulated_session, with_frames=False)
    samples = decode_samples(recorded.rx_bytes, str(emulated_session), rig)
    config = EstimatorConfig.for_rig(rig)
    run = run_estimators(rig, config, samples)
    old = [{k: v for k, v in m.items() if k != "residual_mm"} for m in recorded.live_estimates]
    assert any("residual_mm" in m for m in recorded.live_estimates)
    now = compare_live(recorded, config, run, config, rig, samples)
    before = compare_live(dataclasses.replace(recorded, live_estimates=old), config, run, config, rig, samples)
    assert before.pop("nr_residual") == {"compared": 0, "max_abs_diff_mm": 0.0, "validity_differs": 0}
    assert now.pop("nr_residual")["compared"] == samples.t_us.size
    assert before == now and now["compared"] >= samples.t_us.size  # every method of every sample


def test_blocks_give_the_one_pass_nr_status_of_a_track_often_unconverged(emulated_session, one_iteration, tmp_path):
    one = replay_session(emulated_session, config_path=one_iteration, truth="simulation", stream=False)
    write_replay_outputs(one, tmp_path / "one")
    cut = []
    settings = StreamSettings(block_bytes=2048, warmup=WARMUP_SAMPLES, collect=lambda run, k, block: cut.append(k))
    blocks = replay_session(emulated_session, config_path=one_iteration, stream=True, out_dir=tmp_path / "blocks",
                            stream_settings=settings)
    write_replay_outputs(blocks, tmp_path / "blocks")
    assert len(cut) > 10  # blocks of a few dozen samples
    a, b = _csv(tmp_path / "one" / "estimates.csv"), _csv(tmp_path / "blocks" / "estimates.csv")
    np.testing.assert_array_equal(a["nr_status"], b["nr_status"])
    np.testing.assert_allclose(a["nr_residual_mm"], b["nr_residual_mm"], rtol=1e-9, atol=1e-12, equal_nan=True)
    section = one.session.metrics["nr_status"]
    assert blocks.session.metrics["nr_status"] == section
    assert section["not_converged"]["samples"] > 20 and section["not_converged"]["ranges_s"]
    assert section["not_converged"]["samples"] == int(np.sum(a["nr_status"] == NR_NOT_CONVERGED))
    assert any(n.startswith(f"NR over {section['samples']} samples") for n in blocks.session.notes)
