"""The planar 3-RPR's dynamics (hil/core/kinematics/_planar_3rpr_dynamics.py) checked against
independent computations: the Lagrangian reference on its energies against the generic virtual
work over its bodies and its component-arithmetic fast form; all three against a Newton-Euler
solve of the whole mechanism written here by hand (each leg's moment about its base joint and
its rod's axial balance, the plate's three equations), with every body's motion taken by
differences in time of positions computed here; the statics of the vertical bench (the legs
hold the weight) and of a bench on a table (no load at rest); the power balance along a
trajectory; and the rig switch: without the dynamics keys the kind, its plant and its
capabilities are the kinematic ones."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil.core.dynamics.inverse import actuator_forces, actuator_forces_lagrange, dynamic_model
from hil.core.dynamics.trajectories import ellipse
from hil.core.rig import load_rig, loads_rig
from hil.devices.emulator.plant import Plant
from hil.devices.emulator.plant_dynamics import ForceLimit, affine_forces

ROOT = Path(__file__).resolve().parents[2]
PAPER = load_rig(ROOT / "rigs" / "planar_3rpr_paper.toml")
DYN = load_rig(ROOT / "rigs" / "planar_3rpr_paper_dynamics.toml")
G = DYN.gravity_base
TABLE = np.array([0.0, 0.0, -9.80665])


def _states(n, seed):
    rng = np.random.default_rng(seed)
    ws = DYN.workspace
    s = np.column_stack([rng.uniform(*ws["x_mm"], n), rng.uniform(*ws["y_mm"], n),
                         np.radians(rng.uniform(*ws["gamma_deg"], n))])
    sd = rng.normal(0, 1, (n, 3)) * [40.0, 40.0, 0.8]
    sdd = rng.normal(0, 1, (n, 3)) * [600.0, 600.0, 12.0]
    return s, sd, sdd


def _rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


@pytest.mark.parametrize("seed", [1, 2])
def test_lagrangian_virtual_work_and_fast_form_agree_on_random_states(seed):
    mech, masses = DYN.mechanism, DYN.mechanism.masses_kg
    s, sd, sdd = _states(30, seed)
    lagrange = actuator_forces_lagrange(mech, masses, s, sd, sdd, G)
    generic = actuator_forces(mech, masses, s, sd, sdd, G, form="virtual_work")
    fast = actuator_forces(mech, masses, s, sd, sdd, G, form="fast")
    assert _rel(generic, lagrange) < 1e-6
    assert _rel(fast, lagrange) < 1e-6
    assert _rel(fast, generic) < 1e-12


# --- Newton-Euler by hand ------------------------------------------------------------------

# the model of the shipped rig, restated from its file (SI)
M, M1, M2 = 0.12, 0.058, 0.016
L1, L2, E1, E2 = 0.150, 0.120, 0.055, 0.060
A = np.array([[40.0, 20.0], [340.0, 0.0], [0.0, 300.0]]) / 1000
B = np.array([[0.0, 0.0], [60.0, 0.0], [0.0, 60.0]]) / 1000


def _cross2(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _positions(pose_si):
    """Platform joints (3, 2), leg angles (3,), the links' centres (3, 2) each and the plate's
    centroid (2,) at one pose (x m, y m, γ rad)."""
    x, y, g = pose_si
    R = np.array([[np.cos(g), -np.sin(g)], [np.sin(g), np.cos(g)]])
    p = np.array([x, y]) + B @ R.T
    d = p - A
    L = np.linalg.norm(d, axis=1)
    u = d / L[:, None]
    phi = np.arctan2(d[:, 1], d[:, 0])
    c1 = A + E1 * u
    c2 = A + (L - E2)[:, None] * u
    centroid = np.array([x, y]) + B.mean(axis=0) @ R.T
    return p, phi, c1, c2, centroid, u


def _newton_euler(s, sd, sdd, g):
    """Actuator forces (3,) at one state (mm, rad units as the kind's) from the free bodies: per
    leg, moments about the fixed base joint of link 1 + link 2 and the rod's axial balance; the
    plate's force and moment balance; 9 unknowns (F_k, and R_k the force each rod exerts on the
    plate) in 9 equations. Motion by 4th-order differences of positions along the quadratic
    path s + ṡ t + ½ s̈ t² (exact second derivative of the path)."""
    scale = np.array([1e-3, 1e-3, 1.0])
    s, sd, sdd = s * scale, sd * scale, sdd * scale
    h = 1e-3
    taps = {k: _positions(s + sd * k * h + 0.5 * sdd * (k * h) ** 2) for k in (-2, -1, 0, 1, 2)}

    def d2(i):
        return (-taps[-2][i] + 16 * taps[-1][i] - 30 * taps[0][i] + 16 * taps[1][i] - taps[2][i]) / (12 * h * h)

    p, phi, c1, c2, centroid, u = taps[0]
    phi_dd, c1_dd, c2_dd, cen_dd = d2(1), d2(2), d2(3), d2(4)
    g2 = np.asarray(g, dtype=float)[:2]
    I1, I2 = M1 * L1 ** 2 / 12, M2 * L2 ** 2 / 12
    side = [np.sum((B[i] - B[j]) ** 2) for i, j in ((0, 1), (1, 2), (2, 0))]
    Ip = M * sum(side) / 36  # a uniform triangle about its centroid
    # unknowns: [F1 F2 F3 R1x R1y R2x R2y R3x R3y]
    K, rhs = np.zeros((9, 9)), np.zeros(9)
    for k in range(3):
        r = p[k] - A[k]
        # (p − a) × R = m1 (c1 − a) × (g − c̈1) + m2 (c2 − a) × (g − c̈2) − (I1 + I2) φ̈
        K[k, 3 + 2 * k], K[k, 4 + 2 * k] = -r[1], r[0]
        rhs[k] = (M1 * _cross2(c1[k] - A[k], g2 - c1_dd[k]) + M2 * _cross2(c2[k] - A[k], g2 - c2_dd[k])
                  - (I1 + I2) * phi_dd[k])
        # rod along u: m2 c̈2·u = m2 g·u + F − R·u
        K[3 + k, k] = 1.0
        K[3 + k, 3 + 2 * k], K[3 + k, 4 + 2 * k] = -u[k, 0], -u[k, 1]
        rhs[3 + k] = M2 * (c2_dd[k] - g2) @ u[k]
    for k in range(3):
        K[6, 3 + 2 * k] = K[7, 4 + 2 * k] = 1.0
        arm = p[k] - centroid
        K[8, 3 + 2 * k], K[8, 4 + 2 * k] = -arm[1], arm[0]
    rhs[6:8] = M * (cen_dd - g2)
    gamma_dd = sdd[2]
    rhs[8] = Ip * gamma_dd
    return np.linalg.solve(K, rhs)[:3]


def test_forces_match_a_newton_euler_solve_by_hand_on_random_states():
    mech = DYN.mechanism
    s, sd, sdd = _states(12, 5)
    ours = actuator_forces_lagrange(mech, mech.masses_kg, s, sd, sdd, G)
    fast = actuator_forces(mech, mech.masses_kg, s, sd, sdd, G)
    hand = np.array([_newton_euler(*row, G) for row in zip(s, sd, sdd)])
    assert _rel(ours, hand) < 1e-6
    assert _rel(fast, hand) < 1e-6


def test_the_model_restated_here_is_the_shipped_rigs():
    model = DYN.mechanism.dynamics_model
    assert model.masses_kg == (M, M1, M2)
    assert (model.link1_length_mm, model.link2_length_mm, model.link1_centre_mm, model.link2_centre_mm) == (
        L1 * 1000, L2 * 1000, E1 * 1000, E2 * 1000)
    np.testing.assert_array_equal(DYN.mechanism.base_joints_mm, A * 1000)
    np.testing.assert_array_equal(DYN.mechanism.platform_joints_mm, B * 1000)


# --- statics -----------------------------------------------------------------------------------


def test_a_vertical_bench_holding_still_carries_the_platforms_weight_along_its_legs():
    """With (nearly) massless links each leg is a two-force member: the forces along the legs
    hold the plate's weight and have no moment about its centre of mass."""
    mech = DYN.mechanism
    s, _, _ = _states(8, 3)
    z = np.zeros_like(s)
    F = actuator_forces(mech, (M, 1e-12, 1e-12), s, z, z, G)
    for pose, f in zip(s, F):
        p, _, _, _, centroid, u = _positions(pose * [1e-3, 1e-3, 1.0])
        push = f[:, None] * u  # the rods push the plate along +u
        np.testing.assert_allclose(push.sum(axis=0), -M * G[:2], atol=1e-9)
        assert abs(np.sum(_cross2(p - centroid, push))) < 1e-9
    # with the links' weight the forces change, and stay linear in g
    full = actuator_forces(mech, mech.masses_kg, s, z, z, G)
    assert np.max(np.abs(full - F)) > 0.05
    np.testing.assert_allclose(actuator_forces(mech, mech.masses_kg, s, z, z, 2 * G), 2 * full, rtol=1e-12)


