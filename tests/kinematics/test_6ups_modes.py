"""Every assembly mode of the 6-6 platform (hil/core/kinematics/stewart_6ups_modes.py) against
independent checks: poses built first and their lengths computed by a per-leg loop, the
published 40-real-solution case (Dietmaier 1998), two independent start systems, and the
mirror symmetry of a platform whose base and platform are planar. Each test runs both forms of
the tracker (the numpy reference and the C fast form); test_6ups_modes_fast.py holds them equal."""

from __future__ import annotations

import numpy as np
import pytest

import hil.core.kinematics.stewart_6ups_modes as modes
from hil.core.kinematics.interface import DK_SINGULAR, rotation_rpy, rpy_of_rotation
from hil.core.kinematics.stewart_6ups import Stewart6UPS
from hil.core.rig import resolve_rig

# Dietmaier, "The Stewart-Gough platform of general geometry can have 40 real postures" (1998):
# base joints, platform joints (unit-free; here read as decimetres → mm ×100), leg lengths and
# the posture the lengths were taken from, as reproduced in Martyushev's fkSGP test data.
DIETMAIER_BASE = np.array([[0, 0, 0], [1.107915, 0, 0], [0.549094, 0.756063, 0], [0.735077, -0.223935, 0.525991],
                           [0.514188, -0.526063, -0.368418], [0.590473, 0.094733, -0.205018]]) * 100
DIETMAIER_PLATFORM = np.array([[0, 0, 0], [0.542805, 0, 0], [0.956919, -0.528915, 0], [0.665885, -0.353482, 1.402538],
                               [0.478359, 1.158742, 0.107672], [-0.137087, -0.235121, 0.353913]]) * 100
DIETMAIER_LENGTHS = np.array([1, 0.645275, 1.086284, 1.503439, 1.281933, 0.771071]) * 100
DIETMAIER_R = np.array([[-0.040450357031281, -0.932229494397471, 0.359599691867884],
                        [0.983337493748685, 0.026695523074364, 0.179818582009314],
                        [-0.177231887661606, 0.360881585597300, 0.915616371179918]])
DIETMAIER_T = np.array([0.955868038233880, -0.046995628998516, -0.290013283037649]) * 100

FORMS = ["reference", "fast"]


class Joints:
    """A 6-6 geometry with no checks of its own (Dietmaier's base has a joint at the U-joint's
    axis origin, which the 6-UPS kind refuses): the joints and a per-leg length loop."""

    def __init__(self, base, plat):
        self.base_joints_mm, self.platform_joints_mm = np.asarray(base, float), np.asarray(plat, float)

    def lengths(self, poses):
        return np.array([loop_lengths(self, p) for p in np.atleast_2d(poses)])


def loop_lengths(geom, pose):
    R = rotation_rpy(*pose[3:])
    return np.array([np.linalg.norm(pose[:3] + R @ geom.platform_joints_mm[k] - geom.base_joints_mm[k])
                     for k in range(6)])


def assert_every_mode_fits(geom, lengths, result, tol_mm=1e-8):
    assert result.pose.shape == (len(result.residual), 6)
    for pose, res in zip(result.pose, result.residual):
        err = np.max(np.abs(loop_lengths(geom, pose) - lengths))
        assert err < tol_mm
        assert res == pytest.approx(err, abs=1e-9)


def contains(result, pose, tol=1e-7):
    return len(result.pose) and np.min(np.max(np.abs(result.pose - pose), axis=1)) < tol


def same_set(a, b, tol=1e-7):
    return len(a) == len(b) and all(np.min(np.max(np.abs(b - p), axis=1)) < tol for p in a)


@pytest.fixture(scope="module", params=FORMS)
def dietmaier(request):
    geom = Joints(DIETMAIER_BASE, DIETMAIER_PLATFORM)
    return geom, [modes.forward_all(geom, DIETMAIER_LENGTHS, s, form=request.param)
                  for s in modes.shipped_start_systems()]


def test_the_leg_quadric_is_the_squared_length_error_at_a_unit_quaternion():
    # independent of the tracker: f_k(e, g) = |t + R p_k − b_k|² − L_k² when e·e = 1
    rng = np.random.default_rng(1)
    b, p = rng.normal(size=(6, 3)), rng.normal(size=(6, 3))
    pose = np.array([0.3, -0.2, 1.1, 0.3, -0.5, 1.2])
    lsq = rng.uniform(0.5, 2.0, 6)
    x = modes.study_of_pose(pose)
    np.testing.assert_allclose(modes.pose_of_study(x), pose, atol=1e-12)
    np.testing.assert_allclose(modes.pose_of_study(-3.0 * x), pose, atol=1e-12)  # a projective point
    A, S, c = modes._coefficients(b, p, lsq)
    e, g = x[:4], x[4:]
    f = 4 * g @ g + 4 * np.einsum("i,kij,j->k", g, A, e) + c * (e @ e) - np.einsum("i,kij,j->k", e, S, e)
    np.testing.assert_allclose(f, loop_lengths(Joints(b, p), pose) ** 2 - lsq, atol=1e-12)
    assert abs(e @ g) < 1e-15  # Study's quadric


@pytest.mark.parametrize("index", [0, 1])
def test_each_shipped_start_system_has_40_distinct_regular_solutions(index):
    s = modes.shipped_start_systems()[index]
    seg = modes._Segment.between(s.params, s.params, s.chart)
    F, J, _ = modes._system(seg, s.solutions, np.zeros(len(s.solutions)))
    assert s.solutions.shape == (40, 8)
    assert np.abs(F).max() < 1e-10
    assert np.linalg.cond(J).max() < 1e6
    dist = np.linalg.norm(s.solutions[:, None] - s.solutions[None], axis=-1) + np.eye(40)
    assert dist.min() > 1e-3


