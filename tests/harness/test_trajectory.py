"""Trajectories stay inside the rig's workspace and the actuators' limits; bad input is named."""

import math
import os
from pathlib import Path

import numpy as np
import pytest

from hil.core.kinematics import planar_3rpr
from hil.core.rig import resolve_rig
from hil.host.device_time import U32Unwrap
from hil.core.trajectory import TrajectoryError, file_trajectory, random_trajectory, sine_trajectory, trajectory_from_spec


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
    with pytest.raises(TrajectoryError, match="expected random, sine, calibration or file:PATH"):
        trajectory_from_spec(rig, "zigzag", 1.0)


def test_device_time_is_unwrapped_across_the_u32_wrap():
    unwrap = U32Unwrap()
    raw = [2**32 - 10_000, 2**32 - 5_000, 5_000, 5_000, 10_000]
    out = [unwrap(r) for r in raw]
    assert out == [2**32 - 10_000, 2**32 - 5_000, 2**32 + 5_000, 2**32 + 5_000, 2**32 + 10_000]


# --- every duration: the generators pass their own check ---------------------------------------

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from hil.core.trajectory import GRID_S, MAX_DURATION_S, RANDOM_SPEED_MARGIN  # noqa: E402


def _assert_feasible(rig, traj, duration_s, margin=RANDOM_SPEED_MARGIN):
    """Independent of make_trajectory: inverse kinematics of the poses, finite differences."""
    lo = np.array([rig.workspace["x_mm"][0], rig.workspace["y_mm"][0], math.radians(rig.workspace["gamma_deg"][0])])
    hi = np.array([rig.workspace["x_mm"][1], rig.workspace["y_mm"][1], math.radians(rig.workspace["gamma_deg"][1])])
    assert np.all(np.isfinite(traj.pose))
    assert np.all(traj.pose >= lo - 1e-6) and np.all(traj.pose <= hi + 1e-6)
    lengths = planar_3rpr.inverse(rig.mechanism, traj.pose)[0]
    limits = rig.length_limits_mm()
    assert np.all(lengths >= limits[:, 0]) and np.all(lengths <= limits[:, 1])
    speed = np.abs(np.diff(lengths, axis=0)) / np.diff(traj.t_s)[:, None]
    vmax = np.array([a.max_speed_mm_s for a in rig.actuators])
    assert np.all(speed <= margin * vmax * (1 + 1e-6)), f"peak {speed.max():.2f} mm/s, limit {margin * vmax.min():.2f}"
    assert len(traj.t_s) >= 2 and traj.t_s[0] == 0.0
    assert traj.duration_s == pytest.approx(duration_s, abs=GRID_S)


@settings(max_examples=60, deadline=None)
@given(duration_s=st.floats(0.1, 600.0), seed=st.integers(0, 2**32))
def test_random_trajectory_passes_its_own_check_for_every_duration(rig, duration_s, seed):
    _assert_feasible(rig, random_trajectory(rig, duration_s, seed), duration_s)


@pytest.mark.parametrize("duration_s", [0.01, 0.1, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 600.0])
@pytest.mark.parametrize("seed", range(8))
def test_random_trajectory_sweep_over_short_durations_and_seeds(rig, duration_s, seed):
    # 1 s of the paper rig was refused before ("a leg must move at 31.0 mm/s"): the blend from
    # the centre over 0.25 s must cover the excursion, which slowing the time base cannot shrink
    _assert_feasible(rig, random_trajectory(rig, duration_s, seed), duration_s)


@pytest.mark.parametrize("duration_s", [0.01, 0.1, 0.5, 1.0, 5.0, 600.0])
def test_sine_trajectory_passes_its_own_check_for_every_duration(rig, duration_s):
    _assert_feasible(rig, sine_trajectory(rig, duration_s), duration_s, margin=0.7)


def test_long_random_trajectory_is_unchanged_by_the_short_duration_fix(rig):
    # where slowing the time base suffices the excursion is not shrunk: the whole workspace is used
    traj = random_trajectory(rig, 14.0, seed=0)
    half = 0.5 * (rig.workspace["x_mm"][1] - rig.workspace["x_mm"][0])
    assert np.ptp(traj.pose[:, 0]) > 0.4 * 2 * half


@pytest.mark.parametrize("duration_s", [0.0, -1.0, 1e-300, math.nan, math.inf, MAX_DURATION_S * 2])
def test_generators_refuse_durations_that_are_not_finite_positive(rig, duration_s):
    for make in (lambda: random_trajectory(rig, duration_s), lambda: sine_trajectory(rig, duration_s)):
        with pytest.raises(TrajectoryError, match="must be a finite number of seconds"):
            make()


# --- trajectory CSVs --------------------------------------------------------------------------

CSV_HEAD = "t_s,x_mm,y_mm,gamma_deg\n"


