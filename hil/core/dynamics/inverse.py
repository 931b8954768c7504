"""Inverse dynamics: the generalised forces at the actuators (N for prismatic, N·m for rotary)
that make a mechanism follow a trajectory of its independent coordinates.

A kind with the "dynamics" capability provides (through its object, never by name):
`independent` (the indices of its independent pose coordinates), `complete_independent`
(the full pose from them), `complete_motion` (the dependent coordinates' rates and
accelerations), `independent_jacobian` (d actuators / d independent coordinates),
`energies(pose, pose_dot, masses, g)` (kinetic and potential energy, J) and
`dynamic_bodies(pose, pose_dot, pose_ddot, masses)` (each moving body's mass, inertia and
motion, SI).

Two formulations, one reference and one fast form, tested equal (tests/dynamics):
- `actuator_forces_lagrange`, the reference: Lagrange's equations (eq. 9) in the independent
  coordinates s, Q = d/dt ∂T/∂ṡ − ∂T/∂s + ∂P/∂s, from the kind's energies alone. T is a
  quadratic form in ṡ, T = ½ ṡᵀ M(s) ṡ, so M comes exactly from T at unit rates (polarisation);
  its derivatives in s, and ∂P/∂s, by central differences.
- `actuator_forces`, the fast batch form: the principle of virtual work with Newton-Euler
  wrenches, Q_j = Σ_b m_b (a_b − g)·∂v_b/∂ṡ_j + (I_b α_b + ω_b × I_b ω_b)·∂ω_b/∂ṡ_j, from the
  bodies' exact accelerations (no differences). A kind may give it in component arithmetic
  with closed-form Jacobians (`actuator_forces_fast`, the 3-RPS / 3-RRS's `_rs3_dynamics`),
  which `actuator_forces` then takes; form="virtual_work" keeps the generic form over
  `dynamic_bodies` (tested equal).

Either way the actuator forces follow from the power balance F·L̇ = Q·ṡ: Jᵀ F = Q with
J = d actuators / d s (actuator values in SI: prismatic rows scaled from mm to m).
"""

from __future__ import annotations

import numpy as np

from hil.errors import HilError


class DynamicsError(HilError):
    """Dynamics input that has no answer (names the value at fault)."""


def _unit_scale(mech) -> np.ndarray:
    """Per actuator: SI units per internal unit of its value (m per mm for prismatic)."""
    return np.array([1e-3 if a.kind == "prismatic" else 1.0 for a in mech.actuators])


def check_masses(masses_kg, what: str = "masses") -> tuple:
    """The three masses (M, m1, m2) as floats; DynamicsError naming the first bad one."""
    names = ("M", "m1", "m2")
    if masses_kg is None:
        raise DynamicsError(f"{what}: missing (give the platform's and the links' masses M m1 m2, kg)")
    values = tuple(float(m) for m in masses_kg)
    if len(values) != 3:
        raise DynamicsError(f"{what}: expected 3 masses M m1 m2 (kg), got {len(values)}")
    for n, m in zip(names, values):
        if not np.isfinite(m) or m <= 0:
            raise DynamicsError(f"{what}: {n} = {m:g} kg must be a positive finite mass")
    return values


def full_motion(mech, s, s_dot, s_ddot):
    """Pose, pose rates and accelerations (..., n_pose) from the independent coordinates and
    their derivatives (..., n_indep), internal units."""
    s, s_dot, s_ddot = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (s, s_dot, s_ddot)))
    pose = mech.complete_independent(s)
    rates, accs = np.zeros(pose.shape), np.zeros(pose.shape)
    idx = list(mech.independent)
    rates[..., idx], accs[..., idx] = s_dot, s_ddot
    rates, accs = mech.complete_motion(pose, rates, accs)
    return pose, rates, accs


def _to_actuators(mech, J, q):
    """F from Jᵀ F = Q; J (..., n_act, n_indep) d(actuator) / d s in internal units."""
    J = J * _unit_scale(mech)[:, None]  # d(actuator, SI) / d s
    return np.linalg.solve(np.swapaxes(J, -1, -2), q[..., None])[..., 0]


