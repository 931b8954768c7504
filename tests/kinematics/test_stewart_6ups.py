"""6-UPS kinematics against independent computations: per-leg numpy loops, central finite
differences, round trips through the exact body angles, and degenerate geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.core.kinematics.interface import (
    DK_AMBIGUOUS,
    DK_INCONSISTENT,
    DK_INVALID_INPUT,
    DK_NOT_CONVERGED,
    DK_SINGULAR,
    Mechanism,
    rotation_rpy,
)
from hil.core.kinematics.stewart_6ups import (
    Stewart6UPS,
    _ArrayOps,
    _FloatOps,
    _nr_system,
    _nr_system_float,
    _rpy_terms,
    _solve6,
    _solve6_float,
)

GEOM = Stewart6UPS.semi_regular(150.0, 100.0, 30.0, 20.0)


def random_poses(rng, n, spread=1.0):
    return np.column_stack([
        rng.uniform(-25, 25, (n, 2)) * spread, 200 + rng.uniform(-25, 25, n) * spread,
        np.radians(rng.uniform(-12, 12, (n, 3))) * spread,
    ])


def loop_lengths(geom, pose):
    """Per-leg, per-pose numpy: |t + R p_k − b_k|."""
    out = np.empty(6)
    R = rotation_rpy(*pose[3:])
    for k in range(6):
        out[k] = np.linalg.norm(pose[:3] + R @ geom.platform_joints_mm[k] - geom.base_joints_mm[k])
    return out


def test_is_a_mechanism_with_the_declared_coordinates():
    assert isinstance(GEOM, Mechanism)
    assert [c.edge_name for c in GEOM.pose_coordinates] == ["x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg"]
    assert [b.name for b in GEOM.bodies] == [f"leg{k}" for k in range(1, 7)] + ["platform"]
    assert GEOM.capabilities == {"forward_orientation", "forward_all"}
    # forward_all is the homotopy of stewart_6ups_modes: the true pose is among the modes
    pose = np.array([5.0, -3.0, 210.0, 0.05, -0.04, 0.1])
    modes = GEOM.forward_all(loop_lengths(GEOM, pose))
    assert np.min(np.abs(modes.pose - pose).max(axis=1)) < 1e-6


def test_rotation_terms_equal_the_interface_convention():
    rng = np.random.default_rng(3)
    a = rng.uniform(-3, 3, (50, 3))
    R = np.stack(_rpy_terms(a[:, 0], a[:, 1], a[:, 2], _ArrayOps), -1).reshape(50, 3, 3)
    assert np.allclose(R, rotation_rpy(a[:, 0], a[:, 1], a[:, 2]), atol=1e-15)


def test_inverse_equals_a_per_leg_loop_and_its_rotations_are_proper():
    rng = np.random.default_rng(0)
    poses = random_poses(rng, 9000)  # more than one block
    inv = GEOM.inverse(poses.reshape(3, 3000, 6))
    L = inv.actuators.reshape(-1, 6)
    for i in rng.choice(len(poses), 40, replace=False):
        assert np.allclose(L[i], loop_lengths(GEOM, poses[i]), rtol=0, atol=1e-10)
    rot = inv.rotations.reshape(-1, 7, 3, 3)
    assert np.allclose(rot @ np.swapaxes(rot, -1, -2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(rot), 1.0)
    d = inv.platform_joints_mm.reshape(-1, 6, 3) - GEOM.base_joints_mm
    assert np.allclose(rot[:, :6, :, 0], d / L[..., None])  # the leg x axis is the leg
    # The leg's y axis is the U joint's second axis: perpendicular to the first.
    assert np.allclose(np.einsum("nki,ki->nk", rot[:, :6, :, 1], GEOM.u_axes), 0, atol=1e-12)
    assert np.allclose(GEOM.lengths(poses), L)
    assert inv.reachable.all()


def test_body_angles_rebuild_the_leg_rotations():
    """R_k = R0_k Rz(u1) Ry(u2), written out with independent elementary rotations."""
    rng = np.random.default_rng(1)
    pose = random_poses(rng, 20)
    ang = GEOM.body_angles(pose)
    rot = GEOM.inverse(pose).rotations
    for k in range(6):
        u1, u2 = ang[:, 2 * k], ang[:, 2 * k + 1]
        Rz = rotation_rpy(0 * u1, 0 * u1, u1)
        Ry = rotation_rpy(0 * u2, u2, 0 * u2)
        assert np.allclose(GEOM._frames[k] @ Rz @ Ry, rot[:, k], atol=1e-12)
    assert np.allclose(ang[:, 12:], pose[:, 3:5])


def test_jacobian_matches_central_differences():
    rng = np.random.default_rng(2)
    for pose in random_poses(rng, 5):
        J = GEOM.jacobian(pose)
        num = np.column_stack([(GEOM.lengths(pose + h * e) - GEOM.lengths(pose - h * e)) / (2 * h)
                               for e, h in zip(np.eye(6), [1e-4] * 3 + [1e-6] * 3)])
        assert np.allclose(J, num, atol=1e-5)


def test_body_motion_matches_finite_differences_of_the_rotations():
    """ω from (R(t+h) − R(t−h))/2h · Rᵀ, α from central differences of that ω, along a
    smooth pose path; the U joint's spin included."""
    rng = np.random.default_rng(4)
    p0, a, f = random_poses(rng, 1)[0], rng.uniform(-1, 1, 6) * [20, 20, 15, 0.1, 0.1, 0.1], rng.uniform(0.5, 2, 6)

    def path(t):
        return p0 + a * np.sin(f * t), a * f * np.cos(f * t), -a * f * f * np.sin(f * t)

    def omega_fd(t, h=1e-6):
        R1 = GEOM.inverse(path(t + h)[0]).rotations
        R0 = GEOM.inverse(path(t - h)[0]).rotations
        W = (R1 - R0) / (2 * h) @ np.swapaxes(GEOM.inverse(path(t)[0]).rotations, -1, -2)
        return np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], -1)

    t = 0.37
    m = GEOM.body_motion(*path(t))
    assert np.allclose(m.angular_velocity, omega_fd(t), atol=1e-6)
    h = 1e-4
    alpha = (GEOM.body_motion(*path(t + h)).angular_velocity - GEOM.body_motion(*path(t - h)).angular_velocity) / (2 * h)
    assert np.allclose(m.angular_acceleration, alpha, atol=1e-6)
    # The U joint: every leg's ω lies in the span of its first axis and its y axis.
    n = np.cross(GEOM.u_axes, m.rotations[:6, :, 1])
    assert np.allclose(np.sum(m.angular_velocity[:6] * n, -1), 0, atol=1e-12)
    # A point on the platform and on a leg: velocity and acceleration by differences.
    for body, point in ((6, np.array([10.0, -20.0, 5.0])), (2, np.array([80.0, 3.0, -4.0]))):
        pos, vel, acc = GEOM.point_motion(*path(t), body, point)
        v_fd = (GEOM.point_motion(*path(t + h), body, point)[0] - GEOM.point_motion(*path(t - h), body, point)[0]) / (2 * h)
        a_fd = (GEOM.point_motion(*path(t + h), body, point)[1] - GEOM.point_motion(*path(t - h), body, point)[1]) / (2 * h)
        assert np.allclose(vel, v_fd, atol=1e-5) and np.allclose(acc, a_fd, atol=1e-4)


