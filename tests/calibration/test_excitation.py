"""The calibration trajectory (`--trajectory calibration`, hil.core.excitation): safe along its
whole length for every kind, turning the bodies far more than the random trajectory, and
staying in the assembly mode it starts in."""

from __future__ import annotations

import numpy as np
import pytest

from hil.core.excitation import plan_moves
from hil.core.rig import resolve_rig
from hil.core.trajectory import (CALIBRATION_STROKE_MARGIN_MM, GRID_S, RANDOM_SPEED_MARGIN, calibration_trajectory,
                                 random_trajectory, trajectory_from_spec)


def ws_values(rig):
    """The workspace box in pose units (mm, rad), in pose-coordinate order."""
    return [np.radians(rig.workspace[c.edge_name]) if c.angular else np.asarray(rig.workspace[c.edge_name], float)
            for c in rig.mechanism.pose_coordinates]


def _spread_deg(rotations: np.ndarray) -> np.ndarray:
    """(n_bodies,) rms angle of each body's orientation from its mean orientation (small-angle
    reading of the Frobenius distance: ‖R − R̄‖² ≈ 2θ²)."""
    return np.degrees(np.sqrt(((rotations - rotations.mean(axis=0)) ** 2).sum(axis=(2, 3)).mean(axis=0) / 2))


@pytest.mark.parametrize("name", ["planar_3rpr_paper", "stewart_6ups_bench", "rps3_bench", "rrs3_bench"])
def test_every_pose_is_assemblable_inside_the_strokes_and_slow_enough(name):
    rig = resolve_rig(name)
    track = trajectory_from_spec(rig, "calibration", 20.0, 3)
    limits = rig.length_limits_mm()
    assert np.all(track.lengths_mm >= limits[:, 0] + CALIBRATION_STROKE_MARGIN_MM - 1e-9)
    assert np.all(track.lengths_mm <= limits[:, 1] - CALIBRATION_STROKE_MARGIN_MM + 1e-9)
    assert np.all(rig.mechanism.inverse(track.pose).reachable)
    speed = np.abs(np.diff(track.lengths_mm, axis=0)) / GRID_S
    vmax = min(a.max_speed_mm_s for a in rig.actuators) * RANDOM_SPEED_MARGIN
    assert speed.max() <= vmax * (1 + 1e-6)
    assert speed.max() > 0.5 * vmax  # it does use the legs' speed
    # it starts at rest at the workspace centre, where the emulated bench starts
    lo = np.array([v[0] for v in ws_values(rig)])
    hi = np.array([v[1] for v in ws_values(rig)])
    free = np.array([c.independent for c in rig.mechanism.pose_coordinates])
    np.testing.assert_allclose(track.pose[0][free], (0.5 * (lo + hi))[free], atol=1e-9)
    assert speed[0].max() < 0.01 * vmax
    # and goes far outside the workspace box in at least one coordinate
    outside = [np.ptp(track.pose[:, k]) > 1.2 * np.ptp(box) for k, box in enumerate(ws_values(rig)) if free[k]]
    assert any(outside)


def test_planar_track_never_crosses_a_singularity_and_stays_off_them():
    """The sign of det J (the assembly mode) is the start's all along, and |∂γ/∂ρ| from a
    finite-difference Jacobian of the inverse kinematics stays below the 6 °/mm limit."""
    rig = resolve_rig("planar_3rpr_paper")
    track = calibration_trajectory(rig, 60.0, 1)
    pose = track.pose[::4]
    h = 1e-5
    jac = np.empty((len(pose), 3, 3))
    for k in range(3):
        step = np.zeros(3)
        step[k] = h
        jac[:, :, k] = (rig.mechanism.inverse(pose + step).actuators - rig.mechanism.inverse(pose - step).actuators) / (2 * h)
    det = np.linalg.det(jac)
    assert np.all(np.sign(det) == np.sign(det[0]))
    dgamma = np.degrees(np.abs(np.linalg.inv(jac)[:, 2, :]).max(axis=1))
    assert dgamma.max() <= 6.0 * 1.01


def test_the_legs_turn_far_more_than_on_the_random_trajectory():
    rig = resolve_rig("planar_3rpr_paper")
    calib = _spread_deg(rig.mechanism.inverse(calibration_trajectory(rig, 60.0, 1).pose).rotations)
    rand = _spread_deg(rig.mechanism.inverse(random_trajectory(rig, 60.0, 1).pose).rotations)
    assert np.all(calib > 2.5 * rand), (calib, rand)


def test_planner_holds_still_where_no_move_is_safe():
    start = np.array([1.0, 2.0])

    def safe(q):
        return np.all(np.abs(q - start) < 1e-12, axis=1)

    t, pose = plan_moves(np.random.default_rng(0), start, start - 5, start + 5, safe=safe,
                         lengths=lambda q: q.copy(), features=lambda q: q[:, None, :], max_speed_mm_s=10.0,
                         duration_s=1.0, grid_s=0.01)
    assert len(t) == 101 and np.all(pose == start)


def test_planner_moves_are_straight_at_rest_at_the_waypoints_and_within_the_speed():
    """A free plane, lengths = the coordinates: each move follows the straight line between
    its waypoints and its fastest coordinate peaks at the speed asked for (the min-jerk blend's
    15/8 of the mean, with the planner's 5 % margin)."""
    t, pose = plan_moves(np.random.default_rng(1), np.zeros(2), -np.ones(2) * 20, np.ones(2) * 20,
                         safe=lambda q: np.ones(len(q), bool), lengths=lambda q: q.copy(),
                         features=lambda q: q[:, None, :], max_speed_mm_s=20.0, duration_s=30.0, grid_s=0.001)
    speed = np.abs(np.diff(pose, axis=0)) / 0.001
    assert speed.max() <= 20.0 and speed.max() > 20.0 / 1.05 * 0.99
    still = np.flatnonzero(np.all(speed == 0, axis=1))
    waypoints = pose[still[np.r_[True, np.diff(still) > 1]]]
    assert len(waypoints) >= 5
    # between two rests every pose lies on the segment joining them
    cross = []
    for i in range(len(still) - 1):
        seg = pose[still[i]:still[i + 1] + 1]
        if len(seg) > 2:
            a, b = seg[0], seg[-1]
            cross.append(np.abs(np.cross(seg - a, b - a)).max() / max(np.linalg.norm(b - a), 1e-12))
    assert max(cross) < 1e-9
