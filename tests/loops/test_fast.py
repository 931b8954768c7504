"""The C loop solver (firmware_proto/loops) equals the Python reference (hil.core.loops.closure)."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from hil.core.loops.closure import STATUS_CONVERGED, STATUS_NOT_FINITE, STATUS_SINGULAR
from hil.core.loops.fast import FastLoops
from hil.core.loops.model import compile_loops
from hil.core.rig import resolve_rig
from hil.core.loops.examples import rpr3_description, rpr3_model


@pytest.fixture(scope="module")
def rpr():
    return resolve_rig("planar_3rpr_paper").mechanism


def _trajectory(n=60):
    t = np.linspace(0, 3, n)
    return np.column_stack([212 + 25 * np.sin(t), 152 + 6 * np.cos(1.3 * t), np.radians(28 + 17 * np.sin(2 * t))])


def test_direct_along_a_trajectory_equals_the_reference(rpr):
    poses = _trajectory()
    lengths = rpr.inverse(poses).actuators
    model = rpr3_model(rpr.base_joints_mm, rpr.platform_joints_mm, poses[0] + np.array([2.0, 1.0, 0.02]))
    fast = FastLoops(model)
    q_ref = q_fast = model.initial
    for rho in lengths:
        ref, got = model.direct(rho, q_ref), fast.direct(rho, q_fast)
        assert got.status == ref.status == STATUS_CONVERGED
        assert got.iterations == ref.iterations
        assert np.abs(got.q - ref.q).max() < 1e-9
        assert got.rank == ref.rank == 6
        q_ref, q_fast = ref.q, got.q


def test_inverse_equals_the_reference(rpr):
    for pose in _trajectory(15):
        model = rpr3_model(rpr.base_joints_mm, rpr.platform_joints_mm, pose + np.array([-3.0, 2.0, -0.03]))
        c, s = np.cos(pose[2]), np.sin(pose[2])
        target = np.array([[c, -s, 0, pose[0]], [s, c, 0, pose[1]], [0, 0, 1, 0], [0, 0, 0, 1.0]])
        ref, got = model.inverse(target, model.initial), FastLoops(model).inverse(target, model.initial)
        assert got.status == ref.status == STATUS_CONVERGED
        assert np.abs(got.q - ref.q).max() < 1e-9


def test_singular_and_nan_are_flagged_like_the_reference(rpr):
    point = np.array([200.0, 150.0])
    base = np.asarray(rpr.base_joints_mm, dtype=float)
    d = point - base
    theta = np.arctan2(d[:, 1], d[:, 0])
    guess = [(theta[i] + 0.01, float(np.hypot(*d[i])) + 1.0, 0.3 - theta[i]) for i in range(3)]
    model = compile_loops(**rpr3_description(base, [[0.0, 0.0]] * 3, guess))
    got = FastLoops(model).direct(np.hypot(d[:, 0], d[:, 1]), model.initial)
    assert got.status & STATUS_SINGULAR and got.rank == 5
    model = rpr3_model(rpr.base_joints_mm, rpr.platform_joints_mm, _trajectory(1)[0])
    got = FastLoops(model).direct(np.array([np.nan, 200.0, 200.0]), model.initial)
    assert got.status == STATUS_NOT_FINITE


def test_threads_sharing_one_model_get_their_own_answers():
    # FastLoops keeps one set of buffers per model: two threads solving at once must not see
    # each other's samples
    mech = resolve_rig("tripod_gimbal").mechanism
    fast = FastLoops(mech.loops.model)
    home = mech.home_q
    offsets = np.linspace(-0.5, 0.5, 16)
    wanted = [mech.loops.model.direct(home[mech.loops.model.actuated] + d, home).q for d in offsets]

    def solve(d):
        return [fast.direct(home[mech.loops.model.actuated] + d, home).q for _ in range(200)]

    with ThreadPoolExecutor(4) as pool:
        for got, want in zip(pool.map(solve, offsets), wanted):
            np.testing.assert_allclose(np.array(got), np.broadcast_to(want, (200, len(want))), atol=1e-9)
