"""The loop-closure solver (eqs. 3-12 of the tripod paper) against closed-form kinematics."""

from __future__ import annotations

import numpy as np
import pytest

from hil.core.loops.closure import (STATUS_SINGULAR, elementary, generator, sheth_uicker)
from hil.core.loops.model import LoopError, compile_loops
from hil.core.rig import resolve_rig
from hil.core.loops.examples import leg_guess, rpr3_description, rpr3_model


@pytest.fixture(scope="module")
def rpr():
    return resolve_rig("planar_3rpr_paper").mechanism


def _poses(n, seed=3):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(185, 240, n), rng.uniform(145, 160, n), np.radians(rng.uniform(10, 46, n))])


def test_generators_are_the_derivatives_of_the_elementary_motions():
    for slot in ("a", "alpha", "b", "beta", "c", "gamma"):
        q, h = 0.37, 1e-6
        numeric = (elementary(slot, q + h) - elementary(slot, q - h)) / (2 * h)
        assert np.allclose(numeric, generator(slot) @ elementary(slot, q), atol=1e-8)


def test_sheth_uicker_order():
    m = sheth_uicker(a=1.0, alpha=0.3, b=2.0, beta=0.2, c=3.0, gamma=0.1)
    expected = np.eye(4)
    for slot, v in (("a", 1.0), ("alpha", 0.3), ("b", 2.0), ("beta", 0.2), ("c", 3.0), ("gamma", 0.1)):
        expected = expected @ elementary(slot, v)
    assert np.allclose(m, expected)
    assert np.allclose(np.linalg.inv(m)[:3, :3], m[:3, :3].T)


def test_direct_kinematics_agrees_with_the_dedicated_kind(rpr):
    poses = _poses(20)
    lengths = rpr.inverse(poses).actuators
    for pose, rho in zip(poses, lengths):
        start = pose + np.array([3.0, -2.0, np.radians(2.0)])  # a warm start off the solution
        model = rpr3_model(rpr.base_joints_mm, rpr.platform_joints_mm, start)
        result = model.direct(rho, model.initial)
        assert result.converged, result
        t = model.platform_transform(result.q)
        got = np.array([t[0, 3], t[1, 3], np.arctan2(t[1, 0], t[0, 0])])
        assert np.abs(got[:2] - pose[:2]).max() < 1e-9
        assert abs(got[2] - pose[2]) * 60.0 < 1e-9  # rad times the platform size, in mm
        assert result.rank == 6


def test_inverse_kinematics_agrees_with_the_dedicated_kind(rpr):
    poses = _poses(20, seed=5)
    lengths = rpr.inverse(poses).actuators
    for pose, rho in zip(poses, lengths):
        model = rpr3_model(rpr.base_joints_mm, rpr.platform_joints_mm, pose + np.array([-4.0, 3.0, np.radians(-3.0)]))
        c, s = np.cos(pose[2]), np.sin(pose[2])
        target = np.array([[c, -s, 0, pose[0]], [s, c, 0, pose[1]], [0, 0, 1, 0], [0, 0, 0, 1.0]])
        result = model.inverse(target, model.initial)
        assert result.converged
        assert np.abs(result.q[model.actuated] - rho).max() < 1e-9


def test_warm_start_along_a_trajectory_converges_in_few_iterations(rpr):
    t = np.linspace(0, 2, 200)
    poses = np.column_stack([212 + 20 * np.sin(t), 152 + 5 * np.cos(t), np.radians(28 + 15 * np.sin(2 * t))])
    lengths = rpr.inverse(poses).actuators
    model = rpr3_model(rpr.base_joints_mm, rpr.platform_joints_mm, poses[0])
    q = model.initial
    iterations = []
    for pose, rho in zip(poses, lengths):
        result = model.direct(rho, q)
        assert result.converged
        q = result.q
        tr = model.platform_transform(q)
        assert np.hypot(tr[0, 3] - pose[0], tr[1, 3] - pose[1]) < 1e-9
        iterations.append(result.iterations)
    assert max(iterations[1:]) <= 4  # Newton from the previous step: quadratic convergence


def test_a_singular_configuration_is_flagged(rpr):
    # platform joints that coincide: the legs are concurrent whatever the lengths, so the
    # platform's rotation about the common point is not determined by them (rank 5 of 6)
    point = np.array([200.0, 150.0])
    base = np.asarray(rpr.base_joints_mm, dtype=float)
    d = point - base
    theta = np.arctan2(d[:, 1], d[:, 0])
    guess = [(theta[i] + 0.01, float(np.hypot(*d[i])) + 1.0, 0.3 - theta[i]) for i in range(3)]
    model = compile_loops(**rpr3_description(base, [[0.0, 0.0]] * 3, guess))
    result = model.direct(np.hypot(d[:, 0], d[:, 1]), model.initial)
    assert result.status & STATUS_SINGULAR and not result.converged
    assert result.rank == 5


def test_nan_actuator_gives_a_flagged_result_not_a_solution(rpr):
    model = rpr3_model(rpr.base_joints_mm, rpr.platform_joints_mm, _poses(1)[0])
    result = model.direct(np.array([np.nan, 200.0, 200.0]), model.initial)
    assert not result.converged and not np.isfinite(result.residual)


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["circuits"].__setitem__(0, ["A1", "P1", "B1", "P2", "A2"]),
     "circuits[0]: not closed: pair 'P2' does not touch link 'platform', where 'B1' ends"),
    (lambda d: d["circuits"].__setitem__(1, ["A1", "P1", "B9"]), "circuits[1]: pair 'B9' is not defined"),
    (lambda d: d.__setitem__("actuated", ["P1", "P2"]),
     "actuated: 2 actuated variable(s) for a mechanism of mobility 3 (9 variables, 6 independent closure equations)"),
    (lambda d: d.__setitem__("actuated", ["P1", "P2", "Q3"]), "actuated: 'Q3': pair 'Q3' is not defined"),
    (lambda d: d["pairs"][0].__setitem__("between", ["base.A7", "lower1.A"]),
     "pairs[0] 'A1'.between: link 'base' has no element 'A7' (its elements: A1, A2, A3)"),
    (lambda d: d["pairs"][0].__setitem__("type", "helical"),
     "pairs[0] 'A1': type 'helical' is not one of revolute, prismatic, cylindrical, spherical, universal, planar, rigid"),
])
def test_bad_descriptions_name_the_item(rpr, edit, message):
    d = rpr3_description(rpr.base_joints_mm, rpr.platform_joints_mm, leg_guess(rpr.base_joints_mm, rpr.platform_joints_mm, _poses(1)[0]))
    edit(d)
    with pytest.raises(LoopError) as info:
        compile_loops(**d)
    assert str(info.value) == message
