"""Trajectories of kinds with coupled pose coordinates (3-RPS, 3-RRS) move z, roll and pitch and
take x, y and yaw from the constraint; a trajectory outside the workspace is refused naming its
first bad sample."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hil.core.rig import resolve_rig
from hil.core.trajectory import TrajectoryError, trajectory_from_spec

RIGS = ["rps3_bench", "rrs3_bench"]


@pytest.fixture(scope="module", params=RIGS)
def rig(request):
    return resolve_rig(request.param)


def _off_plane_mm(mech, pose):
    """|t_i · (B_i − a_i)| (N, 3), recomputed from the joints with scipy's rotation: the
    generalised scheme's constraint (each platform joint in its leg's plane)."""
    a, p = mech.base_joints_mm, mech.platform_joints_mm
    t = np.column_stack([-a[:, 1], a[:, 0], np.zeros(3)])
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    R = Rotation.from_euler("ZYX", np.column_stack([pose[:, 5], pose[:, 4], pose[:, 3]])).as_matrix()
    B = pose[:, None, :3] + np.einsum("nij,kj->nki", R, p)
    return np.abs(np.einsum("ki,nki->nk", t, B - a))


@pytest.mark.parametrize("spec", ["random", "sine", "cone:15"])
def test_trajectories_follow_the_constraint_and_move_the_free_coordinates(rig, spec):
    traj = trajectory_from_spec(rig, spec, 8.0)
    assert _off_plane_mm(rig.mechanism, traj.pose).max() < 1e-8
    ws = rig.workspace
    for k, name in enumerate(("x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg")):
        v = np.degrees(traj.pose[:, k]) if name.endswith("deg") else traj.pose[:, k]
        assert ws[name][0] - 1e-6 <= v.min() and v.max() <= ws[name][1] + 1e-6
    # the free coordinates move, and x, y, yaw are not left at the centre: they follow
    assert np.ptp(np.degrees(traj.pose[:, 3])) > 5 and np.ptp(np.degrees(traj.pose[:, 4])) > 5
    assert np.ptp(np.degrees(traj.pose[:, 5])) > 0.05
    # the setpoints are the equivalent legs |B_i − a_i| (the rig's [[actuators]] lengths), in the stroke
    mech = rig.mechanism
    R = Rotation.from_euler("ZYX", traj.pose[:, [5, 4, 3]]).as_matrix()
    B = traj.pose[:, None, :3] + np.einsum("nij,kj->nki", R, mech.platform_joints_mm)
    np.testing.assert_allclose(traj.lengths_mm, np.linalg.norm(B - mech.base_joints_mm, axis=2), atol=1e-9)
    lim = rig.length_limits_mm()
    assert np.all((traj.lengths_mm >= lim[:, 0]) & (traj.lengths_mm <= lim[:, 1]))
    if mech.actuators[0].kind == "rotary":  # eq. (8): the knee angles inside the servo's range
        m, n = mech.link1_length_mm, mech.link2_length_mm
        phi = np.arccos((m * m + n * n - traj.lengths_mm ** 2) / (2 * m * n))
        assert np.all((phi >= mech.servo_range_rad[0] - 1e-9) & (phi <= mech.servo_range_rad[1] + 1e-9))


def test_the_cone_sweeps_the_papers_normal_after_its_blend(rig):
    traj = trajectory_from_spec(rig, "cone:15", 8.0)
    R = Rotation.from_euler("ZYX", traj.pose[:, [5, 4, 3]]).as_matrix()
    normal = R[:, :, 2]
    late = traj.t_s >= 2.0  # the tilt is blended in over the first quarter
    a = math.pi * traj.t_s[late] / 8.0
    s, c = math.sin(math.radians(15)), math.cos(math.radians(15))
    want = np.column_stack([s * np.cos(a), s * np.sin(a), np.full(a.shape, c)])
    np.testing.assert_allclose(normal[late], want, atol=1e-9)
    np.testing.assert_allclose(normal[0], [0, 0, 1], atol=1e-12)


def test_the_papers_30_degree_cone_leaves_the_shipped_box_and_is_refused_at_its_first_bad_sample():
    rig = resolve_rig("rps3_bench")
    with pytest.raises(TrajectoryError) as err:
        trajectory_from_spec(rig, "cone", 12.0)
    msg = str(err.value)
    got = int(msg.split("sample ")[1].split(" ")[0])
    # the sample named and the one before, rebuilt from the paper's normal: the first outside
    t = np.array([got - 1, got]) * 0.005
    w = np.clip(t / 3.0, 0, 1)
    tilt = math.radians(30) * w * w * (3 - 2 * w)
    a = math.pi * t / 12.0
    k = np.column_stack([np.sin(tilt) * np.cos(a), np.sin(tilt) * np.sin(a), np.cos(tilt)])
    pose = rig.mechanism.pose_from_normal(220.0, k)
    R = Rotation.from_euler("ZYX", pose[:, [5, 4, 3]]).as_matrix()
    np.testing.assert_allclose(R[:, :, 2], k, atol=1e-12)
    tilt_deg = np.degrees(np.abs(pose[:, 3:5])).max(axis=1)
    assert tilt_deg[0] <= 20.0 < tilt_deg[1]
    assert "outside the workspace of rig '3rps-desk'" in msg and ("pitch_deg" in msg or "roll_deg" in msg)


def test_a_csv_for_a_coupled_kind_gives_the_free_columns_and_a_bad_sample_is_named(tmp_path):
    rig = resolve_rig("rps3_bench")
    good = tmp_path / "good.csv"
    good.write_text("t_s,z_mm,roll_deg,pitch_deg\n0,220,0,0\n2,222,3,-2\n4,220,0,0\n")
    traj = trajectory_from_spec(rig, f"file:{good}", 99.0)
    assert _off_plane_mm(rig.mechanism, traj.pose).max() < 1e-8
    i = np.argmin(np.abs(traj.t_s - 2.0))
    np.testing.assert_allclose([traj.pose[i, 2], *np.degrees(traj.pose[i, 3:5])], [222, 3, -2], atol=1e-9)
    far = tmp_path / "far.csv"
    far.write_text("t_s,z_mm,roll_deg,pitch_deg\n0,220,0,0\n1,220,0,0\n2,260,0,0\n")
    with pytest.raises(TrajectoryError) as err:
        trajectory_from_spec(rig, f"file:{far}", 99.0)
    # z = 220 + 40 (t − 1) mm reaches 230 mm at 1.25 s (sample 250): the first sample beyond is 251
    assert "far.csv: sample 251 (t=1.255 s)" in str(err.value)
    assert "(z_mm = 230.20 outside [210, 230])" in str(err.value)
