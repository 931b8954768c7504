"""A synthetic 6-UPS session evaluated through replay's own truth, edge and metrics code: the
true poses are a smooth path inside the rig's workspace, the estimates that path plus known
noise. Shared by tests/evaluation and tests/report."""

import numpy as np

from hil.core.evaluation import sampling_stats
from hil.core.evaluation.evaluated import EvaluatedSession
from hil.core.evaluation.metrics import compute_metrics
from hil.core.kinematics.interface import pose_from_edge, pose_names, pose_to_edge
from hil.host.replay_estimators import edge_pose
from hil.host.truth import GroundTruth, truth_on_samples
from hil.core.rig import resolve_rig

RIG = "stewart_6ups_bench"
FILTER_NOISE_DEG = {"accel": 3.0, "complementary": 0.7, "kalman": 0.5}
METHOD_NOISE = {"lls_135": 2.0, "lls_123456": 1.0, "nr": 0.3}  # mm, and degrees for the angles


def true_path(rig, t_s):
    """(N, 6) edge-unit poses: each coordinate a sinusoid over 60 % of its workspace range."""
    ws = rig.workspace
    cols = []
    for k, name in enumerate(pose_names(rig.mechanism)):
        lo, hi = ws[name]
        cols.append((lo + hi) / 2 + 0.3 * (hi - lo) * np.sin((0.7 + 0.23 * k) * t_s + k))
    return np.column_stack(cols)


def spatial_inputs(seed=0, n=600, period_s=0.005):
    """Everything a 6-UPS evaluation starts from: the rig, sample times, the GroundTruth in mm +
    rad, and the noisy estimates in edge units (angles per filter, poses per method)."""
    rig = resolve_rig(RIG)
    mech = rig.mechanism
    rng = np.random.default_rng(seed)
    t_us = (np.arange(n) * period_s * 1e6).astype(np.int64)
    pose = pose_from_edge(mech, true_path(rig, t_us * 1e-6))
    truth = GroundTruth("simulation", t_us, pose, mech.body_angles(pose), {"method": "same device clock"})
    true_edge = pose_to_edge(mech, pose)
    true_angles_deg = np.degrees(mech.body_angles(pose))
    angles = {f: true_angles_deg + rng.normal(0, s, true_angles_deg.shape) for f, s in FILTER_NOISE_DEG.items()}
    poses = {}
    for leg_set in ("lls_135", "lls_123456"):
        for f in FILTER_NOISE_DEG:
            noisy = true_edge + rng.normal(0, METHOD_NOISE[leg_set], true_edge.shape)
            poses[f"{leg_set}_{f}"] = edge_pose(mech, pose_from_edge(mech, noisy), *noisy.T[:3])
    noisy = true_edge + rng.normal(0, METHOD_NOISE["nr"], true_edge.shape)
    poses["nr"] = edge_pose(mech, pose_from_edge(mech, noisy), *noisy.T[:3])
    return rig, t_us, truth, angles, poses


def spatial_session(seed=0, n=600, period_s=0.005, label="stewart") -> EvaluatedSession:
    rig, t_us, truth, angles, poses = spatial_inputs(seed, n, period_s)
    mech = rig.mechanism
    pose, truth_angles, truth_lengths, joints = truth_on_samples(rig, truth, t_us)
    pose_edge, truth_angles_deg = pose_to_edge(mech, pose), np.degrees(truth_angles)
    lengths = truth_lengths + np.random.default_rng(seed + 1).normal(0.5, 0.2, truth_lengths.shape)
    angle_names = tuple(b.name if len(b.angles) == 1 else f"{b.name}.{a}" for b in mech.bodies for a in b.angles)
    names = {"pose_names": pose_names(mech), "angle_names": angle_names,
             "body_names": tuple(b.name for b in mech.bodies), "length_names": tuple(a.name for a in mech.actuators)}
    metrics = compute_metrics(period_s=period_s, truth_pose=pose_edge, truth_angles_deg=truth_angles_deg,
                              angles_deg=angles, poses=poses, lengths_mm=lengths, truth_lengths_mm=truth_lengths,
                              sampling=sampling_stats(t_us), source={"session": f"{label}.mcap",
                                                                     "ground_truth": "simulation"}, **names)
    return EvaluatedSession(label=label, t_s=(t_us - t_us[0]) * 1e-6, truth_pose=pose_edge,
                            truth_angles_deg=truth_angles_deg, truth_joints_mm=joints, angles_deg=angles,
                            poses=poses, lengths_mm=lengths, truth_lengths_mm=truth_lengths, metrics=metrics,
                            config_summary="synthetic 6-UPS estimates", work_mode=2, kind=mech.kind, **names)
