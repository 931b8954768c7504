"""Direct kinematics: IK→FK round trips, NR against all assembly modes, bad input."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from hil.core.kinematics.planar_3rpr import (
    Planar3RPR,
    forward_all,
    forward_all_batch,
    forward_nr,
    KinematicsError,
    forward_nr_float,
    inverse,
    length_errors,
    _nr_evaluate,
    sextic,
)
from hil.core.kinematics.interface import DK_INVALID_INPUT, DK_NOT_CONVERGED, DK_OK, DK_SINGULAR
from hil.core.rig import load_rig

PAPER = Path(__file__).resolve().parents[2] / "rigs" / "planar_3rpr_paper.toml"


@pytest.fixture(scope="module")
def rig():
    return load_rig(PAPER)


def workspace_grid(rig, n=(8, 4, 8)):
    ws = rig.workspace
    x, y, g = np.meshgrid(
        np.linspace(*ws["x_mm"], n[0]), np.linspace(*ws["y_mm"], n[1]), np.radians(np.linspace(*ws["gamma_deg"], n[2]))
    )
    poses = np.stack([x, y, g], -1).reshape(-1, 3)
    # Only the reachable part of the bounding box: every length within the actuator stroke.
    lengths = inverse(rig.mechanism, poses)[0]
    lim = rig.length_limits_mm()
    return poses[np.all((lengths >= lim[:, 0]) & (lengths <= lim[:, 1]), axis=1)]


def pose_distance(a, b):
    dg = (a[..., 2] - b[..., 2] + np.pi) % (2 * np.pi) - np.pi
    return np.maximum(np.hypot(a[..., 0] - b[..., 0], a[..., 1] - b[..., 1]), np.abs(dg) * 100.0)


def test_all_modes_recover_every_workspace_pose(rig):
    geom = rig.mechanism
    poses = workspace_grid(rig)
    lengths = inverse(geom, poses)[0]
    sols, res, count = forward_all_batch(geom, lengths)
    assert np.all(count >= 1) and np.all(count <= 6)
    dist = np.nanmin(pose_distance(sols, poses[:, None, :]), axis=1)
    assert np.max(dist) < 1e-7
    assert np.nanmax(res) < 1e-6
    # Every returned mode really closes the three loops (independent IK check).
    valid = ~np.isnan(sols[..., 0])
    np.testing.assert_array_less(length_errors(geom, sols[valid], np.repeat(lengths, 6, 0).reshape(-1, 6, 3)[valid]), 1e-6)


def test_nr_warm_started_round_trips_workspace_in_three_iterations(rig):
    geom = rig.mechanism
    poses = workspace_grid(rig)
    lengths = inverse(geom, poses)[0]
    guess = poses + np.array([0.7, -0.5, np.radians(0.3)])  # one sample's motion at ±40 mm/s, 57 Hz
    est, converged, iterations = forward_nr(geom, lengths, guess, iterations=3)
    assert np.all(iterations <= 3)
    # Three iterations converge except next to a singularity, where a second assembly
    # mode lies within a few mm and Newton's quadratic convergence is lost.
    sols = forward_all_batch(geom, lengths)[0]
    d = np.sort(pose_distance(sols, poses[:, None, :]), axis=1)
    near_singular = d[:, 1] < 5.0
    assert np.all(converged | near_singular) and converged.mean() > 0.95
    assert np.max(pose_distance(est[converged], poses[converged])) < 1e-4  # length tol 1e-6 mm, conditioning


def test_nr_and_all_modes_agree_where_nr_converges(rig):
    geom = rig.mechanism
    rng = np.random.default_rng(5)
    poses = workspace_grid(rig, (5, 3, 5))
    lengths = inverse(geom, poses)[0]
    # Arbitrary (cold) guesses: NR may converge to any mode, or not at all.
    guess = np.column_stack([rng.uniform(100, 300, len(poses)), rng.uniform(50, 250, len(poses)), rng.uniform(-3, 3, len(poses))])
    est, converged, _ = forward_nr(geom, lengths, guess, iterations=30)
    sols, _, _ = forward_all_batch(geom, lengths)
    assert converged.mean() > 0.5
    d = np.nanmin(pose_distance(sols[converged], est[converged][:, None, :]), axis=1)
    assert np.max(d) < 1e-4  # NR stops at 1e-6 mm length error


def test_float_and_array_nr_give_the_same_numbers(rig):
    geom = rig.mechanism
    poses = workspace_grid(rig, (3, 2, 3))
    lengths = inverse(geom, poses)[0]
    guess = poses + [3.0, -2.0, 0.05]
    for iters in (1, 3, 6):
        est, conv, steps = forward_nr(geom, lengths, guess, iterations=iters)
        batch = geom.forward_nr(lengths, guess, iters)
        for i in range(len(poses)):
            e, residual, status, s = forward_nr_float(geom, lengths[i], guess[i], iterations=iters)
            np.testing.assert_allclose(e, est[i], rtol=0, atol=1e-12)
            assert (status == DK_OK, s) == (bool(conv[i]), int(steps[i]))
            # the interface's one plain-float form carries the batch ForwardResult's fields
            assert (status, s) == (int(batch.status[i]), int(batch.iterations[i]))
            assert abs(residual - batch.residual[i]) < 1e-12


def test_sextic_vanishes_at_the_true_pose_and_w_squared_divides_exactly(rig):
    geom = rig.mechanism
    poses = workspace_grid(rig, (4, 2, 4))
    lengths = inverse(geom, poses)[0]
    p6, remainder = sextic(geom, lengths)
    assert np.max(remainder) < 1e-12
    t = np.tan(poses[:, 2] / 2)
    value = np.polynomial.polynomial.polyval(t, p6.T, tensor=False)
    assert np.max(np.abs(value) / np.max(np.abs(p6), axis=1)) < 1e-9


def test_nan_lengths_and_no_assembly_mode_give_no_pose(rig):
    geom = rig.mechanism
    assert forward_all(geom, [np.nan, 200.0, 200.0]) == []
    assert forward_all(geom, [10.0, 10.0, 10.0]) == []  # legs far too short to meet
    est, converged, _ = forward_nr(geom, [np.nan, 200.0, 200.0], [200, 150, 0.5])
    assert not converged
    nan_sample = forward_nr_float(geom, [np.nan, 200.0, 200.0], [200, 150, 0.5], 3)
    nan_batch = geom.forward_nr([np.nan, 200.0, 200.0], [200, 150, 0.5], 3)
    assert not nan_sample.converged and nan_sample.status == int(nan_batch.status) == DK_NOT_CONVERGED | DK_INVALID_INPUT


def test_singular_jacobian_stops_unconverged(rig):
    # Platform joints coincide with base joints (x=y=0 on a congruent rig at gamma=0)
    # make every leg length zero: the Jacobian is zero.
    geom = Planar3RPR(rig.mechanism.base_joints_mm, rig.mechanism.base_joints_mm - rig.mechanism.base_joints_mm[0])
    pose0 = np.array([40.0, 20.0, 0.0])
    est, converged, steps = forward_nr(geom, [5.0, 5.0, 5.0], pose0, iterations=3)
    assert not converged and steps == 0
    sample, batch = geom.forward_nr_float([5.0, 5.0, 5.0], pose0, 3), geom.forward_nr([5.0, 5.0, 5.0], pose0, 3)
    assert sample.status == int(batch.status) == DK_NOT_CONVERGED | DK_SINGULAR and sample.iterations == 0


triangles = st.lists(st.floats(-200, 200), min_size=6, max_size=6).map(lambda v: np.array(v).reshape(3, 2))


def _sides(tri):
    """Side lengths joint 1-2, 2-3, 3-1 (corresponding sides of base and platform)."""
    return np.linalg.norm(tri - np.roll(tri, -1, axis=0), axis=1)


def _non_degenerate(tri):
    d1, d2 = tri[1] - tri[0], tri[2] - tri[0]
    return abs(d1[0] * d2[1] - d1[1] * d2[0]) > 500.0


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    base=triangles.filter(_non_degenerate),
    plat=st.lists(st.floats(-60, 60), min_size=4, max_size=4).map(lambda v: np.array([[0, 0], v[:2], v[2:]])).filter(_non_degenerate),
    pose=st.tuples(st.floats(-100, 100), st.floats(-100, 100), st.floats(-3.1, 3.1)),
)
def test_random_rigs_all_modes_contain_the_generating_pose(base, plat, pose):
    # A platform congruent to the base is architecturally singular (with parallel legs it has a
    # continuum of modes, which forward_all reports as degenerate): a nearly congruent one makes
    # the sextic vanish to rounding, so the test keeps the two triangles apart by a millimetre.
    assume(np.max(np.abs(_sides(base) - _sides(plat))) > 1.0)
    geom = Planar3RPR(base, plat)
    pose = np.array(pose)
    lengths = inverse(geom, pose)[0]
    assume(lengths.min() > 5.0)
    # Away from singularities (where two modes merge into a double root).
    J = np.array(_nr_evaluate(geom._floats, *pose, lengths, np.cos, np.sin)[0], dtype=float)
    assume(abs(np.linalg.det(J)) > 1e-3 * np.prod(np.linalg.norm(J, axis=1)))
    sols = forward_all(geom, lengths)
    assert 1 <= len(sols) <= 6
    assert min(pose_distance(p, pose) for p, _ in sols) < 1e-5
    for p, r in sols:
        assert r < 1e-6 and length_errors(geom, p, lengths) < 1e-6


def test_congruent_platform_with_parallel_legs_is_reported_degenerate():
    # Base and platform congruent, all legs parallel and equal: the platform can
    # translate along a circle, so there are infinitely many assembly modes.
    tri = np.array([[0.0, 0.0], [18.0, 0.0], [0.0, 28.0]])
    geom = Planar3RPR(tri, tri)
    lengths = inverse(geom, [0.0, 50.0, 0.0])[0]
    with pytest.raises(KinematicsError, match="infinitely many"):
        forward_all(geom, lengths)
    assert forward_all_batch(geom, lengths[None])[2][0] == -1


def _brute_force_mode_gammas(geom, lengths, n_grid=200_000):
    """Independent search for assembly modes: sweep gamma, place the platform from legs 1
    and 2 (circle intersection, both branches) and find sign changes of leg 3's error.
    It can miss modes next to the branch ends, never invent one."""
    a, b = geom.base_joints_mm, geom.platform_joints_mm
    g = np.linspace(-np.pi, np.pi, n_grid, endpoint=False)
    c, s = np.cos(g), np.sin(g)
    # p = c1 + u with |u| = rho1, c1 = a1 − R b1; p + R b2 − a2 = u + (c1 − c2): |.| = rho2
    c1 = np.stack([a[0, 0] - (c * b[0, 0] - s * b[0, 1]), a[0, 1] - (s * b[0, 0] + c * b[0, 1])], -1)
    c2 = np.stack([a[1, 0] - (c * b[1, 0] - s * b[1, 1]), a[1, 1] - (s * b[1, 0] + c * b[1, 1])], -1)
    d = c2 - c1
    dist = np.linalg.norm(d, axis=1)
    along = (lengths[0] ** 2 - lengths[1] ** 2 + dist**2) / (2 * dist)
    h2 = lengths[0] ** 2 - along**2
    found = []
    for sign in (1.0, -1.0):
        h = np.sqrt(np.where(h2 >= 0, h2, np.nan))
        e = d / dist[:, None]
        p = c1 + e * along[:, None] + sign * np.stack([-e[:, 1], e[:, 0]], -1) * h[:, None]
        v = p + np.stack([c * b[2, 0] - s * b[2, 1], s * b[2, 0] + c * b[2, 1]], -1) - a[2]
        f = np.linalg.norm(v, axis=1) - lengths[2]
        f_next = np.roll(f, -1)
        change = np.isfinite(f) & np.isfinite(f_next) & (np.sign(f) != np.sign(f_next)) & (f != 0)
        found.extend(g[change].tolist())
    return found, 2 * np.pi / n_grid


@pytest.mark.parametrize("seed", range(6))
def test_all_modes_contain_every_mode_of_a_brute_force_sweep(rig, seed):
    rng = np.random.default_rng(seed)
    geoms = [rig.mechanism, Planar3RPR(rng.uniform(-200, 200, (3, 2)), np.vstack([[0, 0], rng.uniform(-80, 80, (2, 2))]))]
    for geom in geoms:
        for _ in range(4):
            if geom is rig.mechanism:
                lengths = rng.uniform(168, 268, 3)
            else:
                pose = np.array([rng.uniform(-100, 100), rng.uniform(-100, 100), rng.uniform(-np.pi, np.pi)])
                lengths = inverse(geom, pose)[0]
            sols = forward_all(geom, lengths)
            gammas, step = _brute_force_mode_gammas(geom, lengths)
            assert len(sols) >= len(gammas)
            for gam in gammas:  # every mode the sweep finds is among the solver's
                dg = [abs((p[2] - gam + np.pi) % (2 * np.pi) - np.pi) for p, _ in sols]
                assert min(dg) < 2 * step, (lengths, gam)
            for p, _ in sols:  # and every solver mode closes the loops
                assert length_errors(geom, p, lengths) < 1e-7


def test_a_rig_with_six_real_assembly_modes_gets_all_six():
    # Found by random search; the brute-force sweep confirms six distinct modes, two of
    # them near gamma = 180° where the half-angle parameter t = tan(gamma/2) is large.
    geom = Planar3RPR(
        np.array([[2.364, 90.093], [-71.168, 89.73], [-37.634, -15.335]]),
        np.array([[0.0, 0.0], [65.541, -18.16], [9.919, -94.488]]),
    )
    lengths = np.array([123.8459, 104.0766, 119.1291])
    sols = forward_all(geom, lengths)
    gammas, step = _brute_force_mode_gammas(geom, lengths)
    assert len(sols) == 6 == len(gammas)
    for (p, r), gam in zip(sols, sorted(gammas)):
        assert abs(p[2] - gam) < 2 * step and r < 1e-9
        assert length_errors(geom, p, lengths) < 1e-9
