"""The plant of a kind with coupled coordinates: pose rates on the constraint, the actuator
forces of its affine model against the paper's Lagrangian, and saturation at the force limit."""

import dataclasses

import numpy as np
import pytest

from hil.core.dynamics.inverse import actuator_forces_lagrange
from hil.core.rig import resolve_rig
from hil.devices.emulator.plant import Plant
from hil.devices.emulator.plant_dynamics import (
    ForceLimit,
    affine_forces,
    coupled_pose_derivatives,
    saturate,
)


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("rps3_bench")


def _path(mech, t):
    """A smooth path of the independent coordinates (z, roll, pitch) and its full poses."""
    s = np.column_stack([220 + 4 * np.sin(1.3 * t), 0.2 * np.sin(0.9 * t + 0.3), 0.15 * np.cos(1.7 * t)])
    return s, mech.complete_independent(s)


def test_pose_rates_and_accelerations_on_the_constraint_match_finite_differences(rig):
    mech = rig.mechanism
    h = 1e-4
    t = np.array([0.4, 1.1, 2.5])
    _, p0 = _path(mech, t)
    _, pp = _path(mech, t + h)
    _, pm = _path(mech, t - h)
    L = [mech.lengths(p) for p in (pm, p0, pp)]
    ldot, lddot = (L[2] - L[0]) / (2 * h), (L[2] - 2 * L[1] + L[0]) / (h * h)
    rates, accs = coupled_pose_derivatives(mech, mech.lengths, p0, ldot, lddot)
    np.testing.assert_allclose(rates, (pp - pm) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(accs, (pp - 2 * p0 + pm) / (h * h), atol=2e-3)


def test_the_affine_force_model_is_the_papers_lagrangian_at_its_point(rig):
    mech = rig.mechanism
    limit = ForceLimit.of_rig(rig)
    h = 1e-4
    for t0 in (0.3, 1.7):
        t = np.array([t0 - h, t0, t0 + h])
        s, p = _path(mech, t)
        sd, sdd = (s[2] - s[0]) / (2 * h), (s[2] - 2 * s[1] + s[0]) / (h * h)
        L = mech.lengths(p)
        lddot = (L[2] - 2 * L[1] + L[0]) / (h * h)
        A, b = affine_forces(mech, limit, mech.lengths, p[1], (p[2] - p[0]) / (2 * h))
        want = actuator_forces_lagrange(mech, limit.masses_kg, s[1], sd, sdd, limit.gravity_mps2)
        np.testing.assert_allclose(A @ lddot + b, want, rtol=1e-4, atol=1e-5)


def test_saturation_holds_the_overloaded_actuators_at_the_limit_and_the_others_on_their_acceleration():
    rng = np.random.default_rng(1)
    for _ in range(100):
        M = rng.normal(size=(3, 3))
        A = M @ M.T + 3 * np.eye(3)  # a mass matrix: symmetric positive definite
        b = rng.normal(size=3) * 2
        wanted = rng.normal(size=3) * 3
        limit = 4.0
        a, F = saturate(A, b, wanted, limit)
        np.testing.assert_allclose(F, A @ a + b, atol=1e-12)
        held = ~np.isclose(a, wanted, rtol=0, atol=1e-12)
        assert np.all(np.abs(F) <= limit + 1e-9)
        np.testing.assert_allclose(np.abs(F[held]), limit, atol=1e-9)
        if np.all(np.abs(A @ wanted + b) <= limit):
            assert not held.any()


def _run(rig, limit_scale, seconds=1.0):
    mech = rig.mechanism
    if limit_scale is not None:
        mech = dataclasses.replace(mech, actuator_limit=mech.actuator_limit * limit_scale)
        rig = dataclasses.replace(rig, mechanism=mech)
    plant = Plant(rig, mech, np.random.default_rng(0))
    lo = [a.min_length_mm for a in rig.actuators]
    plant.set_targets([lo[0] + 90, lo[1] + 20, lo[2] + 50])  # a big, fast step: the controller at full speed
    states = [plant.step_many([0.005] * 4) for _ in range(int(seconds / 0.02))]
    return plant, states


def test_a_force_limit_below_the_need_saturates_and_the_legs_lag_a_plant_with_enough_force(rig):
    strong, s_states = _run(rig, None, seconds=3.0)
    weak, w_states = _run(rig, 1e-3, seconds=3.0)  # 75 mN: less than the platform's weight on each leg
    got = np.concatenate([s.force_got for s in w_states])
    needed = np.concatenate([s.force_needed for s in w_states])
    limit = weak.dynamics.model.limit
    assert np.all(np.abs(got) <= limit * (1 + 1e-9))
    assert np.abs(needed).max() > 10 * limit and weak.dynamics.saturated_substeps > 0
    # the unlimited plant never saturates: it reaches its targets, the weak one sags under gravity
    assert strong.dynamics.saturated_substeps == 0
    np.testing.assert_allclose(np.concatenate([s.force_got for s in s_states]),
                               np.concatenate([s.force_needed for s in s_states]))
    assert np.all(np.abs(strong.state.lengths_mm - strong.state.targets_mm) < 0.5)
    # leg 1 extends against the platform's weight: with too little force it falls short
    assert weak.state.lengths_mm[0] < strong.state.lengths_mm[0] - 1.0
    assert np.abs(weak.state.lengths_mm - weak.state.targets_mm).max() > 1.0


def test_a_plant_whose_limit_is_never_reached_moves_as_the_kinematic_plant(rig):
    limited, _ = _run(rig, None, seconds=0.4)
    mech = dataclasses.replace(rig.mechanism, actuator_limit=None)
    kinematic = Plant(dataclasses.replace(rig, mechanism=mech), mech, np.random.default_rng(0))
    assert kinematic.dynamics is None
    lo = [a.min_length_mm for a in rig.actuators]
    kinematic.set_targets([lo[0] + 90, lo[1] + 20, lo[2] + 50])
    for _ in range(20):
        kinematic.step_many([0.005] * 4)
    np.testing.assert_array_equal(kinematic.state.lengths_mm, limited.state.lengths_mm)
    np.testing.assert_allclose(kinematic.state.pose, limited.state.pose, atol=1e-9)
