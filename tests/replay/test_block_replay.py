"""Replay in blocks gives the numbers of one pass.

The estimators: a 500 Hz synthetic recording with sensor noise, longer than the overlap, cut
in blocks, through `BlockEstimators` (the overlap that carries filter, NR and dead-IMU state)
against `run_estimators` over the whole of it, every filter, LLS leg set and NR to 1e-9. An
overlap too short for the Kalman filter's slowest mode shows as a difference (the check can fail).

The whole replay: an emulated recording replayed in blocks of a few dozen samples against one
pass: estimates.csv column for column, metrics.json number for number.
"""

import math
import shutil

import numpy as np
import pytest

from hil.core.estimation.config import EstimatorConfig
from hil.core.rig import resolve_rig
from hil.host.recorded_samples import DecodedSamples
from hil.host.replay import replay_session
from hil.host.replay_blocks import WARMUP_SAMPLES, BlockEstimators
from hil.host.replay_estimators import run_estimators
from hil.host.replay_outputs import write_replay_outputs
from hil.host.replay_stream import StreamSettings
from tests.estimation.synthetic_recording import make_recording

N = WARMUP_SAMPLES + 4000
BLOCK = 2500


@pytest.fixture(scope="module")
def synthetic():
    rig = resolve_rig("planar_3rpr_paper")
    rec = make_recording(rig, n=N, rate_hz=500.0, accel_noise_g=0.01, gyro_noise_dps=0.3, seed=3)
    n_imu = len(rig.imus)
    samples = DecodedSamples(t_us=rec["t_us"], t_device_us=rec["t_us"], seq=np.arange(N), imu_raw=rec["imu_raw"].reshape(N, 6 * n_imu),
                             pot_raw=rec["pot_raw"], drive=np.zeros((N, 3)), state=np.zeros(N), counters=None, tables={})
    config = EstimatorConfig.for_rig(rig)
    return rig, config, samples, run_estimators(rig, config, samples)


def _blockwise(rig, config, samples, warmup):
    est = BlockEstimators(rig, config, warmup)
    parts = [est.run(_rows(samples, slice(a, a + BLOCK)))[0] for a in range(0, N, BLOCK)]
    return ({f: np.concatenate([p.angles_deg[f] for p in parts]) for f in parts[0].angles_deg},
            {m: np.concatenate([p.poses[m] for p in parts]) for m in parts[0].poses},
            np.concatenate([p.lengths_mm for p in parts]))


def _rows(s, rows):
    return DecodedSamples(s.t_us[rows], s.t_device_us[rows], s.seq[rows], s.imu_raw[rows], s.pot_raw[rows],
                          s.drive[rows], s.state[rows], None, {})


def _max_diff(a, b):
    both_nan = np.isnan(a) & np.isnan(b)
    assert np.array_equal(np.isnan(a), np.isnan(b))
    return float(np.max(np.where(both_nan, 0.0, np.abs(a - b))))


def test_blockwise_estimators_equal_one_pass_every_filter_lls_and_nr(synthetic):
    rig, config, samples, whole = synthetic
    angles, poses, lengths = _blockwise(rig, config, samples, WARMUP_SAMPLES)
    assert set(poses) == set(whole.poses) and "nr" in poses and len(poses) == 7
    for filt, a in angles.items():
        assert _max_diff(a, whole.angles_deg[filt]) < 1e-9, filt
    for method, p in poses.items():
        assert _max_diff(p, whole.poses[method]) < 1e-9, method
    assert _max_diff(lengths, whole.lengths_mm) == 0.0


def test_an_overlap_too_short_for_the_kalman_filter_shows(synthetic):
    rig, config, samples, whole = synthetic
    angles, poses, _ = _blockwise(rig, config, samples, 50)
    assert _max_diff(angles["kalman"], whole.angles_deg["kalman"]) > 1e-6


def _metrics_diff(a, b, path=""):
    """(largest difference, paths that differ otherwise) between two metrics documents."""
    worst, odd = 0.0, []
    if isinstance(a, dict):
        for k in a:
            if k == "source":
                continue
            w, o = _metrics_diff(a[k], b[k], f"{path}/{k}")
            worst, odd = max(worst, w), odd + o
    elif isinstance(a, float) and isinstance(b, float):
        worst = abs(a - b) if math.isfinite(a) else (0.0 if a == b or (math.isnan(a) and math.isnan(b)) else math.inf)
    elif a != b:
        odd.append(f"{path}: {a} != {b}")
    return worst, odd


def test_a_recording_replayed_in_blocks_writes_and_measures_what_one_pass_does(emulated_session, tmp_path):
    one = replay_session(emulated_session, stream=False)
    write_replay_outputs(one, tmp_path / "one")
    settings = StreamSettings(block_bytes=4096, warmup=WARMUP_SAMPLES)
    blocks = replay_session(emulated_session, stream=True, out_dir=tmp_path / "blocks", stream_settings=settings)
    write_replay_outputs(blocks, tmp_path / "blocks")
    assert blocks.session.display_decimated and blocks.written
    a = np.genfromtxt(tmp_path / "one" / "estimates.csv", delimiter=",", names=True)
    b = np.genfromtxt(tmp_path / "blocks" / "estimates.csv", delimiter=",", names=True)
    # NR's status and residual columns included (hil.core.evaluation.nr_track scans backwards only)
    assert a.dtype.names == b.dtype.names and "nr_status" in a.dtype.names and "nr_residual_mm" in a.dtype.names
    assert a.shape == b.shape and a.shape[0] > 300
    np.testing.assert_array_equal(a["nr_status"], b["nr_status"])
    assert blocks.session.metrics["nr_status"] == one.session.metrics["nr_status"]
    for name in b.dtype.names:
        x, y = a[name], b[name]
        if name.startswith("truth_") and name.endswith("_deg"):
            x, y = np.mod(x + 180, 360), np.mod(y + 180, 360)  # truth angles are unwrapped from each block's start
        assert np.array_equal(np.isnan(x), np.isnan(y)), name
        assert np.allclose(x, y, rtol=1e-9, atol=1e-9, equal_nan=True), name
    worst, odd = _metrics_diff(one.session.metrics, blocks.session.metrics)
    assert not odd and worst < 1e-9, (worst, odd)
    src = blocks.session.metrics["source"]
    assert src["statistics"]["percentiles"] == "exact"
    assert src["live_check"]["compared"] == one.live_check["compared"]
    assert src["live_check"]["max_abs_diff"] == pytest.approx(one.live_check["max_abs_diff"], abs=1e-9)
    with open(tmp_path / "one" / "estimates.mcap", "rb") as f1, open(tmp_path / "blocks" / "estimates.mcap", "rb") as f2:
        assert _overlay_messages(f1) == _overlay_messages(f2)


def _overlay_messages(stream):
    from mcap.reader import make_reader

    return [(c.topic, m.log_time, m.sequence) for _s, c, m in make_reader(stream).iter_messages(log_time_order=False)]