def test_nr_recovers_poses_from_their_lengths_in_three_warm_started_iterations():
    rng = np.random.default_rng(5)
    poses = random_poses(rng, 10000)
    guess = poses + rng.uniform(-1, 1, poses.shape) * [0.8, 0.8, 0.8, 0.005, 0.005, 0.005]
    r = GEOM.forward_nr(GEOM.lengths(poses), guess, 3)
    assert (r.status == 0).all() and (r.iterations <= 3).all()
    assert np.abs(r.pose - poses).max() < 1e-6 and r.residual.max() < 1e-6
    assert np.allclose(GEOM.lengths(r.pose), GEOM.lengths(poses), atol=1e-6)


def test_streaming_nr_equals_the_batch_form():
    rng = np.random.default_rng(6)
    poses = random_poses(rng, 30)
    guess = poses + rng.normal(0, 2, poses.shape) * [1, 1, 1, 0.01, 0.01, 0.01]
    L = GEOM.lengths(poses)
    for it in (1, 3):
        b = GEOM.forward_nr(L, guess, it)
        for i in range(len(poses)):
            pose, res, status, steps = GEOM.forward_nr_float(L[i], guess[i], it)
            assert status == b.status[i] and steps == b.iterations[i]
            assert np.allclose(pose, b.pose[i], atol=1e-9, rtol=0) and math.isclose(res, b.residual[i], abs_tol=1e-9)


