"""The loop-closure kind (a mechanism described by its loop file) against the dedicated kinds:
the planar 3-RPR and the 3-RPS written as loop files (rigs/planar_3rpr_loops.toml,
rigs/rps3_loops.toml) agree with planar_3rpr / 3rps to 1e-9 mm in inverse and direct kinematics,
and the kind's per-rig declaration feeds the estimator configuration."""

from __future__ import annotations

import numpy as np
import pytest

from hil.core.estimation.config import EstimatorConfig, body_names
from hil.core.kinematics.interface import DK_OK, DK_SINGULAR
from hil.core.loops.examples import leg_guess
from hil.core.rig import resolve_rig

TOL_MM = 1e-9


@pytest.fixture(scope="module")
def rpr():
    return resolve_rig("planar_3rpr_paper").mechanism, resolve_rig("planar_3rpr_loops").mechanism


@pytest.fixture(scope="module")
def rps():
    return resolve_rig("rps3_bench").mechanism, resolve_rig("rps3_loops").mechanism


def _rpr_poses(n, seed):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(185, 240, n), rng.uniform(145, 160, n), np.radians(rng.uniform(10, 46, n))])


def _rps_poses(mech, n, seed):
    rng = np.random.default_rng(seed)
    free = np.column_stack([rng.uniform(210, 230, n), np.radians(rng.uniform(-15, 15, n)),
                            np.radians(rng.uniform(-15, 15, n))])
    return mech.complete_independent(free)


def test_planar_3rpr_loop_file_inverse_agrees_with_the_kind(rpr):
    kind, loops = rpr
    poses = _rpr_poses(25, 1)
    want, got = kind.inverse(poses), loops.inverse(poses)
    assert got.reachable.all()
    np.testing.assert_allclose(got.actuators, want.actuators, rtol=0, atol=TOL_MM)
    np.testing.assert_allclose(got.platform_joints_mm[..., :2], want.platform_joints_mm[..., :2], rtol=0, atol=TOL_MM)
    # the leg links' rotations are the kind's leg bodies'
    np.testing.assert_allclose(got.rotations, want.rotations, rtol=0, atol=1e-12)


def test_planar_3rpr_loop_file_direct_agrees_with_the_kind(rpr):
    kind, loops = rpr
    poses = _rpr_poses(25, 2)
    lengths = kind.inverse(poses).actuators
    guess = poses + np.array([4.0, -3.0, np.radians(3.0)])
    fr = loops.forward_nr(lengths, guess, iterations=20, tol_mm=1e-11)
    assert np.all(fr.status == DK_OK) and np.all(fr.iterations > 0)
    np.testing.assert_allclose(fr.pose[:, :2], poses[:, :2], rtol=0, atol=TOL_MM)
    # the angle times the platform's size (60 mm) is the joints' error in mm
    np.testing.assert_allclose(fr.pose[:, 2] * 60.0, poses[:, 2] * 60.0, rtol=0, atol=TOL_MM)


def test_rps3_loop_file_inverse_agrees_with_the_kind(rps):
    kind, loops = rps
    poses = _rps_poses(kind, 15, 3)
    want, got = kind.inverse(poses), loops.inverse(poses)
    assert got.reachable.all()
    np.testing.assert_allclose(got.actuators, want.actuators, rtol=0, atol=TOL_MM)
    np.testing.assert_allclose(got.platform_joints_mm, want.platform_joints_mm, rtol=0, atol=TOL_MM)


def test_rps3_loop_file_direct_agrees_with_the_kind(rps):
    kind, loops = rps
    poses = _rps_poses(kind, 15, 4)
    lengths = kind.inverse(poses).actuators
    guess = poses + np.array([0.5, -0.5, 3.0, 0.03, -0.03, 0.01])
    fr = loops.forward_nr(lengths, guess, iterations=20, tol_mm=1e-11)
    assert np.all(fr.status == DK_OK)
    np.testing.assert_allclose(fr.pose[:, :3], poses[:, :3], rtol=0, atol=TOL_MM)
    np.testing.assert_allclose(fr.pose[:, 3:] * 60.0, poses[:, 3:] * 60.0, rtol=0, atol=TOL_MM)


def test_a_pose_off_the_rps3_constraint_has_no_inverse(rps):
    kind, loops = rps
    pose = _rps_poses(kind, 1, 5)[0]
    pose[0] += 2.0  # x is not free on a 3-RPS
    assert not bool(loops.inverse(pose).reachable)


def test_direct_kinematics_at_a_singular_configuration_is_flagged(rpr):
    kind, loops = rpr
    # platform joint 1 where the three legs' lines meet (tests/kinematics/test_interface.py's
    # construction): rotation about it is free to first order
    a, b = kind.base_joints_mm, kind.platform_joints_mm
    d2, d3 = b[1] - b[0], b[2] - b[0]
    s = np.linalg.solve(np.column_stack([d2, -d3]), a[1] - a[2])
    singular = np.array([*(a[1] - s[0] * d2 - b[0]), 0.0])
    assert float(loops.singularity(singular)) < 1e-9
    lengths = kind.inverse(singular).actuators
    # warm-started on the branch of the legs' plane geometry, a little off
    q = np.ravel(leg_guess(a, b, singular)) + 0.01
    step = loops.solve_direct(lengths, q, iterations=30, tol_mm=1e-11)
    assert step.status & DK_SINGULAR and np.all(np.isnan(step.pose))


def test_warm_started_steps_follow_a_trajectory(rpr):
    kind, loops = rpr
    t = np.linspace(0, 1, 40)
    poses = np.column_stack([200 + 20 * t, 150 + 5 * np.sin(3 * t), np.radians(20 + 15 * t)])
    lengths = kind.inverse(poses).actuators
    q = loops.solve_inverse(poses[0]).q
    for pose, rho in zip(poses, lengths):
        step = loops.solve_direct(rho, q, iterations=10)
        assert step.status == DK_OK and step.iterations <= 4 and step.residual < 1e-10
        assert np.abs(step.pose[:2] - pose[:2]).max() < TOL_MM
        q = step.q


def test_the_estimator_configuration_reads_the_rigs_bodies():
    rig = resolve_rig("planar_3rpr_loops")
    config = EstimatorConfig.for_rig(rig)
    assert config.mechanism is rig.mechanism and config.kind == rig.mechanism.kind
    assert body_names(rig.mechanism) == ("leg1", "leg2", "leg3", "platform") == body_names(config.declaration)
    assert len(config.tau) == 4 and config.lls_leg_sets == ((1, 2, 3),)
    again = EstimatorConfig.from_toml(config.to_toml(), "<roundtrip>", rig)
    assert again == config and again.mechanism is rig.mechanism