def _tangent_rates(mech, pose):
    """(n_indep, ..., n_pose): the pose rates of a unit rate of each independent coordinate,
    in one stacked call."""
    n = len(mech.independent)
    unit = np.zeros((n,) + pose.shape)
    for j, i in enumerate(mech.independent):
        unit[j, ..., i] = 1.0
    rates, _ = mech.complete_motion(np.broadcast_to(pose, unit.shape), unit, np.zeros(unit.shape))
    return rates


def tangent_map(mech, pose) -> np.ndarray:
    """T (..., n_pose, n_indep): the pose rates of unit rates of the independent coordinates,
    ṗ = T ṡ. The constraints are linear in the rates and, at given rates, in the accelerations
    with the same matrix, so p̈ = T s̈ + p̈₀ as well."""
    return np.moveaxis(_tangent_rates(mech, np.asarray(pose, dtype=float)), 0, -1)


def actuator_forces(mech, masses_kg, s, s_dot, s_ddot, gravity_mps2, *, form: str = "auto") -> np.ndarray:
    """Forces / torques (..., n_act) along the trajectory (s, ṡ, s̈) (..., n_indep) by virtual
    work: the kind's component-arithmetic form (its `actuator_forces_fast`, where it has one)
    when `form` is "auto" or "fast", the generic form over the kind's rigid bodies when it is
    "virtual_work" or the kind has no fast form (see the module docstring)."""
    if form not in ("auto", "fast", "virtual_work"):
        raise ValueError(f"actuator_forces: form must be auto, fast or virtual_work, got {form!r}")
    masses = check_masses(masses_kg)
    fast = getattr(mech, "actuator_forces_fast", None)
    if form != "virtual_work" and fast is not None:
        return fast(masses, s, s_dot, s_ddot, gravity_mps2)
    if form == "fast":
        raise ValueError(f"actuator_forces: a {mech.kind} has no fast form")
    return _actuator_forces_virtual_work(mech, masses, s, s_dot, s_ddot, gravity_mps2)


def _actuator_forces_virtual_work(mech, masses, s, s_dot, s_ddot, gravity_mps2) -> np.ndarray:
    """`actuator_forces` over `dynamic_bodies`: the kind's motion for the accelerations and, in
    one stacked call, per unit rate of each independent coordinate."""
    g = np.asarray(gravity_mps2, dtype=float)
    pose, rates, accs = full_motion(mech, s, s_dot, s_ddot)
    tangent = _tangent_rates(mech, pose)  # (n, ..., 6)
    stacked = np.broadcast_to(pose, tangent.shape)
    # the bodies' velocities per unit independent rate (linear in the rate), all in one call
    unit_bodies = mech.dynamic_bodies(stacked, tangent, np.zeros(tangent.shape), masses)
    q = 0.0
    for (mass, inertia, _, _, acc, w, alpha), (_, _, _, v_unit, _, w_unit, _) in zip(
            mech.dynamic_bodies(pose, rates, accs, masses), unit_bodies):
        force = mass * (acc - g)
        iw = (inertia @ w[..., None])[..., 0]
        moment = (inertia @ alpha[..., None])[..., 0] + np.cross(w, iw)
        q = q + np.sum(force * v_unit, axis=-1) + np.sum(moment * w_unit, axis=-1)
    J = mech.jacobian(pose) @ np.moveaxis(tangent, 0, -1)
    return _to_actuators(mech, J, np.moveaxis(q, 0, -1))


# Central-difference steps of the Lagrangian reference, per internal unit (mm or rad): small
# enough that the O(h²) error stays below 1e-9 relative on the shipped rigs, large enough
# that rounding (eps·T/h) does too.
_STEP = {False: 1e-3, True: 1e-5}


def _energy(mech, masses, g, s, s_dot):
    pose = mech.complete_independent(s)
    rates = np.zeros(pose.shape)
    rates[..., list(mech.independent)] = s_dot
    rates, _ = mech.complete_motion(pose, rates, np.zeros(pose.shape))
    return mech.energies(pose, rates, masses, g)