@pytest.mark.parametrize("body,message", [
    ("0,212,152,28\n0.1,nan,152,28\n", r"row 3, column x_mm: nan is not a finite number"),
    ("0,212,152,28\n0.1,212,152,28\n0.2,212,inf,28\n", r"row 4, column y_mm: inf is not a finite number"),
    ("0,212,152,28\n", r"only 1 data row"),
    ("", r"no data rows"),
    ("0,212,152,28\n1,212,152\n", r"row 3: 3 fields, the header has 4"),
    ("0,212,152,28\n0,212,152,28\n", r"row 3, column t_s: t_s must increase"),
])
def test_csv_rows_are_checked_up_front(rig, tmp_path, body, message):
    path = tmp_path / "t.csv"
    path.write_text(CSV_HEAD + body)
    with pytest.raises(TrajectoryError, match=f"t.csv: {message}"):
        file_trajectory(rig, path)


def test_csv_with_a_nan_far_into_the_file_is_refused_before_any_sample(rig, tmp_path):
    # the crash used to come after 31 samples of a session: the whole file is read first now
    rows = [f"{0.1 * i:.1f},212.5,152.5,28" for i in range(100)]
    rows[60] = "6.0,212.5,nan,28"
    path = tmp_path / "t.csv"
    path.write_text(CSV_HEAD + "\n".join(rows) + "\n")
    with pytest.raises(TrajectoryError, match=r"row 62, column y_mm"):
        file_trajectory(rig, path)


def test_csv_with_a_bom_and_crlf_is_read_like_a_plain_one(rig, tmp_path):
    plain, bom = tmp_path / "plain.csv", tmp_path / "bom.csv"
    text = CSV_HEAD + "0,212.5,152.5,28\n1,214,151,29\n2,212.5,152.5,28\n"
    plain.write_text(text)
    bom.write_bytes(b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode())
    a, b = file_trajectory(rig, plain), file_trajectory(rig, bom)
    np.testing.assert_array_equal(a.pose, b.pose)


@pytest.mark.parametrize("content,message", [
    (b"", "empty; expected a CSV with the header"),
    (b"time,x,y,g\n0,1,2,3\n1,1,2,3\n", "row 1: header 'time,x,y,g', expected the columns"),
    (b"t_s,x_mm,y_mm,gamma_deg\n0,1\xe9,2,3\n", r"not UTF-8 text: byte 0xe9 at byte offset 27 \(line 2\)"),
])
def test_csv_file_problems_name_the_file(rig, tmp_path, content, message):
    path = tmp_path / "t.csv"
    path.write_bytes(content)
    with pytest.raises(TrajectoryError, match=f"t.csv: {message}"):
        file_trajectory(rig, path)


