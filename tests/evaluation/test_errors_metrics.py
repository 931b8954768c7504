import json

import numpy as np
import pytest

from hil.core.evaluation import compute_stats, sampling_stats
from hil.core.evaluation.errors import interpolate_truth, pose_error
from hil.core.evaluation.metrics import compute_metrics, pose_method_names


def test_interpolation_is_exact_for_linear_truth_and_nan_outside_and_in_gaps():
    t_truth = np.arange(0, 2.0, 1 / 60)
    values = np.column_stack([3 * t_truth + 1, -2 * t_truth])
    values[60:70] = np.nan  # ten frames without detections: a 0.18 s gap
    tq = np.array([-0.1, 0.005, 0.5, 1.08, 1.5, 2.5])
    out = interpolate_truth(t_truth, values, tq, max_gap_s=0.1)
    assert np.isnan(out[0]).all() and np.isnan(out[-1]).all()
    assert np.isnan(out[3]).all()
    for row, t in zip(out[[1, 2, 4]], tq[[1, 2, 4]]):
        assert row == pytest.approx([3 * t + 1, -2 * t])


def test_angle_columns_interpolate_through_180():
    t = np.array([0.0, 1.0])
    out = interpolate_truth(t, np.array([[179.0], [-179.0]]), [0.5], angle_columns=[0], max_gap_s=2.0)
    assert abs(((out[0, 0] + 180) % 360) - 180) == pytest.approx(180.0)


def test_pose_error_wraps_gamma_only():
    err = pose_error(np.array([[10.0, 5.0, 179.0]]), np.array([[7.0, 8.0, -179.0]]))
    assert err["x_mm"][0] == 3.0 and err["y_mm"][0] == -3.0
    assert err["gamma_deg"][0] == pytest.approx(-2.0)


def test_metrics_layout_and_values_come_from_the_error_arrays():
    rng = np.random.default_rng(0)
    n = 600
    period_s = 0.0173
    t = np.arange(n) * period_s
    truth_pose = np.column_stack([210 + 20 * np.sin(t), 150 + 5 * np.cos(t), 30 + 15 * np.sin(0.7 * t)])
    w = 2 * np.pi * 0.9  # the delay is only well defined on motion faster than the noise
    truth_angles = np.column_stack(
        [37 + 4 * np.sin(w * t), 110 + 8 * np.cos(w * t), -27 + 6 * np.sin(1.3 * w * t), truth_pose[:, 2]]
    )
    noise = {f: s for f, s in zip(["accel", "complementary", "kalman"], [4.0, 0.8, 0.7])}
    angles = {f: truth_angles + rng.normal(0, s, truth_angles.shape) for f, s in noise.items()}
    poses = {m: truth_pose + rng.normal(0, 2, truth_pose.shape) for m in pose_method_names()}
    truth_len = 200 + 20 * np.column_stack([np.sin(t), np.cos(t), np.sin(2 * t)])
    lengths = truth_len + 0.5
    sampling = sampling_stats((t * 1e6).astype(np.int64))
    m = compute_metrics(
        period_s=period_s, truth_pose=truth_pose, truth_angles_deg=truth_angles, angles_deg=angles,
        poses=poses, lengths_mm=lengths, truth_lengths_mm=truth_len, sampling=sampling,
        source={"session": "x.mcap", "ground_truth": "sim"},
    )
    json.dumps(m)  # serialisable as is
    assert set(m["pose"]) == {"lls2_accel", "lls2_complementary", "lls2_kalman", "lls3_accel",
                              "lls3_complementary", "lls3_kalman", "nr"}
    assert set(m["pose"]["nr"]) == {"x_mm", "y_mm", "gamma_deg"}
    assert m["pose"]["lls3_kalman"]["y_mm"] == compute_stats(poses["lls3_kalman"][:, 1] - truth_pose[:, 1]).to_dict()
    for f, s in noise.items():
        assert set(m["orientation"][f]) == {"leg1", "leg2", "leg3", "platform"}
        assert m["orientation"][f]["leg2"]["variance"] == pytest.approx(s**2, rel=0.2)
        assert set(m["delay"][f]) == {"leg1", "leg2", "leg3", "platform"}
        assert abs(m["delay"][f]["leg2"]["samples"]) < 0.5
    assert m["lengths"]["leg3"]["median"] == pytest.approx(0.5)
    assert m["sampling"]["mean_period_us"] == pytest.approx(period_s * 1e6, abs=1)
    assert m["source"]["ground_truth"] == "sim"
