"""Trajectories stay inside the rig's workspace and the actuators' limits; bad input is named."""

import math

import numpy as np
import pytest

from hil.kinematics import planar_3rpr
from hil.rig import resolve_rig
from hil.session import _SampleUnwrap
from hil.trajectory import TrajectoryError, file_trajectory, random_trajectory, sine_trajectory, trajectory_from_spec


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("planar_3rpr_paper")


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_random_trajectory_is_smooth_inside_the_workspace_and_within_speed_limits(rig, seed):
    traj = random_trajectory(rig, 14.0, seed=seed)
    lo = np.array([rig.workspace["x_mm"][0], rig.workspace["y_mm"][0], math.radians(rig.workspace["gamma_deg"][0])])
    hi = np.array([rig.workspace["x_mm"][1], rig.workspace["y_mm"][1], math.radians(rig.workspace["gamma_deg"][1])])
    assert np.all(traj.pose >= lo - 1e-9) and np.all(traj.pose <= hi + 1e-9)
    lengths = planar_3rpr.inverse(rig.mechanism, traj.pose)[0]
    np.testing.assert_allclose(lengths, traj.lengths_mm)
    speed = np.abs(np.diff(lengths, axis=0)) / np.diff(traj.t_s)[:, None]
    assert speed.max() <= min(a.max_speed_mm_s for a in rig.actuators)
    # smooth: bounded acceleration, and it uses a good part of the workspace like the paper's run
    acc = np.diff(traj.pose[:, 0], 2) / np.diff(traj.t_s)[0] ** 2
    assert np.abs(acc).max() < 2000.0
    assert np.ptp(traj.pose[:, 0]) > 0.4 * (hi[0] - lo[0])
    assert np.ptp(np.degrees(traj.pose[:, 2])) > 0.4 * np.degrees(hi[2] - lo[2])
    # starts at the workspace centre, at rest
    np.testing.assert_allclose(traj.pose[0], 0.5 * (lo + hi))
    assert traj.duration_s == pytest.approx(14.0)
    assert not np.array_equal(random_trajectory(rig, 14.0, seed=seed + 10).pose, traj.pose)


def test_sine_and_file_trajectories(rig, tmp_path):
    sine = sine_trajectory(rig, 5.0)
    path = tmp_path / "t.csv"
    rows = ["t_s,x_mm,y_mm,gamma_deg"] + [f"{t},{p[0]},{p[1]},{math.degrees(p[2])}" for t, p in
                                            zip(sine.t_s[::10], sine.pose[::10])]
    path.write_text("\n".join(rows) + "\n")
    again = trajectory_from_spec(rig, f"file:{path}", duration_s=99.0)
    assert again.duration_s == pytest.approx(sine.t_s[::10][-1])
    np.testing.assert_allclose(again.pose_at(2.0), sine.pose_at(2.0), atol=0.05)


def test_bad_trajectories_are_refused_with_the_sample_named(rig, tmp_path):
    far = tmp_path / "far.csv"
    far.write_text("t_s,x_mm,y_mm,gamma_deg\n0,212,152,28\n1,300,152,28\n")
    with pytest.raises(TrajectoryError, match=r"far.csv: sample \d+ .* outside the workspace"):
        file_trajectory(rig, far)
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,x_mm,y_mm,gamma_deg\n0,212,152,28\n1,abc,152,28\n")
    with pytest.raises(TrajectoryError, match="bad.csv: row 3"):
        file_trajectory(rig, bad)
    with pytest.raises(TrajectoryError, match="expected random, sine or file:PATH"):
        trajectory_from_spec(rig, "zigzag", 1.0)


def test_device_time_is_unwrapped_across_the_u32_wrap():
    unwrap = _SampleUnwrap()
    raw = [2**32 - 10_000, 2**32 - 5_000, 5_000, 5_000, 10_000]
    out = [unwrap(r) for r in raw]
    assert out == [2**32 - 10_000, 2**32 - 5_000, 2**32 + 5_000, 2**32 + 5_000, 2**32 + 10_000]