def test_csv_path_that_is_not_a_regular_file_is_refused_at_once(rig, tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for path, kind in ((fifo, "a FIFO"), (tmp_path, "a directory"), (Path("/dev/zero"), "a device")):
        with pytest.raises(TrajectoryError, match=f"cannot read trajectory: {kind}, expected a regular file"):
            file_trajectory(rig, path)


# --- the 6-UPS: the same guarantee over six pose coordinates ----------------------------------

from scipy.spatial.transform import Rotation  # noqa: E402

SPATIAL_COLUMNS = ("x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg")


@pytest.fixture(scope="module")
def rig6():
    return resolve_rig("stewart_6ups_bench")


def _box(rig, names):
    lo = np.array([rig.workspace[n][0] for n in names], dtype=float)
    hi = np.array([rig.workspace[n][1] for n in names], dtype=float)
    ang = np.array([n.endswith("_deg") for n in names])
    lo[ang], hi[ang] = np.radians(lo[ang]), np.radians(hi[ang])
    return lo, hi


def _spatial_lengths(geom, pose):
    """|t + R p_k − b_k|, R = Rz(yaw)·Ry(pitch)·Rx(roll) from scipy: not the kind's inverse."""
    R = Rotation.from_euler("ZYX", pose[:, [5, 4, 3]]).as_matrix()
    d = pose[:, None, :3] + np.einsum("nij,kj->nki", R, geom.platform_joints_mm) - geom.base_joints_mm
    return np.linalg.norm(d, axis=-1)


def _assert_feasible_spatial(rig, traj, duration_s, margin=RANDOM_SPEED_MARGIN):
    lo, hi = _box(rig, SPATIAL_COLUMNS)
    assert traj.pose.shape[1] == 6 and np.all(np.isfinite(traj.pose))
    assert np.all(traj.pose >= lo - 1e-6) and np.all(traj.pose <= hi + 1e-6)
    lengths = _spatial_lengths(rig.mechanism, traj.pose)
    np.testing.assert_allclose(traj.lengths_mm, lengths, atol=1e-9)
    limits = rig.length_limits_mm()
    assert np.all(lengths >= limits[:, 0]) and np.all(lengths <= limits[:, 1])
    speed = np.abs(np.diff(lengths, axis=0)) / np.diff(traj.t_s)[:, None]
    vmax = np.array([a.max_speed_mm_s for a in rig.actuators])
    assert np.all(speed <= margin * vmax * (1 + 1e-6)), f"peak {speed.max():.2f} mm/s, limit {margin * vmax.min():.2f}"
    assert len(traj.t_s) >= 2 and traj.t_s[0] == 0.0
    assert traj.duration_s == pytest.approx(duration_s, abs=GRID_S)
    np.testing.assert_allclose(traj.pose[0], 0.5 * (lo + hi))  # the emulated bench starts there


@settings(max_examples=25, deadline=None)
@given(duration_s=st.floats(0.1, 120.0), seed=st.integers(0, 2**32))
def test_spatial_random_trajectory_passes_its_own_check_for_every_duration(rig6, duration_s, seed):
    _assert_feasible_spatial(rig6, random_trajectory(rig6, duration_s, seed), duration_s)


@pytest.mark.parametrize("duration_s", [0.01, 0.25, 1.0, 3.0])
@pytest.mark.parametrize("seed", range(3))
def test_spatial_random_trajectory_sweep_over_short_durations_and_seeds(rig6, duration_s, seed):
    _assert_feasible_spatial(rig6, random_trajectory(rig6, duration_s, seed), duration_s)


@pytest.mark.parametrize("duration_s", [0.01, 0.5, 5.0, 60.0])
def test_spatial_sine_trajectory_passes_its_own_check_and_moves_every_coordinate(rig6, duration_s):
    traj = sine_trajectory(rig6, duration_s)
    _assert_feasible_spatial(rig6, traj, duration_s)
    if duration_s >= 5.0:
        lo, hi = _box(rig6, SPATIAL_COLUMNS)
        assert np.all(np.ptp(traj.pose, axis=0) > 0.2 * (hi - lo))


def test_spatial_describe_names_the_kinds_coordinates_in_edge_units(rig6):
    traj = sine_trajectory(rig6, 10.0)
    d = traj.describe()
    for k, name in enumerate(SPATIAL_COLUMNS):
        values = np.degrees(traj.pose[:, k]) if name.endswith("_deg") else traj.pose[:, k]
        assert d[name] == pytest.approx([values.min(), values.max()])
    assert "gamma_deg" not in d


def test_spatial_file_trajectory_reads_the_kinds_pose_columns(rig6, tmp_path):
    sine = sine_trajectory(rig6, 5.0)
    path = tmp_path / "t6.csv"
    edge = sine.pose.copy()
    edge[:, 3:] = np.degrees(edge[:, 3:])
    # columns in another order than the kind's: they are found by name
    order = [5, 0, 3, 1, 4, 2]
    rows = ["t_s," + ",".join(SPATIAL_COLUMNS[k] for k in order)]
    rows += [f"{t}," + ",".join(repr(float(p[k])) for k in order) for t, p in zip(sine.t_s[::4], edge[::4])]
    path.write_text("\n".join(rows) + "\n")
    again = trajectory_from_spec(rig6, f"file:{path}", duration_s=99.0)
    assert again.duration_s == pytest.approx(sine.t_s[::4][-1])
    np.testing.assert_allclose(again.pose[::4], sine.pose[::4][: len(again.pose[::4])], atol=1e-12)
    _assert_feasible_spatial(rig6, again, again.duration_s)


def test_a_planar_csv_on_the_6ups_names_the_expected_columns(rig6, tmp_path):
    path = tmp_path / "planar.csv"
    path.write_text("t_s,x_mm,y_mm,gamma_deg\n0,0,0,0\n1,0,0,0\n")
    with pytest.raises(TrajectoryError, match="header 't_s,x_mm,y_mm,gamma_deg', expected the columns "
                                              "t_s,x_mm,y_mm,z_mm,roll_deg,pitch_deg,yaw_deg"):
        file_trajectory(rig6, path)


def test_spatial_csv_poses_outside_the_box_or_too_fast_are_named(rig6, tmp_path):
    head = "t_s," + ",".join(SPATIAL_COLUMNS) + "\n"
    far = tmp_path / "far.csv"
    far.write_text(head + "0,0,0,202.5,0,0,0\n1,0,0,202.5,0,0,30\n")
    with pytest.raises(TrajectoryError, match=r"far.csv: sample \d+ \(t=[\d.]+ s\) pose x=0.00 mm y=0.00 mm "
                                              r"z=202.50 mm roll=0.00 deg pitch=0.00 deg yaw=[\d.]+ deg is outside"):
        file_trajectory(rig6, far)
    fast = tmp_path / "fast.csv"
    fast.write_text(head + "0,0,0,202.5,0,0,0\n0.1,0,0,214,0,0,0\n")
    with pytest.raises(TrajectoryError, match=r"fast.csv: between samples 0 and 1 .* above the actuator limit 20.0 mm/s"):
        file_trajectory(rig6, fast)
