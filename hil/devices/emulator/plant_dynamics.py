"""The emulated plant's mechanics for kinds with coupled pose coordinates and a dynamic model
(the 3-RPS, 3-RRS): pose rates on the constraint, and the actuators' force or torque limits.

Pure functions and one small stateful model, no I/O, reached by `plant.py` only through the
kind's interface (`independent`, `complete_motion`, `independent_jacobian`, the "dynamics"
capability of `hil.core.dynamics.inverse`): no kind is named here.

Pose derivatives on the constraint. A kind whose x, y, yaw follow from z, roll, pitch cannot
invert the 3×6 actuator Jacobian; with s the independent coordinates, L̇ = J_s ṡ (J_s the
kind's `independent_jacobian`) and L̈ = J_s s̈ + L̈₀, L̈₀ the actuators' acceleration at s̈ = 0
(the constraint's curvature and the coupled coordinates' own accelerations), taken as the
second central difference of the lengths along p(t) = p + ṗ t + ½ p̈₀ t². A kind may give the
same terms as a fast form of its own lengths (`pose_motion_of_lengths`, `affine_length_forces`:
the 3-RPS's and 3-RRS's in C, a block's rows in one call instead of a few dozen numpy calls on
arrays of a few rows), which these functions take by default (form="reference": the forms here).

Force limits. The actuators' force (N) or torque (N·m) that the motion needs is affine in their
accelerations at a given state, F = A L̈ + b (`hil.core.dynamics.inverse.actuator_forces`: the
virtual-work form, tested equal to the paper's Lagrangian). The on-device controller asks each
motor for the acceleration of its velocity lag; where that needs more than the actuator's limit
the motor saturates as hardware does: its force is held at ±limit and its acceleration follows
from the dynamics with the other actuators still tracking theirs. A and b are evaluated at the
start of a block of loop iterations and kept for `refresh_s` (0.1 s) of device time: at these
actuators' speeds (20 mm/s, a few rad/s at the knee) the mass matrix and the gravity load change
by about 1 % in that time (tests/emulator/test_plant_dynamics.py bounds it against the exact
forces).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hil.core.dynamics.inverse import actuator_forces, dynamic_model, tangent_map

# Time step (s) of the second difference along the pose's Taylor path: the lengths' rounding
# (1e-13 mm) over h² stays below 1e-7 mm/s², the truncation O(h·|L⃛|) far below the motors' lag.
_CURVATURE_STEP_S = 1e-3


def has_coupled_coordinates(mech) -> bool:
    return not all(c.independent for c in mech.pose_coordinates)


def _kinds_own_lengths(mech, lengths, jacobian) -> bool:
    """Whether the plant's lengths are the kind's `lengths` with its `length_jacobian`: what the
    kind's fast forms (`pose_motion_of_lengths`, `affine_length_forces`) are of."""
    return lengths == getattr(mech, "lengths", None) and jacobian == getattr(mech, "length_jacobian", None)


def coupled_pose_derivatives(mech, lengths, pose, ldot, lddot, jacobian=None, *, form: str = "auto"):
    """(pose_dot, pose_ddot) (N, n_pose) of assembled poses (N, n_pose) from the length rates
    and accelerations (N, n_act); `lengths(poses)` gives the plant's lengths of poses (..., n_pose),
    `jacobian(poses)` their derivative (..., n_act, n_pose) (default: the kind's `jacobian`).
    Where those are the kind's `lengths` and `length_jacobian` and it has the fast form
    `pose_motion_of_lengths` (the same terms, tested equal), `form` "auto" takes it; "reference"
    (or a kind without it, or its None) this one."""
    if form not in ("auto", "reference"):
        raise ValueError(f"coupled_pose_derivatives: form must be auto or reference, got {form!r}")
    fast = getattr(mech, "pose_motion_of_lengths", None) if form == "auto" else None
    if fast is not None and _kinds_own_lengths(mech, lengths, jacobian):
        out = fast(pose, ldot, lddot, _CURVATURE_STEP_S)
        if out is not None:
            return out
    T = tangent_map(mech, pose)
    Js = (mech.jacobian if jacobian is None else jacobian)(pose) @ T
    rates = (T @ np.linalg.solve(Js, ldot[..., None]))[..., 0]
    _, acc0 = mech.complete_motion(pose, rates, np.zeros(pose.shape))
    l0dd = _lengths_acceleration(lengths, pose, rates, acc0)
    acc = (T @ np.linalg.solve(Js, (lddot - l0dd)[..., None]))[..., 0] + acc0
    return rates, acc


def _lengths_acceleration(lengths, pose, rates, accels):
    h = _CURVATURE_STEP_S
    half = 0.5 * h * h * accels
    probe = np.stack([pose + h * rates + half, pose, pose - h * rates + half], axis=1)
    L = lengths(probe)
    return (L[:, 0] - 2.0 * L[:, 1] + L[:, 2]) / (h * h)


@dataclass(frozen=True)
class ForceLimit:
    """What the plant needs to limit the actuators' effort: the kind's masses (M, m1, m2) kg,
    the limit per actuator (N or N·m) and gravity (3,) m/s² in the base frame."""

    masses_kg: tuple
    limit: float
    gravity_mps2: tuple

    @classmethod
    def of_rig(cls, rig) -> "ForceLimit | None":
        """The rig's dynamic model, or None where it has none (no masses, no actuator limit or
        a kind without the "dynamics" capability): the plant then stays kinematic."""
        model = dynamic_model(rig.mechanism)
        if model is None:
            return None
        return cls(model[0], model[1], tuple(float(g) for g in rig.gravity_base))