def test_the_two_start_systems_are_independent():
    a, b = modes.shipped_start_systems()
    assert np.abs(a.base - b.base).min() > 0 and np.abs(a.chart - b.chart).min() > 0


def test_dietmaier_case_has_40_real_modes_from_either_start_system(dietmaier):
    geom, results = dietmaier
    truth = np.concatenate([DIETMAIER_T, rpy_of_rotation(DIETMAIER_R)])
    for r in results:
        assert len(r.pose) == 40 and r.n_complex == 0 and r.failed_paths == 0 and r.warnings == ()
        assert np.all(r.status == 0)
        # the published posture, to its six printed digits
        assert contains(r, truth, tol=1e-4)
        assert_every_mode_fits(geom, DIETMAIER_LENGTHS, r)
    assert same_set(results[0].pose, results[1].pose)


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("seed", [5, 8])
def test_random_geometry_built_from_a_known_pose(seed, form):
    rng = np.random.default_rng(seed)
    geom = Joints(rng.normal(size=(6, 3)) * 100, rng.normal(size=(6, 3)) * 60)
    pose = np.concatenate([rng.normal(size=3) * 50 + [0, 0, 150], rng.uniform(-0.6, 0.6, 3)])
    lengths = loop_lengths(geom, pose)
    results = [modes.forward_all(geom, lengths, s, form=form) for s in modes.shipped_start_systems()]
    for r in results:
        assert contains(r, pose)
        assert_every_mode_fits(geom, lengths, r)
        # every path accounted for: real modes + complex solutions (conjugate pairs) = 40
        assert len(r.pose) + r.n_complex + r.at_infinity == 40 and r.failed_paths == 0
        assert r.n_complex % 2 == 0
    assert same_set(results[0].pose, results[1].pose)


@pytest.mark.parametrize("form", FORMS)
def test_the_bench_rig_modes_come_in_mirror_pairs_through_the_base_plane(form):
    # base and platform joints planar (z = 0): reflecting the platform through the base plane
    # keeps every length, (t, R) → (S t, S R S), S = diag(1, 1, −1); a semi-regular hexapod has
    # fewer than 40 finite solutions, the other paths end on the exceptional set
    rig = resolve_rig("stewart_6ups_bench")
    mech = rig.mechanism
    pose = mech.sample_workspace(np.random.default_rng(3), 1, rig.workspace)[0]
    lengths = mech.lengths(pose)
    r = modes.forward_all(mech, lengths, form=form)
    assert contains(r, pose) and r.warnings == ()
    assert len(r.pose) + r.n_complex + r.at_infinity == 40 and r.at_infinity > 0
    assert_every_mode_fits(mech, lengths, r)
    S = np.diag([1.0, 1.0, -1.0])
    for p in r.pose:
        R = S @ rotation_rpy(*p[3:]) @ S
        assert contains(r, np.concatenate([S @ p[:3], rpy_of_rotation(R)]), tol=1e-6)


@pytest.mark.parametrize("form", FORMS)
def test_lengths_no_pose_can_assemble_give_an_empty_list(form):
    mech = Stewart6UPS.semi_regular()
    for lengths in ([10.0] * 6, [1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 10.0]):
        r = modes.forward_all(mech, np.array(lengths), form=form)
        assert r.pose.shape == (0, 6) and r.failed_paths == 0
        assert r.n_complex + r.at_infinity == 40


def test_nan_or_non_positive_lengths_give_an_empty_list_with_a_warning():
    mech = Stewart6UPS.semi_regular()
    for bad in (np.nan, -5.0, 0.0):
        r = modes.forward_all(mech, np.array([200.0] * 5 + [bad]))
        assert len(r.pose) == 0 and r.warnings
    with pytest.raises(ValueError, match="6 lengths"):
        modes.forward_all(mech, np.full(5, 200.0))


@pytest.mark.parametrize("form", FORMS)
def test_paths_that_do_not_finish_are_reported_never_dropped(monkeypatch, form):
    # a tracker given too few iterations: every unfinished path is re-tracked, then reported
    name = "_track" if form == "reference" else "_track_fast"
    track = getattr(modes, name)
    monkeypatch.setattr(modes, name, lambda *a, **k: track(*a, **{**k, "max_iterations": 3}))
    rng = np.random.default_rng(5)
    geom = Joints(rng.normal(size=(6, 3)) * 100, rng.normal(size=(6, 3)) * 60)
    r = modes.forward_all(geom, loop_lengths(geom, np.array([0, 0, 150, 0.1, 0.2, 0.3])), form=form)
    assert r.failed_paths > 0 and r.retracked >= r.failed_paths
    assert any("modes may be missing" in w for w in r.warnings)


@pytest.mark.parametrize("form", FORMS)
def test_a_mode_at_a_singular_pose_is_flagged(form):
    # the platform in the base plane, legs horizontal: the pose is singular (z is not held to
    # first order) and two modes (z → ±0) meet there
    mech = Stewart6UPS.semi_regular()
    pose = np.array([3.0, -2.0, 0.0, 0.0, 0.0, 0.2])
    r = modes.forward_all(mech, mech.lengths(pose), form=form)
    near = np.max(np.abs(r.pose - pose), axis=1) < 1e-3
    assert near.any() and np.all(r.status[near] & DK_SINGULAR)
    assert any("singular" in w for w in r.warnings)