def test_nr_flags_invalid_input_and_never_propagates_nan():
    poses = random_poses(np.random.default_rng(7), 4)
    L = GEOM.lengths(poses)
    L[1, 2] = np.nan
    L[2, 0] = -5.0
    guess = poses.copy()
    guess[3, 4] = np.nan
    r = GEOM.forward_nr(L, guess)
    assert list(r.status) == [0, DK_INVALID_INPUT, DK_INVALID_INPUT, DK_INVALID_INPUT]
    assert np.isnan(r.pose[1:]).all() and np.isfinite(r.pose[0]).all()
    for i in (1, 2, 3):
        assert GEOM.forward_nr_float(L[i], guess[i])[2] == DK_INVALID_INPUT
    far = GEOM.forward_nr(L[0], poses[0] + [30, 0, 0, 0, 0, 0.5], iterations=1)
    assert far.status == DK_NOT_CONVERGED and far.residual > 1e-6


def test_architecturally_singular_geometry_is_flagged():
    """Similar hexagons inscribed in circles (joints on a conic, related by a similarity)
    are singular at every pose (Karger's architecture singularity)."""
    base = GEOM.base_joints_mm
    sim = Stewart6UPS(base, base * (100 / 150))
    poses = random_poses(np.random.default_rng(8), 5)
    assert sim.singularity(poses).max() < 1e-9
    assert 0.05 < GEOM.singularity(poses).min() <= 1
    r = sim.forward_nr(sim.lengths(poses), poses + [1, 0, 0, 0, 0, 0.01])
    assert (r.status & DK_SINGULAR).all() and np.isnan(r.pose).all()
    assert np.isnan(GEOM.singularity([np.nan] * 6))


@pytest.mark.parametrize("legs", [None, (0, 1), (2, 5), (1, 2, 4), (0, 2, 3, 5), (0, 1, 2, 3, 4)])
def test_orientation_dk_recovers_poses_from_exact_body_angles(legs):
    rng = np.random.default_rng(9)
    poses = random_poses(rng, 5000)
    # Two legs fit two yaws: the guess (here one sample's yaw change away) picks the pose, flagged.
    r = GEOM.forward_orientation(GEOM.body_angles(poses), legs, yaw_guess=poses[:, 5] + rng.normal(0, 0.02, 5000))
    assert (r.status == (DK_AMBIGUOUS if legs is not None and len(legs) == 2 else 0)).all()
    assert np.abs(r.pose - poses).max() < 1e-8 and r.residual.max() < 1e-8


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=6, max_size=6), st.integers(0, 62))
def test_streaming_orientation_dk_equals_the_batch_form(u, subset_bits):
    pose = np.array([25 * u[0], 25 * u[1], 200 + 25 * u[2], 0.2 * u[3], 0.2 * u[4], 3 * u[5]])
    legs = tuple(k for k in range(6) if (subset_bits + 1) >> k & 1 == 0) or None
    if legs is not None and len(legs) < 2:
        legs = None
    ang = GEOM.body_angles(pose) + np.radians(0.5) * np.sin(np.arange(14.0) * 7 * u[0])
    b = GEOM.forward_orientation(ang, legs, yaw_guess=0.3)
    pose_f, res, status = GEOM.forward_orientation_float(ang, legs, yaw_guess=0.3)
    assert status == b.status
    assert np.allclose(pose_f, b.pose, atol=1e-8, rtol=0, equal_nan=True) and math.isclose(res, b.residual, abs_tol=1e-9)


def test_orientation_dk_under_angle_noise_is_small_and_unbiased():
    rng = np.random.default_rng(10)
    pose = random_poses(rng, 1)[0]
    n = 4000
    sigma = np.radians(0.1)
    ang = GEOM.body_angles(pose) + rng.normal(0, sigma, (n, 14))
    r = GEOM.forward_orientation(ang)
    assert (r.status == 0).all()
    err = r.pose - pose
    sd = err.std(axis=0)
    assert np.all(np.abs(err.mean(axis=0)) < 4 * sd / math.sqrt(n))  # unbiased at the 4-sigma level
    assert sd[:3].max() < 1.0 and sd[3:].max() < 3 * sigma  # mm, rad: the noise is not amplified much