def test_a_bench_on_a_table_needs_only_the_inertial_forces():
    mech = DYN.mechanism
    s, sd, sdd = _states(10, 4)
    z = np.zeros_like(s)
    np.testing.assert_allclose(actuator_forces(mech, mech.masses_kg, s, z, z, TABLE), 0.0, atol=1e-12)
    moving = actuator_forces(mech, mech.masses_kg, s, sd, sdd, TABLE)
    np.testing.assert_allclose(moving, actuator_forces(mech, mech.masses_kg, s, sd, sdd, np.zeros(3)), atol=1e-12)
    assert np.max(np.abs(moving)) > 0.01


def test_power_balance_along_the_ellipse():
    """F·L̇ = d(T + P)/dt: the actuators' power is the mechanism's energy rate."""
    mech = DYN.mechanism
    ws = DYN.workspace
    lo = [ws["x_mm"][0], ws["y_mm"][0], np.radians(ws["gamma_deg"][0])]
    hi = [ws["x_mm"][1], ws["y_mm"][1], np.radians(ws["gamma_deg"][1])]
    t, s, sd, sdd = ellipse(mech, 4.0, 400.0, lo, hi)
    F = actuator_forces(mech, mech.masses_kg, s, sd, sdd, G)
    Ldot = np.einsum("nij,nj->ni", mech.jacobian(s), sd) / 1000
    T, P = mech.energies(s, sd, mech.masses_kg, G)
    E = T + P
    dE = np.gradient(E, t, edge_order=2)
    power = np.sum(F * Ldot, axis=1)
    inner = slice(5, -5)
    assert np.max(np.abs(power - dE)[inner]) < 1e-4 * np.max(np.abs(power))


