"""The tripod gimbal's loop files (rigs/tripod_gimbal.toml, eq. 14; rigs/tripod_gimbal_eq15.toml,
eq. 15) against the tripod's closed-form inverse kinematics (hil.core.loops.examples.
tripod_inverse: each platform joint's horizontal distance from its cylinder's axis and its
height), the paper's counts, warm-started steps and the singular configuration."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hil.core.kinematics.interface import DK_OK, DK_SINGULAR, rotation_rpy
from hil.core.loops.examples import tripod_geometry, tripod_inverse
from hil.core.loops.fast import FastLoops
from hil.core.loops.motion import closure_condition
from hil.core.rig import resolve_rig

RIGS = {"tripod_gimbal": (100.0, 10.0, 50.0), "tripod_gimbal_eq15": (75.0, 7.5, 75.0)}


@pytest.fixture(scope="module", params=sorted(RIGS))
def tripod(request):
    rig = resolve_rig(request.param)
    return rig, tripod_geometry(*RIGS[request.param], -60.0)


def _joints(geometry, poses):
    rot = rotation_rpy(poses[:, 3], poses[:, 4], poses[:, 5])
    return np.einsum("nij,kj->nki", rot, geometry["platform"]) + poses[:, None, :3]


def test_the_papers_counts(tripod):
    rig, _ = tripod
    model = rig.mechanism.loops.model
    # n = 9 pairs (3 cylindrical, 3 prismatic, 3 spherical: 18 variables), L = 2 circuits, m = 6
    assert len(model.variable_names) == 18 and len(model.circuits) == 2
    assert model.mobility(rig.mechanism.home_q) == 6 == len(rig.mechanism.actuators)


def test_home_assembly_is_the_readings(tripod):
    rig, g = tripod
    mech = rig.mechanism
    l, _, s1 = RIGS[rig.source_path.rsplit("/", 1)[-1][:-5]]
    np.testing.assert_allclose(mech.home_pose, [0, 0, s1 + l / 2, 0, 0, 0], atol=1e-9)
    # s2 = sqrt(4 l² + l²/4) − 2 l (eqs. 14-15), given as the joint-to-joint length 2 l + s2
    s2 = np.sqrt(4 * l * l + l * l / 4) - 2 * l
    np.testing.assert_allclose(mech.home_q[mech.loops.model.actuated], [s1] * 3 + [2 * l + s2] * 3, atol=1e-9)


def test_inverse_agrees_with_the_closed_form(tripod):
    rig, g = tripod
    poses = rig.mechanism.sample_workspace(np.random.default_rng(11), 20, rig.workspace)
    ik = rig.mechanism.inverse(poses)
    assert ik.reachable.all()
    np.testing.assert_allclose(ik.actuators, tripod_inverse(g, _joints(g, poses)), rtol=0, atol=1e-9)
    np.testing.assert_allclose(ik.platform_joints_mm, _joints(g, poses), rtol=0, atol=1e-9)


def test_direct_kinematics_recovers_the_pose(tripod):
    rig, g = tripod
    poses = rig.mechanism.sample_workspace(np.random.default_rng(12), 10, rig.workspace)
    acts = tripod_inverse(g, _joints(g, poses))
    fr = rig.mechanism.forward_nr(acts, np.broadcast_to(rig.mechanism.home_pose, poses.shape), iterations=20,
                                  tol_mm=1e-11)
    assert np.all(fr.status == DK_OK) and np.all(fr.residual < 1e-10)
    np.testing.assert_allclose(fr.pose[:, :3], poses[:, :3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(fr.pose[:, 3:] * 100.0, poses[:, 3:] * 100.0, rtol=0, atol=1e-9)


def test_warm_started_drive_motion_converges_in_few_iterations(tripod):
    rig, g = tripod
    mech = rig.mechanism
    t = np.linspace(0.0, 2.0, 101)
    home = mech.home_pose
    poses = np.column_stack([np.zeros_like(t), np.zeros_like(t), home[2] + 5 * np.sin(np.pi * t),
                             np.radians(8 * np.sin(2 * np.pi * t)), np.radians(6 * np.cos(2 * np.pi * t) - 6),
                             np.zeros_like(t)])
    acts = tripod_inverse(g, _joints(g, poses))
    q = mech.home_q
    for pose, a in zip(poses, acts):
        step = mech.solve_direct(a, q, iterations=10)
        assert step.status == DK_OK and step.iterations <= 4 and step.residual < 1e-10
        np.testing.assert_allclose(step.pose[:3], pose[:3], atol=1e-9)
        q = step.q


def test_singular_configuration_is_flagged(tripod):
    rig, g = tripod
    mech = rig.mechanism
    # yawed until every platform joint lies on the radial line of its cylinder's axis: each leg's
    # horizontal line then passes through the platform centre and yaw is free to first order
    a, b = g["base"], g["platform"]
    turn = np.arctan2(a[0, 1], a[0, 0]) - np.arctan2(b[0, 1], b[0, 0])
    yaw = np.arctan2(np.sin(turn), np.cos(turn))
    pose = np.array([0.0, 0.0, mech.home_pose[2], 0.0, 0.0, yaw])
    assert float(mech.singularity(pose)) < 1e-9
    acts = tripod_inverse(g, _joints(g, pose[None]))[0]
    fr = mech.forward_nr(acts, pose + np.array([0.1, 0, 0, 0, 0, 0.05]), iterations=30)
    assert int(fr.status) & DK_SINGULAR and np.all(np.isnan(fr.pose))
    # a degree away it is solved
    near = pose + np.array([0, 0, 0, 0, 0, np.radians(1.0)])
    acts = tripod_inverse(g, _joints(g, near[None]))[0]
    fr = mech.forward_nr(acts, near, iterations=30, tol_mm=1e-10)
    assert int(fr.status) == DK_OK and abs(fr.pose[5] - near[5]) < 1e-9


def test_jacobian_and_body_rates_match_finite_differences(tripod):
    rig, _ = tripod
    mech = rig.mechanism
    poses = mech.sample_workspace(np.random.default_rng(13), 3, rig.workspace)
    rng = np.random.default_rng(4)
    h = 1e-6
    for pose in poses:
        jac = mech.jacobian(pose)
        for j in range(6):
            step = np.zeros(6)
            step[j] = h
            fd = (mech.inverse(pose + step).actuators - mech.inverse(pose - step).actuators) / (2 * h)
            np.testing.assert_allclose(jac[:, j], fd, atol=1e-6 * (1 + np.abs(fd).max()))
        rate = rng.normal(0, 1, 6) * np.array([5, 5, 5, 0.2, 0.2, 0.2])
        r0 = mech.inverse(pose).rotations
        rp, rm = mech.inverse(pose + h * rate).rotations, mech.inverse(pose - h * rate).rotations
        w = ((rp - rm) / (2 * h)) @ np.swapaxes(r0, -1, -2)
        omega = np.stack([w[..., 2, 1], w[..., 0, 2], w[..., 1, 0]], axis=-1)
        motion = mech.body_motion(pose, rate, np.zeros(6))
        np.testing.assert_allclose(motion.angular_velocity, omega, atol=1e-6)
        # at a constant pose rate a body's angular acceleration is its ω's change along the motion
        alpha = mech.body_motion(pose, rate, np.zeros(6)).angular_acceleration
        later = mech.body_motion(pose + h * rate, rate, np.zeros(6)).angular_velocity
        earlier = mech.body_motion(pose - h * rate, rate, np.zeros(6)).angular_velocity
        np.testing.assert_allclose(alpha, (later - earlier) / (2 * h), atol=1e-4)


def test_the_reference_form_gives_the_fast_forms_steps(tripod):
    rig, g = tripod
    fast = rig.mechanism
    reference = dataclasses.replace(fast, form="reference")
    assert reference.solver_form == "reference" and fast.solver_form == "fast"
    poses = fast.sample_workspace(np.random.default_rng(14), 4, rig.workspace)
    acts = tripod_inverse(g, _joints(g, poses))
    for a in acts:
        want, got = fast.solve_direct(a, fast.home_q), reference.solve_direct(a, fast.home_q)
        assert want.status == got.status == DK_OK and want.iterations == got.iterations
        np.testing.assert_allclose(got.pose, want.pose, atol=1e-9)
    a, b = g["base"], g["platform"]
    turn = np.arctan2(a[0, 1], a[0, 0]) - np.arctan2(b[0, 1], b[0, 0])
    pose = np.array([0.0, 0.0, fast.home_pose[2], 0.0, 0.0, np.arctan2(np.sin(turn), np.cos(turn))])
    singular = tripod_inverse(g, _joints(g, pose[None]))[0]
    near = fast.solve_inverse(pose + np.array([0, 0, 0, 0, 0, 0.02])).q
    assert reference.solve_direct(singular, near, iterations=30).status & DK_SINGULAR
    assert fast.solve_direct(singular, near, iterations=30).status & DK_SINGULAR


def test_the_solvers_condition_is_the_closures(tripod):
    # the singular check reads the solver's own condition of B: the reference's SVD is
    # closure_condition exactly, the C form's Cholesky-pivot estimate within a factor of 3
    rig, _ = tripod
    model = rig.mechanism.loops.model
    fast = FastLoops(model)
    for yaw_deg in (0.0, -30.0, -55.0):
        q = rig.mechanism.solve_inverse(np.array([0, 0, rig.mechanism.home_pose[2], 0, 0, np.radians(yaw_deg)])).q
        exact = closure_condition(model, q)
        reference = model.direct(q[model.actuated], q, max_iterations=0)
        estimate = fast.direct(q[model.actuated], q, max_iterations=0)
        assert abs(1.0 / reference.condition - exact) < 1e-9 * exact
        assert exact / 3 < 1.0 / estimate.condition < 3 * exact