def test_orientation_dk_flags_parallel_legs_nan_and_inconsistent_directions():
    base = GEOM.base_joints_mm
    pose = np.array([5.0, -3.0, 200.0, 0.05, -0.02, 0.1])
    # A pure translation of congruent hexagons: every leg has the same direction.
    par = Stewart6UPS(base, base)
    ang = par.body_angles(pose * [1, 1, 1, 0, 0, 0])
    assert par.forward_orientation(ang).status == DK_SINGULAR
    assert par.forward_orientation_float(ang)[2] == DK_SINGULAR
    ang = GEOM.body_angles(pose)
    bad = ang.copy()
    bad[3] = np.nan
    assert GEOM.forward_orientation(bad).status == DK_INVALID_INPUT
    assert GEOM.forward_orientation(bad, legs=(2, 4)).status == DK_AMBIGUOUS  # leg 2 not used; two legs fit two yaws
    assert np.isnan(GEOM.forward_orientation(bad).pose).all()
    assert GEOM.forward_orientation_float(bad)[2] == DK_INVALID_INPUT
    wrong = ang.copy()
    wrong[0] += 0.3  # leg 1 tilted 17° from where the geometry puts it
    r = GEOM.forward_orientation(wrong)
    assert r.status == DK_INCONSISTENT and r.residual > 20
    with pytest.raises(ValueError, match="legs"):
        GEOM.forward_orientation(ang, legs=(3,))


def test_workspace_samples_are_in_the_box_and_the_actuator_range():
    ws = {"x_mm": (-30, 30), "y_mm": (-30, 30), "z_mm": (170, 230), "roll_deg": (-10, 10), "pitch_deg": (-10, 10),
          "yaw_deg": (-15, 15)}
    lim = (190.0, 235.0)
    p = GEOM.sample_workspace(np.random.default_rng(11), 3000, ws, length_limits_mm=lim)
    assert p.shape == (3000, 6)
    L = np.array([loop_lengths(GEOM, q) for q in p[:200]])
    assert L.min() >= 190 and L.max() <= 235
    lo = np.array([v[0] for v in ws.values()])
    hi = np.array([v[1] for v in ws.values()])
    edge = np.concatenate([p[:, :3], np.degrees(p[:, 3:])], 1)
    assert np.all(edge >= lo) and np.all(edge <= hi)
    # Rejection really rejects: the box reaches lengths outside the limits.
    assert (GEOM.lengths(lo + (hi - lo) * np.random.default_rng(1).random((2000, 6)) * [1, 1, 1, 0, 0, 0]) > 235).any() \
        or (GEOM.lengths(np.column_stack([np.zeros((10, 2)), np.full(10, 170.0), np.zeros((10, 3))])) < 190).all()
    with pytest.raises(ValueError, match="actuator range"):
        GEOM.sample_workspace(np.random.default_rng(0), 10, ws, length_limits_mm=(10.0, 20.0))


class _Reader:
    def __init__(self, table):
        self.table = table

    def matrix(self, key, shape, *, required=True, limit_abs=math.inf, default=None):
        if key not in self.table:
            if required:
                self.fail(key, "missing (required)")
            return None
        return np.array(self.table[key], dtype=float).reshape(shape)

    def fail(self, key, problem):
        raise LookupError(f"mechanism.{key}: {problem}")


def test_from_table_builds_the_geometry_and_refuses_degenerate_joints():
    t = {"base_joints_mm": GEOM.base_joints_mm.tolist(), "platform_joints_mm": GEOM.platform_joints_mm.tolist()}
    assert Stewart6UPS.from_table(_Reader(t)) == GEOM
    axes = np.tile([1.0, 0.0, 0.0], (6, 1))
    assert np.allclose(Stewart6UPS.from_table(_Reader(dict(t, u_axis=axes.tolist()))).u_axes, axes)
    line = [[10.0 * k, 0.0, 0.0] for k in range(6)]
    with pytest.raises(LookupError, match=r"mechanism\.platform_joints_mm: all six joints are collinear"):
        Stewart6UPS.from_table(_Reader(dict(t, platform_joints_mm=line)))
    twin = GEOM.base_joints_mm.copy()
    twin[4] = twin[1]
    with pytest.raises(LookupError, match=r"mechanism\.base_joints_mm: joints 2 and 5 coincide"):
        Stewart6UPS.from_table(_Reader(dict(t, base_joints_mm=twin.tolist())))
    vertical = axes.copy()
    vertical[2] = [0, 0, 2.0]
    with pytest.raises(LookupError, match=r"mechanism\.u_axis: leg 3: a vertical first axis"):
        Stewart6UPS.from_table(_Reader(dict(t, u_axis=vertical.tolist())))