def test_the_ellipse_rates_are_the_derivatives_of_its_samples():
    lo, hi = np.array([185.0, 145.0, 0.2]), np.array([240.0, 160.0, 0.8])
    t, s, sd, sdd = ellipse(DYN.mechanism, 2.0, 2000.0, lo, hi)
    np.testing.assert_allclose(np.gradient(s, t, axis=0)[2:-2], sd[2:-2], atol=1e-3)
    np.testing.assert_allclose(np.gradient(sd, t, axis=0)[2:-2], sdd[2:-2], atol=2e-2)
    assert np.all(s >= lo) and np.all(s <= hi)
    np.testing.assert_allclose(s[0], s[-1], atol=1e-9)


# --- the rig switch ----------------------------------------------------------------------------


def test_without_the_keys_the_kind_stays_kinematic():
    mech = PAPER.mechanism
    assert mech.capabilities == {"forward_all", "forward_orientation"}
    assert mech.dynamics_model is None and mech.masses_kg is None and mech.actuator_limit is None
    assert dynamic_model(mech) is None
    assert Plant(PAPER).dynamics is None
    with pytest.raises(ValueError, match="no dynamic model"):
        mech.energies(np.array([212.0, 152.0, 0.5]), np.zeros(3), (1.0, 1.0, 1.0), G)


