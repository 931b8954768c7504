"""A synthetic evaluated session with known noise levels, for report and replay-output tests."""

import numpy as np

from hil.core.evaluation import sampling_stats
from hil.core.evaluation.evaluated import EvaluatedSession
from hil.core.evaluation.metrics import compute_metrics, pose_method_names

# Table 1: platform joints in frame {2}, mm.
PLATFORM_JOINTS = np.array([[0.0, 0.0], [60.0, 0.0], [0.0, 60.0]])


def synthetic_session(label="synthetic", seed=0, n=800, period_s=1 / 57.85) -> EvaluatedSession:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * period_s
    truth_pose = np.column_stack([212 + 25 * np.sin(0.9 * t), 152 + 7 * np.sin(1.7 * t + 1), 28 + 18 * np.sin(0.6 * t)])
    g = np.radians(truth_pose[:, 2])
    rot = np.stack([np.stack([np.cos(g), -np.sin(g)], -1), np.stack([np.sin(g), np.cos(g)], -1)], -2)
    joints = truth_pose[:, None, :2] + np.einsum("nij,kj->nki", rot, PLATFORM_JOINTS)
    truth_angles = np.column_stack([37 + 4 * np.sin(t), 110 + 8 * np.cos(t), -27 + 6 * np.sin(1.2 * t), truth_pose[:, 2]])
    angles = {f: truth_angles + rng.normal(0, s, truth_angles.shape)
              for f, s in {"accel": 4.0, "complementary": 0.8, "kalman": 0.7}.items()}
    spread = {"accel": 8.0, "complementary": 3.0, "kalman": 2.5}
    poses = {}
    for m in pose_method_names():
        s = 2.0 if m == "nr" else spread[m.split("_")[1]] * (0.5 if m.startswith("lls3") else 1.0)
        poses[m] = truth_pose + rng.normal(0, s, truth_pose.shape)
    truth_len = 200 + 20 * np.column_stack([np.sin(t), np.cos(t), np.sin(2 * t)])
    lengths = truth_len + rng.normal(-1, 0.5, truth_len.shape)
    sampling = sampling_stats((t * 1e6).astype(np.int64))
    metrics = compute_metrics(
        period_s=period_s, truth_pose=truth_pose, truth_angles_deg=truth_angles, angles_deg=angles, poses=poses,
        lengths_mm=lengths, truth_lengths_mm=truth_len, sampling=sampling,
        source={"session": f"{label}.mcap", "ground_truth": "simulation", "configuration": "defaults",
                "software_version": "test"},
    )
    return EvaluatedSession(label=label, t_s=t, truth_pose=truth_pose, truth_angles_deg=truth_angles,
                            truth_joints_mm=joints, angles_deg=angles, poses=poses, lengths_mm=lengths,
                            truth_lengths_mm=truth_len, metrics=metrics,
                            config_summary="complementary tau=0.93; Kalman paper eq. (23); NR (230, 150, 45°) x3",
                            config_toml="[complementary]\ntau = 0.93\n", work_mode=4)


