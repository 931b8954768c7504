"""Evaluation of a 6-UPS session: ground truth in the kind's pose coordinates (mm + rad inside),
metrics per pose coordinate, body angle and actuator, checked against numpy computed here."""

import numpy as np
import pytest

from hil.core.evaluation import sampling_stats
from hil.core.evaluation.errors import pose_error
from hil.core.evaluation.metrics import compute_metrics
from hil.core.kinematics.interface import pose_names
from hil.host.truth import truth_on_samples
from tests.evaluation.spatial_session import spatial_inputs, spatial_session

SPATIAL_AXES = ("x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg")


def _wrapped_deg(e):
    # independent of the bench's wrap: the angle of the unit phasor
    return np.degrees(np.angle(np.exp(1j * np.radians(e))))


def _expected_stats(err):
    e = err[np.isfinite(err)]
    p = np.percentile(e, [0.35, 25, 50, 75, 99.65])
    return {"p0_35": p[0], "p25": p[1], "median": p[2], "p75": p[3], "p99_65": p[4],
            "rmse": np.sqrt(np.mean(e ** 2)), "max_abs": np.max(np.abs(e)), "variance": np.mean((e - e.mean()) ** 2),
            "n": e.size}


def _assert_stats(got, err):
    want = _expected_stats(err)
    assert got["n"] == want.pop("n")
    for key, value in want.items():
        assert got[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key


@pytest.fixture(scope="module")
def session():
    return spatial_session()


def test_truth_on_samples_gives_the_kinds_pose_angles_and_lengths_in_core_units():
    rig, t_us, truth, _, _ = spatial_inputs(n=200)
    pose, angles, lengths, joints = truth_on_samples(rig, truth, t_us)
    mech = rig.mechanism
    assert pose.shape == (200, 6) and angles.shape == (200, 14) and lengths.shape == (200, 6)
    np.testing.assert_allclose(pose, truth.pose, rtol=0, atol=1e-12)  # truth at the samples' own instants
    assert np.abs(pose[:, 3:]).max() < np.radians(10)  # radians inside: the workspace is ±8°
    np.testing.assert_allclose(angles, mech.body_angles(pose), atol=1e-12)
    ik = mech.inverse(pose)
    np.testing.assert_allclose(lengths, ik.actuators, atol=1e-9)
    np.testing.assert_allclose(joints, ik.platform_joints_mm, atol=1e-9)


def test_truth_between_truth_instants_is_interpolated_and_nan_outside():
    rig, t_us, truth, _, _ = spatial_inputs(n=200)
    mid = (t_us[:-1] + t_us[1:]) // 2
    query = np.concatenate([mid, [t_us[-1] + 10**6]])
    pose, _, _, _ = truth_on_samples(rig, truth, query)
    w = ((mid - t_us[:-1]) / (t_us[1:] - t_us[:-1]))[:, None]
    np.testing.assert_allclose(pose[:-1], (1 - w) * truth.pose[:-1] + w * truth.pose[1:], atol=1e-9)
    assert np.isnan(pose[-1]).all()


def test_metrics_per_coordinate_match_numpy(session):
    m = session.metrics
    assert tuple(pose_names(spatial_inputs(n=2)[0].mechanism)) == SPATIAL_AXES == session.pose_names
    assert list(m["units"]) == [*SPATIAL_AXES, "orientation", "lengths", "delay"]
    assert [m["units"][a] for a in SPATIAL_AXES] == ["mm"] * 3 + ["deg"] * 3
    for method, est in session.poses.items():
        assert list(m["pose"][method]) == list(SPATIAL_AXES)
        for k, axis in enumerate(SPATIAL_AXES):
            err = est[:, k] - session.truth_pose[:, k]
            _assert_stats(m["pose"][method][axis], _wrapped_deg(err) if axis.endswith("_deg") else err)


def test_metrics_per_body_angle_and_actuator_match_numpy(session):
    m = session.metrics
    assert list(m["orientation"]["kalman"])[:3] == ["leg1.u1", "leg1.u2", "leg2.u1"]
    assert list(m["orientation"]["kalman"])[-2:] == ["platform.roll", "platform.pitch"]
    for filt, est in session.angles_deg.items():
        assert list(m["delay"][filt]) == list(session.angle_names)
        for k, name in enumerate(session.angle_names):
            _assert_stats(m["orientation"][filt][name], _wrapped_deg(est[:, k] - session.truth_angles_deg[:, k]))
    assert list(m["lengths"]) == list(session.length_names) and len(session.length_names) == 6
    for k, leg in enumerate(session.length_names):
        _assert_stats(m["lengths"][leg], session.lengths_mm[:, k] - session.truth_lengths_mm[:, k])
    assert m["invalid_samples"]["imu_dead"] == {b: 0 for b in ("leg1", "leg2", "leg3", "leg4", "leg5", "leg6",
                                                               "platform")}


def test_angle_errors_wrap_a_full_turn_away(session):
    """An estimate a turn away from the truth is the same estimate: yaw, roll and body angles."""
    shifted = {m: p.copy() for m, p in session.poses.items()}
    for p in shifted.values():
        p[::2, 3:] += 360.0
        p[1::2, 5] -= 720.0
    angles = {f: a + np.where(np.arange(a.shape[0])[:, None] % 3 == 0, -360.0, 0.0) for f, a in
              session.angles_deg.items()}
    names = {"pose_names": session.pose_names, "angle_names": session.angle_names,
             "body_names": session.body_names, "length_names": session.length_names}
    args = dict(period_s=0.005, truth_pose=session.truth_pose, truth_angles_deg=session.truth_angles_deg,
                lengths_mm=session.lengths_mm, truth_lengths_mm=session.truth_lengths_mm,
                sampling=sampling_stats(np.arange(len(session.t_s)) * 5000), source={}, **names)
    a = compute_metrics(angles_deg=session.angles_deg, poses=session.poses, **args)
    b = compute_metrics(angles_deg=angles, poses=shifted, **args)
    for method in session.poses:
        for axis in SPATIAL_AXES:
            for key, value in a["pose"][method][axis].items():
                assert b["pose"][method][axis][key] == pytest.approx(value, abs=1e-9)
    for filt in session.angles_deg:
        for name in session.angle_names:
            assert b["orientation"][filt][name]["rmse"] == pytest.approx(a["orientation"][filt][name]["rmse"], abs=1e-9)


def test_pose_error_names_its_columns_and_refuses_a_mismatch():
    est = np.zeros((2, 6))
    err = pose_error(est + [1, 2, 3, 179, 0, -179], est + [0, 0, 0, -179, 0, 179], SPATIAL_AXES)
    assert list(err) == list(SPATIAL_AXES)
    assert [float(err[a][0]) for a in SPATIAL_AXES] == pytest.approx([1, 2, 3, -2, 0, 2])
    with pytest.raises(ValueError, match="x_mm, y_mm, z_mm"):
        pose_error(np.zeros((2, 3)), np.zeros((2, 3)), SPATIAL_AXES)