def _mass_matrix(mech, masses, g, s):
    """M(s) (..., n, n) of T = ½ ṡᵀ M ṡ, exactly from T at unit rates (polarisation)."""
    n = len(mech.independent)
    eye = np.eye(n)
    diag = [2 * _energy(mech, masses, g, s, np.broadcast_to(eye[j], s.shape))[0] for j in range(n)]
    M = np.empty(s.shape[:-1] + (n, n))
    for j in range(n):
        M[..., j, j] = diag[j]
        for k in range(j + 1, n):
            tjk = _energy(mech, masses, g, s, np.broadcast_to(eye[j] + eye[k], s.shape))[0]
            M[..., j, k] = M[..., k, j] = tjk - diag[j] / 2 - diag[k] / 2
    return M


def actuator_forces_lagrange(mech, masses_kg, s, s_dot, s_ddot, gravity_mps2) -> np.ndarray:
    """Forces / torques (..., n_act) along (s, ṡ, s̈) from Lagrange's equations (eq. 9) on the
    kind's energies (the reference; see the module docstring)."""
    masses = check_masses(masses_kg)
    g = np.asarray(gravity_mps2, dtype=float)
    s, s_dot, s_ddot = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (s, s_dot, s_ddot)))
    idx = list(mech.independent)
    angular = [mech.pose_coordinates[i].angular for i in idx]
    h = np.array([_STEP[a] for a in angular])
    M = _mass_matrix(mech, masses, g, s)
    # d/dt M along the path: central difference of M(s + τ ṡ) in τ, τ scaled so the step in
    # each coordinate stays near its own
    speed = np.max(np.abs(s_dot) / h, axis=-1, keepdims=True)
    tau = 1.0 / np.where(speed > 0, speed, 1.0)
    Mdot = (_mass_matrix(mech, masses, g, s + tau * s_dot) - _mass_matrix(mech, masses, g, s - tau * s_dot)) / (2 * tau[..., None])
    q = np.einsum("...ij,...j->...i", M, s_ddot) + np.einsum("...ij,...j->...i", Mdot, s_dot)
    for j in range(len(idx)):
        step = np.zeros(len(idx))
        step[j] = h[j]
        Tp, Pp = _energy(mech, masses, g, s + step, s_dot)
        Tm, Pm = _energy(mech, masses, g, s - step, s_dot)
        q[..., j] += -(Tp - Tm) / (2 * h[j]) + (Pp - Pm) / (2 * h[j])
    pose = mech.complete_independent(s)
    return _to_actuators(mech, mech.independent_jacobian(pose), q)


def dynamic_model(mech):
    """(masses (M, m1, m2) kg, actuator limit N or N·m) of a kind with the "dynamics"
    capability whose rig gives both, else None (its plant and sessions stay kinematic)."""
    if "dynamics" not in mech.capabilities:
        return None
    masses, limit = getattr(mech, "masses_kg", None), getattr(mech, "actuator_limit", None)
    if masses is None or limit is None:
        return None
    return tuple(float(m) for m in masses), float(limit)


def track_forces(mech, masses_kg, t_s, pose, gravity_mps2) -> np.ndarray:
    """Forces / torques (N, n_act) along a sampled pose track (N, n_pose) at times t_s (N,),
    s (the independent coordinates), ṡ and s̈ by second-order differences on the samples'
    grid (np.gradient); NaN where the track is (or its neighbours are) not finite."""
    t = np.asarray(t_s, dtype=float)
    s = np.asarray(pose, dtype=float)[:, list(mech.independent)]
    if len(t) < 3:
        return np.full((len(t), len(mech.actuators)), np.nan)
    sd = np.gradient(s, t, axis=0, edge_order=2)
    sdd = np.gradient(sd, t, axis=0, edge_order=2)
    ok = np.all(np.isfinite(s) & np.isfinite(sd) & np.isfinite(sdd), axis=1)
    out = np.full((len(t), len(mech.actuators)), np.nan)
    if ok.any():
        out[ok] = actuator_forces(mech, masses_kg, s[ok], sd[ok], sdd[ok], gravity_mps2)
    return out