def affine_forces(mech, limit: ForceLimit, lengths, pose, pose_dot, jacobian=None, *, form: str = "auto"):
    """(A (n, n), b (n,)) with F = A L̈ + b the actuator forces / torques at one assembled pose
    (n_pose,) and its rate, L̈ the accelerations (mm/s²) of the plant's lengths (`lengths`, with
    `jacobian` and `form` as in `coupled_pose_derivatives`; the kind's fast form is
    `affine_length_forces`)."""
    if form not in ("auto", "reference"):
        raise ValueError(f"affine_forces: form must be auto or reference, got {form!r}")
    fast = getattr(mech, "affine_length_forces", None) if form == "auto" else None
    if fast is not None and _kinds_own_lengths(mech, lengths, jacobian):
        out = fast(limit.masses_kg, limit.gravity_mps2, pose, pose_dot, _CURVATURE_STEP_S)
        if out is not None:
            return out
    idx = list(mech.independent)
    n = len(idx)
    s, sd = pose[idx], pose_dot[idx]
    S = np.broadcast_to(s, (n + 2, n))
    Sd = np.zeros((n + 2, n))
    Sd[0] = sd
    Sdd = np.zeros((n + 2, n))
    Sdd[2:] = np.eye(n)
    F = actuator_forces(mech, limit.masses_kg, S, Sd, Sdd, limit.gravity_mps2)
    A_s = (F[2:] - F[1]).T  # column j: the forces per unit s̈_j
    Js = ((mech.jacobian if jacobian is None else jacobian)(pose[None]) @ tangent_map(mech, pose[None]))[0]
    _, acc0 = mech.complete_motion(pose[None], pose_dot[None], np.zeros((1, pose.size)))
    l0dd = _lengths_acceleration(lengths, pose[None], pose_dot[None], acc0)[0]
    A = A_s @ np.linalg.inv(Js)
    return A, F[0] - A @ l0dd


def saturate(A, b, wanted, limit: float):
    """(accelerations, forces) the actuators get when they ask for `wanted` (n,) under
    F = A L̈ + b and |F_k| ≤ limit: each actuator whose force would exceed the limit is held
    at ±limit (the sign of what it needed), its acceleration then follows from the others'
    wanted ones; repeated while another one goes over (at most n rounds)."""
    a = np.array(wanted, dtype=float)
    F = A @ a + b
    held = np.zeros(len(a), dtype=bool)
    target = np.zeros(len(a))
    for _ in range(len(a)):
        over = (np.abs(F) > limit) & ~held
        if not over.any():
            break
        target[over] = np.sign(F[over]) * limit
        held |= over
        free = ~held
        rhs = target[held] - b[held] - A[np.ix_(held, free)] @ a[free]
        a[held] = np.linalg.solve(A[np.ix_(held, held)], rhs)
        F = A @ a + b
    return a, F


class ForceLimitedActuators:
    """The plant's force limit: `refresh(pose, pose_dot, t_s)` at the start of a block (a new A,
    b when `refresh_s` has passed), `limit(h, x0, v0, x, v, acc)` after each substep of the
    velocity-lag model (plain-float lists per actuator) returns the substep's lengths, rates and
    accelerations under the limit; `needed` and `got` hold the last substep's forces."""

    refresh_s = 0.1

    def __init__(self, mech, limit: ForceLimit, lengths, jacobian=None):
        self.mech, self.model, self._lengths, self._jacobian = mech, limit, lengths, jacobian
        self._A = self._b = None
        self._t_model = -np.inf
        n = len(mech.actuators)
        self.needed = [0.0] * n
        self.got = [0.0] * n
        self.saturated_substeps = 0

    def refresh(self, pose, pose_dot, t_s: float) -> None:
        if t_s - self._t_model >= self.refresh_s or self._A is None:
            self._A, self._b = affine_forces(self.mech, self.model, self._lengths, np.asarray(pose, float),
                                             np.asarray(pose_dot, float), self._jacobian)
            # F = A L̈ + b every substep in plain floats (numpy's per-call cost is the whole cost
            # of a 3×3 product)
            self._rows = [(*row, bk) for row, bk in zip(self._A.tolist(), self._b.tolist())]
            self._t_model = t_s

    def limit(self, h, x0, v0, x, v, acc):
        lim = self.model.limit
        wanted = [(v1 - va) / h for v1, va in zip(v, v0)] if h > 0 else list(acc)
        if len(wanted) == 3:
            w0, w1, w2 = wanted
            needed = [a0 * w0 + a1 * w1 + a2 * w2 + bk for a0, a1, a2, bk in self._rows]
        else:
            needed = (self._A @ np.array(wanted) + self._b).tolist()
        self.needed = needed
        if not any(abs(f) > lim for f in needed):
            self.got = needed
            return x, v, acc
        self.saturated_substeps += 1
        a, got = saturate(self._A, self._b, wanted, lim)
        self.got = got.tolist()
        a = a.tolist()
        return ([xa + va * h + 0.5 * ak * h * h for xa, va, ak in zip(x0, v0, a)],
                [va + ak * h for va, ak in zip(v0, a)], a)
