"""The random trajectory like the paper's run (issue 15): legs near the actuators' ±40 mm/s,
the workspace covered, and no pose near the box's singularity."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.core.kinematics import planar_3rpr
from hil.core.rig import resolve_rig
from hil.core.trajectory import MAX_SENSITIVITY_DEG_PER_MM, random_trajectory


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("planar_3rpr_paper")


def _leg_speeds(rig, traj):
    lengths = planar_3rpr.inverse(rig.mechanism, traj.pose)[0]
    return np.abs(np.diff(lengths, axis=0)) / np.diff(traj.t_s)[:, None]


def _gamma_sensitivity_deg_per_mm(rig, pose):
    # independent of the generator: ∂γ/∂ρ from central differences of the inverse kinematics
    h = np.array([1e-4, 1e-4, 1e-6])
    cols = []
    for k in range(3):
        step = np.zeros(3)
        step[k] = h[k]
        up = planar_3rpr.inverse(rig.mechanism, pose + step)[0]
        down = planar_3rpr.inverse(rig.mechanism, pose - step)[0]
        cols.append((up - down) / (2 * h[k]))
    jac = np.stack(cols, axis=-1)  # (N, legs, pose)
    return np.degrees(np.abs(np.linalg.inv(jac)[:, 2, :]).max(axis=1))


@pytest.mark.parametrize("seed", range(1, 6))
def test_random_legs_reach_the_speed_margin_of_the_actuators(rig, seed):
    traj = random_trajectory(rig, 14.0, seed, speed_margin=0.95)
    top = _leg_speeds(rig, traj).max()
    vmax = min(a.max_speed_mm_s for a in rig.actuators)
    assert 0.9 * 0.95 * vmax <= top <= 0.95 * vmax * (1 + 1e-6)


@pytest.mark.parametrize("seed", range(1, 6))
def test_full_fill_covers_most_of_every_workspace_range(rig, seed):
    # the fill alone: without the pull away from the singularity, which limits gamma's low end
    traj = random_trajectory(rig, 14.0, seed, fill=1.0, max_sensitivity_deg_per_mm=math.inf)
    for k, name in enumerate(("x_mm", "y_mm", "gamma_deg")):
        lo, hi = rig.workspace[name]
        values = np.degrees(traj.pose[:, k]) if name.endswith("_deg") else traj.pose[:, k]
        assert np.ptp(values) >= 0.8 * (hi - lo), name
        assert values.min() >= lo - 1e-6 and values.max() <= hi + 1e-6
    assert traj.coverage(rig)["x_mm"] == pytest.approx(np.ptp(traj.pose[:, 0]) / 55.0)


@pytest.mark.parametrize("seed", range(1, 6))
def test_random_trajectory_keeps_away_from_the_singularity_in_the_box(rig, seed):
    # the paper's box holds a singular pose near x = 240 mm, gamma = 9 deg: there |dγ/dρ| > 100 °/mm
    assert _gamma_sensitivity_deg_per_mm(rig, np.array([[240.0, 150.0, math.radians(10.0)]]))[0] > 100
    traj = random_trajectory(rig, 14.0, seed, fill=1.0)
    sens = _gamma_sensitivity_deg_per_mm(rig, traj.pose[::2])
    assert sens.max() <= MAX_SENSITIVITY_DEG_PER_MM * 1.05


def test_describe_states_leg_speeds_and_coverage(rig):
    traj = random_trajectory(rig, 14.0, 3)
    d = traj.describe()
    speeds = _leg_speeds(rig, traj)
    assert d["leg_speed_p99_mm_s"] == pytest.approx(np.percentile(speeds, 99, axis=0).tolist())
    assert d["max_leg_speed_mm_s"] == pytest.approx(speeds.max())
