"""The inverse dynamics (hil/core/dynamics) checked against independent computations: the two
formulations against each other (Lagrange on the paper's energies, virtual work on rigid
bodies), the power balance F·L̇ = d(T + P)/dt along the paper's trajectory, the static forces
as the potential's derivative through the direct kinematics, the paper's energy terms against
the rigid bodies' ½ m v² + ½ ωᵀ I ω, and the bodies' motion against differences in time."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil.core.dynamics.inverse import (
    DynamicsError,
    actuator_forces,
    actuator_forces_lagrange,
    check_masses,
    full_motion,
)
from hil.core.dynamics.trajectories import cone
from hil.core.rig import load_rig

ROOT = Path(__file__).resolve().parents[2]
RIGS = {name: load_rig(ROOT / "rigs" / f"{name}.toml") for name in ("rps3_bench", "rrs3_bench")}
CASE_I, CASE_II = (0.8, 0.3, 0.1), (0.1, 0.3, 0.5)


def _samples(rig, n, seed):
    rng = np.random.default_rng(seed)
    poses = rig.mechanism.sample_workspace(rng, n, rig.workspace)
    s = poses[:, [2, 3, 4]]
    sd = rng.normal(0, 1, (n, 3)) * [40.0, 0.8, 0.8]
    sdd = rng.normal(0, 1, (n, 3)) * [400.0, 8.0, 8.0]
    return s, sd, sdd


def _si_rates(mech, values_dot):
    return values_dot * np.array([1e-3 if a.kind == "prismatic" else 1.0 for a in mech.actuators])


@pytest.mark.parametrize("name", sorted(RIGS))
@pytest.mark.parametrize("masses", [CASE_I, CASE_II])
def test_lagrangian_and_virtual_work_agree_on_random_trajectories(name, masses):
    rig = RIGS[name]
    s, sd, sdd = _samples(rig, 30, seed=len(name))
    ne = actuator_forces(rig.mechanism, masses, s, sd, sdd, rig.gravity_base)
    lag = actuator_forces_lagrange(rig.mechanism, masses, s, sd, sdd, rig.gravity_base)
    assert np.all(np.isfinite(ne))
    np.testing.assert_allclose(ne, lag, rtol=1e-6, atol=1e-6 * np.max(np.abs(ne)))


@pytest.mark.parametrize("name", sorted(RIGS))
def test_actuator_power_is_the_rate_of_the_mechanical_energy(name):
    rig, mech = RIGS[name], RIGS[name].mechanism
    z = sum(rig.workspace["z_mm"]) / 2
    t, s, sd, sdd = cone(mech, 1.2, 2000.0, z)
    F = actuator_forces(mech, CASE_II, s, sd, sdd, rig.gravity_base)
    pose, rates, _ = full_motion(mech, s, sd, sdd)
    T, P = mech.energies(pose, rates, CASE_II, rig.gravity_base)
    E = T + P
    dE = (E[2:] - E[:-2]) / (t[2:] - t[:-2])
    values_dot = np.einsum("nij,nj->ni", mech.jacobian(pose), rates)
    power = np.sum(F * _si_rates(mech, values_dot), axis=1)[1:-1]
    np.testing.assert_allclose(power, dE, atol=1e-4 * np.max(np.abs(power)))


@pytest.mark.parametrize("name", sorted(RIGS))
def test_static_forces_are_the_potentials_slope_through_the_direct_kinematics(name):
    rig, mech = RIGS[name], RIGS[name].mechanism
    pose = mech.sample_workspace(np.random.default_rng(3), 1, rig.workspace)[0]
    values = mech.inverse(pose).actuators
    zero = np.zeros(3)
    F = actuator_forces(mech, CASE_I, pose[[2, 3, 4]], zero, zero, rig.gravity_base)
    h = 1e-3 if mech.actuators[0].kind == "prismatic" else 1e-5
    slope = []
    for j in range(3):
        P = []
        for sign in (1, -1):
            v = values.copy()
            v[j] += sign * h
            p = mech.forward_nr(v, pose, 20)
            assert p.status == 0
            P.append(mech.energies(p.pose, np.zeros(6), CASE_I, rig.gravity_base)[1])
        slope.append((P[0] - P[1]) / (2 * h))
    np.testing.assert_allclose(F, np.array(slope) / _si_rates(mech, np.ones(3)), rtol=1e-6)


@pytest.mark.parametrize("name", sorted(RIGS))
def test_the_papers_energy_terms_equal_the_rigid_bodies_kinetic_energy(name):
    rig, mech = RIGS[name], RIGS[name].mechanism
    s, sd, sdd = _samples(rig, 20, seed=8)
    pose, rates, accs = full_motion(mech, s, sd, sdd)
    T, _ = mech.energies(pose, rates, CASE_I, rig.gravity_base)
    rigid = 0.0
    for mass, inertia, _, v, _, w, _ in mech.dynamic_bodies(pose, rates, accs, CASE_I):
        rigid = rigid + 0.5 * mass * np.sum(v * v, axis=-1) + 0.5 * np.einsum("ni,nij,nj->n", w, inertia, w)
    np.testing.assert_allclose(T, rigid, rtol=1e-12)


@pytest.mark.parametrize("name", sorted(RIGS))
def test_body_velocities_and_accelerations_are_the_derivatives_of_their_positions(name):
    rig, mech = RIGS[name], RIGS[name].mechanism

    def s(t):
        return np.stack([np.mean(rig.workspace["z_mm"]) + 4 * np.sin(t), 0.15 * np.sin(1.1 * t),
                         0.2 * np.cos(0.9 * t)], axis=-1)
    t, h = np.array([0.3, 1.7]), 1e-4
    sd = (s(t + h) - s(t - h)) / (2 * h)
    sdd = (s(t + h) - 2 * s(t) + s(t - h)) / h ** 2
    bodies = mech.dynamic_bodies(*full_motion(mech, s(t), sd, sdd), CASE_I)

    def positions_and_velocities(tt):
        ssd = (s(tt + h) - s(tt - h)) / (2 * h)
        return [(b[2], b[3]) for b in mech.dynamic_bodies(*full_motion(mech, s(tt), ssd, 0 * ssd), CASE_I)]
    plus, minus = positions_and_velocities(t + h), positions_and_velocities(t - h)
    for (_, _, _, v, a, _, _), (xp, vp), (xm, vm) in zip(bodies, plus, minus):
        np.testing.assert_allclose(v, (xp - xm) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(a, (vp - vm) / (2 * h), atol=2e-4)


def test_forces_are_linear_in_the_masses():
    rig = RIGS["rps3_bench"]
    s, sd, sdd = _samples(rig, 10, seed=1)
    one = actuator_forces(rig.mechanism, (1.0, 1e-12, 1e-12), s, sd, sdd, rig.gravity_base)
    two = actuator_forces(rig.mechanism, (2.0, 2e-12, 2e-12), s, sd, sdd, rig.gravity_base)
    np.testing.assert_allclose(two, 2 * one, rtol=1e-12)


@pytest.mark.parametrize("masses, message", [
    ((0.0, 0.3, 0.1), "masses: M = 0 kg must be a positive finite mass"),
    ((0.8, float("nan"), 0.1), "masses: m1 = nan kg must be a positive finite mass"),
    ((0.8, 0.3), "masses: expected 3 masses M m1 m2 (kg), got 2"),
    (None, "masses: missing (give the platform's and the links' masses M m1 m2, kg)"),
])
def test_bad_masses_name_the_mass(masses, message):
    with pytest.raises(DynamicsError) as err:
        check_masses(masses)
    assert str(err.value) == message
