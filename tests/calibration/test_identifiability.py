"""Why `hil calibrate` cannot place the joints to 0.1 mm from a paper session (issue 15, item 7):
a potentiometer's zero error and its leg's joints shifted along the leg read alike, and only the
legs' turning separates them. Synthetic sessions with known truth (the potentiometer model
written out as in test_calibration.py), no emulator."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hil.core.calibration import calibrate
from hil.core.kinematics import planar_3rpr
from hil.core.rig import resolve_rig
from hil.core.trajectory import random_trajectory


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("planar_3rpr_paper")


def _truth(rig):
    nominal = rig.mechanism
    rng = np.random.default_rng(5)
    return dataclasses.replace(nominal, base_joints_mm=nominal.base_joints_mm + rng.normal(0, 1.0, (3, 2)),
                               platform_joints_mm=nominal.platform_joints_mm + rng.normal(0, 1.0, (3, 2)))


def _lmin(rig):
    return np.array([a.min_length_mm for a in rig.actuators])


def _wide_poses(rig, n=600):
    """Poses over everything the strokes reach around the paper's box, well off singularities:
    the legs turn by 30-60 degrees instead of the box's 11-17."""
    lo = np.array([120.0, 80.0, np.radians(-40.0)])
    hi = np.array([300.0, 260.0, np.radians(90.0)])
    p = np.random.default_rng(3).uniform(lo, hi, (20 * n, 3))
    lengths = planar_3rpr.inverse(rig.mechanism, p)[0]
    ok = np.all((lengths > 170.0) & (lengths < 266.0), axis=1)
    p = p[ok]
    p = p[rig.mechanism.singularity(p) > 0.15][:n]
    assert len(p) == n
    return p


def test_with_legs_turning_far_every_parameter_is_recovered_from_exact_lengths(rig):
    """Zeros free: exact recovery, so the model and the solver are right and the paper
    session's miss is a matter of information."""
    truth = _truth(rig)
    poses = _wide_poses(rig)
    offset, gain = np.array([0.2, -0.15, 0.25]), np.array([0.003, -0.002, 0.001])
    lengths = planar_3rpr.inverse(truth, poses)[0]
    measured = lengths + offset + gain * (lengths - _lmin(rig))
    cal = calibrate(rig.mechanism, poses, measured, _lmin(rig), backlash=False)
    np.testing.assert_allclose(cal.geometry.base_joints_mm, truth.base_joints_mm, atol=1e-4)
    np.testing.assert_allclose(cal.geometry.platform_joints_mm, truth.platform_joints_mm, atol=1e-4)
    np.testing.assert_allclose(cal.offset_mm, offset, atol=1e-4)


def test_in_the_papers_workspace_held_zeros_move_each_base_joint_along_its_leg(rig):
    """With the zeros held at 0 while the true ones are o_k, base joint k absorbs o_k along
    leg k (it moves about o_k away from the platform: the leg reads o_k longer) and barely
    across it."""
    truth = _truth(rig)
    poses = random_trajectory(rig, 14.0, 1).pose[::3]
    offset = np.array([0.2, -0.15, 0.25])
    lengths, _, platform = planar_3rpr.inverse(truth, poses)[:3]
    measured = lengths + offset
    cal = calibrate(rig.mechanism, poses, measured, _lmin(rig), fixed=("offset", "gain"), backlash=False)
    error = cal.geometry.base_joints_mm - truth.base_joints_mm
    legs = np.mean(np.asarray(platform)[..., :2] - truth.base_joints_mm[None], axis=0)
    u = legs / np.linalg.norm(legs, axis=1, keepdims=True)  # mean leg directions, base to platform
    along = np.sum(error * u, axis=1)
    across = np.abs(u[:, 0] * error[:, 1] - u[:, 1] * error[:, 0])
    np.testing.assert_allclose(along, -offset, atol=0.05)
    assert np.all(across < 0.5 * np.abs(along))
