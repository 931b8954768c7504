"""LLS pose, eqs. (7)–(22): exactness, the paper's 3-D Moore-Penrose form, rank check, fusion."""


import numpy as np
import pytest

from hil.core.estimation.lls import STATUS_LLS_RANK, leg_geometry, lls_batch, lls_float
from hil.core.kinematics.planar_3rpr import inverse


def workspace_poses(rig, n=400, seed=0):
    rng = np.random.default_rng(seed)
    ws = rig.workspace
    poses = np.column_stack(
        [rng.uniform(*ws["x_mm"], n), rng.uniform(*ws["y_mm"], n), np.radians(rng.uniform(*ws["gamma_deg"], n))]
    )
    lengths = inverse(rig.mechanism, poses)[0]
    lim = rig.length_limits_mm()
    return poses[np.all((lengths >= lim[:, 0]) & (lengths <= lim[:, 1]), axis=1)]


def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])  # eq. (10)


def paper_lls(geom, gamma, phi, legs):
    """Eqs. (11)–(19)/(21)–(22) literally: stacked 3-D skew matrices, Moore-Penrose inverse."""
    R = np.array([[np.cos(gamma), -np.sin(gamma), 0], [np.sin(gamma), np.cos(gamma), 0], [0, 0, 1]])
    A, c = [], []
    for k in legs:
        r = np.array([np.cos(phi[k]), np.sin(phi[k]), 0.0])
        a = np.append(geom.base_joints_mm[k], 0.0)
        b = np.append(geom.platform_joints_mm[k], 0.0)
        A.append(skew(r))
        c.append(skew(r) @ (a - R @ b))
    A, c = np.vstack(A), np.concatenate(c)
    return np.linalg.pinv(A) @ c


LEG_SETS = [(0, 1), (0, 2), (1, 2), (0, 1, 2)]


@pytest.mark.parametrize("legs", LEG_SETS)
def test_noise_free_lls_recovers_the_pose_to_1e_9_mm(rig, legs):
    poses = workspace_poses(rig)
    _, phi, _ = inverse(rig.mechanism, poses)
    x, y, cond, status = lls_batch(rig.mechanism, poses[:, 2], phi, legs, 1e4)
    assert np.all(status == 0) and np.all(cond < 100)
    assert np.max(np.hypot(x - poses[:, 0], y - poses[:, 1])) < 1e-9


@pytest.mark.parametrize("legs", LEG_SETS)
def test_lls_equals_the_papers_stacked_3d_moore_penrose_solution(rig, legs):
    rng = np.random.default_rng(1)
    poses = workspace_poses(rig, 40)
    _, phi, _ = inverse(rig.mechanism, poses)
    phi_noisy = phi + rng.normal(0, np.radians(3), phi.shape)  # inconsistent lines: a real LS problem
    x, y, _, _ = lls_batch(rig.mechanism, poses[:, 2], phi_noisy, legs, 1e4)
    for i in range(len(poses)):
        ref = paper_lls(rig.mechanism, poses[i, 2], phi_noisy[i], legs)
        assert ref[2] == pytest.approx(0, abs=1e-9)
        np.testing.assert_allclose([x[i], y[i]], ref[:2], atol=1e-9)
        fx, fy, _, st = lls_float(
            leg_geometry(rig.mechanism._floats, legs), float(poses[i, 2]), [float(phi_noisy[i, k]) for k in legs], 1e4
        )
        np.testing.assert_allclose([fx, fy], [x[i], y[i]], rtol=0, atol=1e-9)


def test_parallel_legs_are_rank_deficient_and_give_no_pose(rig):
    phi = np.array([[0.4, 0.4, 0.4 + np.pi], [0.4, 0.4 + 1e-6, 1.0], [0.4, 1.2, 2.0]])
    gamma = np.array([0.3, 0.3, 0.3])
    x, y, cond, status = lls_batch(rig.mechanism, gamma, phi, (0, 1), 1e4)
    assert status.tolist() == [STATUS_LLS_RANK, STATUS_LLS_RANK, 0]
    assert np.isnan(x[:2]).all() and np.isnan(y[:2]).all() and np.isfinite(x[2])
    # Three legs that are all parallel (antiparallel counts too) are just as deficient.
    x3, _, _, s3 = lls_batch(rig.mechanism, gamma, phi, (0, 1, 2), 1e4)
    assert s3[0] == STATUS_LLS_RANK and np.isnan(x3[0])
    assert lls_float(leg_geometry(rig.mechanism._floats, (0, 1)), 0.3, [0.4, 0.4], 1e4)[3] == STATUS_LLS_RANK
    nan_in = lls_batch(rig.mechanism, np.array([np.nan]), phi[2:], (0, 1), 1e4)
    assert nan_in[3][0] == STATUS_LLS_RANK and np.isnan(nan_in[0][0])
    with pytest.raises(ValueError):
        lls_batch(rig.mechanism, gamma, phi, (1,), 1e4)


def test_monte_carlo_fusion_of_the_third_leg_lowers_position_error(rig):
    rng = np.random.default_rng(2)
    poses = np.repeat(workspace_poses(rig, 100), 50, axis=0)
    _, phi, _ = inverse(rig.mechanism, poses)
    sigma = np.radians(1.0)  # filtered-angle noise level of Section 3.2
    phi_n = phi + rng.normal(0, sigma, phi.shape)
    gamma_n = poses[:, 2] + rng.normal(0, sigma, len(poses))
    err = {}
    for legs in [(0, 2), (0, 1, 2)]:
        x, y, _, st = lls_batch(rig.mechanism, gamma_n, phi_n, legs, 1e4)
        assert np.all(st == 0)
        err[legs] = np.sqrt(np.mean((x - poses[:, 0]) ** 2 + (y - poses[:, 1]) ** 2))
    assert err[(0, 1, 2)] < 0.8 * err[(0, 2)], err


from hypothesis import assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from hil.core.kinematics.planar_3rpr import Planar3RPR  # noqa: E402


@settings(max_examples=150, deadline=None)
@given(
    base=st.lists(st.floats(-300, 300), min_size=6, max_size=6),
    plat=st.lists(st.floats(-80, 80), min_size=4, max_size=4),
    pose=st.tuples(st.floats(-200, 200), st.floats(-200, 200), st.floats(-3.1, 3.1)),
    legs=st.sampled_from(LEG_SETS),
)
def test_random_rigs_noise_free_lls_is_exact_or_flagged(base, plat, pose, legs):
    geom = Planar3RPR(np.reshape(base, (3, 2)), np.array([[0.0, 0.0], plat[:2], plat[2:]]))
    pose = np.array([pose])
    lengths, phi, _ = inverse(geom, pose)
    assume(lengths.min() > 1.0)
    x, y, cond, status = lls_batch(geom, pose[:, 2], phi, legs, 1e4)
    if status[0]:
        assert status[0] == STATUS_LLS_RANK and np.isnan(x[0]) and cond[0] > 1e4
    else:
        # Error bound from conditioning: 1e4 × rounding of mm-sized coordinates.
        assert np.hypot(x[0] - pose[0, 0], y[0] - pose[0, 1]) < 1e-9 * max(1.0, cond[0]) * (1 + np.abs(base).max())