# --- fast forms against their references --------------------------------------------------


def _moving(rng, n):
    return (random_poses(rng, n), rng.normal(0, 1, (n, 6)) * [20, 20, 20, 0.3, 0.3, 0.3],
            rng.normal(0, 1, (n, 6)) * [200, 200, 200, 3, 3, 3])


@pytest.mark.parametrize("n", [1, 4, 5000])
def test_component_body_motion_equals_the_reference(n):
    pose, pd, pdd = _moving(np.random.default_rng(20 + n), n)
    fast, ref = GEOM.body_motion(pose, pd, pdd), GEOM.body_motion_reference(pose, pd, pdd)
    for f in ("rotations", "angular_velocity", "angular_acceleration"):
        np.testing.assert_allclose(getattr(fast, f), getattr(ref, f), rtol=0, atol=1e-12)
    one = GEOM.body_motion(pose[0], pd[0], pdd[0])  # one sample, no leading axis
    assert one.angular_acceleration.shape == (7, 3)
    np.testing.assert_allclose(one.angular_acceleration, ref.angular_acceleration[0], rtol=0, atol=1e-12)


def test_component_jacobian_equals_the_reference():
    pose = random_poses(np.random.default_rng(21), 5000).reshape(2, 2500, 6)
    np.testing.assert_allclose(GEOM.jacobian(pose), GEOM.jacobian_reference(pose), rtol=0, atol=1e-12)
    assert GEOM.jacobian(pose[0, 0]).shape == (6, 6)


def test_float_elimination_is_bit_equal_to_the_generic_one():
    rng = np.random.default_rng(22)
    for _ in range(300):
        a = rng.normal(size=(6, 6)) * rng.choice([1e-3, 1.0, 1e3], size=(6, 1))
        rows, f = [tuple(r) for r in a.tolist()], rng.normal(size=6).tolist()
        assert _solve6_float(rows, f) == _solve6(rows, f, _FloatOps)


@pytest.mark.parametrize("n", [1, 4, 64, 65, 5000])
def test_body_angles_and_small_block_inverse_equal_the_references(n):
    """Blocks of up to 64 samples write the rotations per component, longer ones by np.stack:
    the same numbers either way (against the per-leg loop's rotations)."""
    pose = random_poses(np.random.default_rng(30 + n), n)
    np.testing.assert_array_equal(GEOM.body_angles(pose), GEOM.body_angles_reference(pose))
    inv = GEOM.inverse(pose)
    for i in range(0, n, max(1, n // 7)):
        R = rotation_rpy(*pose[i, 3:])
        d = pose[i, :3] + GEOM.platform_joints_mm @ R.T - GEOM.base_joints_mm
        x = d / np.linalg.norm(d, axis=1, keepdims=True)
        y = np.cross(GEOM.u_axes, x)
        y /= np.linalg.norm(y, axis=1, keepdims=True)
        ref = np.stack([x, y, np.cross(x, y)], axis=-1)
        np.testing.assert_allclose(inv.rotations[i, :6], ref, rtol=0, atol=1e-13)
        np.testing.assert_allclose(inv.rotations[i, 6], R, rtol=0, atol=1e-15)
        np.testing.assert_allclose(inv.platform_joints_mm[i], d + GEOM.base_joints_mm, rtol=0, atol=1e-10)


def test_float_newton_system_is_bit_equal_to_the_generic_one():
    from_geom = GEOM._floats
    rng = np.random.default_rng(23)
    for pose in random_poses(rng, 50):
        q = (pose + rng.normal(0, 0.5, 6) * [1, 1, 1, 0.01, 0.01, 0.01]).tolist()
        rho = GEOM.lengths(pose).tolist()
        assert _nr_system_float(from_geom, q, rho, GEOM._char_mm) == _nr_system(from_geom, q, rho, GEOM._char_mm,
                                                                                _FloatOps)