def test_with_the_keys_the_kind_gains_dynamics_and_keeps_its_kinematics():
    mech, plain = DYN.mechanism, PAPER.mechanism
    assert mech.capabilities == plain.capabilities | {"dynamics"}
    assert dynamic_model(mech) == ((M, M1, M2), 50.0)
    assert mech != plain and plain == PAPER.mechanism
    s, sd, sdd = _states(10, 6)
    np.testing.assert_array_equal(mech.lengths(s), plain.lengths(s))
    np.testing.assert_array_equal(mech.jacobian(s), plain.jacobian(s))
    assert Plant(DYN).dynamics is not None


def test_the_force_limited_plant_holds_its_actuators_at_a_low_limit():
    rig = loads_rig((ROOT / "rigs" / "planar_3rpr_paper_dynamics.toml").read_text(encoding="utf-8")
                    .replace("force_limit_n = 50.0", "force_limit_n = 1.5"), "low.toml")
    plant = Plant(rig)
    y0 = plant.state.pose[1]
    for _ in range(5):
        state = plant.step(0.005)
        assert np.max(np.abs(state.force_got)) <= 1.5 + 1e-9
        assert np.max(np.abs(state.force_needed)) > 1.5
    # the legs cannot hold the weight (about 3.6 N on leg 3 at rest): the platform sinks (g along −y)
    assert state.pose[1] < y0 - 0.5
    # at the shipped 50 N the actuators give what the motion needs
    state = Plant(DYN).step_many([0.005] * 100)
    np.testing.assert_array_equal(state.force_got, state.force_needed)
    # and what it needs at rest is the static load of the inverse dynamics
    z = np.zeros(3)
    start = Plant(DYN)
    start.step(0.005)
    pose = start.state.pose
    np.testing.assert_allclose(start.state.force_needed,
                               actuator_forces(DYN.mechanism, DYN.mechanism.masses_kg, pose, z, z, G), rtol=0.05)


def test_the_plants_force_model_in_plain_floats_equals_the_generic_one():
    """F = A L̈ + b: the kind's exact form against `affine_forces`' reference (the forces of unit
    accelerations through the inverse dynamics, L̈₀ by second differences of the lengths), and
    both against the forces of a state whose leg accelerations are known."""
    mech = DYN.mechanism
    limit = ForceLimit.of_rig(DYN)
    s, sd, sdd = _states(12, 8)
    for pose, rate, acc in zip(s, sd, sdd):
        A_ref, b_ref = affine_forces(mech, limit, mech.lengths, pose, rate, mech.jacobian, form="reference")
        A, b = mech.affine_length_forces(limit.masses_kg, limit.gravity_mps2, pose, rate, 1e-3)
        assert _rel(A, A_ref) < 1e-9 and _rel(b, b_ref) < 1e-6
        # the plant's default path takes the kind's form
        A_auto, b_auto = affine_forces(mech, limit, mech.lengths, pose, rate, mech.length_jacobian)
        np.testing.assert_array_equal(A_auto, A)
        np.testing.assert_array_equal(b_auto, b)
        # the legs' accelerations of (pose, rate, acc) by differences of the lengths in time
        h = 1e-3
        L = [mech.lengths(pose + rate * k * h + 0.5 * acc * (k * h) ** 2) for k in (-2, -1, 0, 1, 2)]
        Ldd = (-L[0] + 16 * L[1] - 30 * L[2] + 16 * L[3] - L[4]) / (12 * h * h)
        F = actuator_forces(mech, limit.masses_kg, pose, rate, acc, limit.gravity_mps2)
        assert _rel(A @ Ldd + b, F) < 1e-6
