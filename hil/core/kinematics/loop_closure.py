"""Any multi-loop mechanism described in its rig file: links, kinematic pairs with their
Sheth–Uicker parameters, circuits, the actuated pair variables, the platform link and the bodies
IMUs may sit on (rigs/README.md, "Loop files"; parsed by `hil.core.loops.rigfile`). The
kinematics are the tripod paper's loop-closure iteration (tripod-manipulator-kinematics, eqs.
3-12; `hil.core.loops.closure`, its C fast form `hil.core.loops.fast`), warm-started in time:

- direct kinematics: the actuated variables given, every other pair variable solved, the
  platform's pose read from the base-to-platform chain (eq. 13);
- inverse kinematics: the platform's pose given as one more closure (the platform chain equal
  to the target), every variable solved, the actuated ones read out.

Unlike the other kinds, a loop file's bodies, actuators and pose coordinates are the rig's: they
are fields of this object, read through the instance (the interface allows both). The pose is
the platform link's frame ("planar": x y gamma; "spatial": x y z roll pitch yaw; motion.py).
An actuated translation (a, b or c slot) is a "prismatic" actuator in mm, a rotation "rotary"
in rad. `base_joints` / `platform_joints` (optional) name each leg's joint elements, so that
`inverse` reports the platform joints and `base_joints_mm` / `platform_joints_mm` exist.

Status: every solve reports iterations and the residual (mm); a rank-deficient closure system
(a singular configuration) is flagged DK_SINGULAR and not solved. No assembly-mode enumeration
and no orientation-based direct kinematics (`capabilities` is empty): sessions run without the
orientation poses (`hil.core.estimation.chain.skipped_estimators`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from hil.core.kinematics import register_kind
from hil.core.kinematics.interface import (DK_INVALID_INPUT, DK_NOT_CONVERGED, DK_OK, DK_SINGULAR, PLANAR_POSE,
                                           SPATIAL_POSE, Actuator, Body, BodyMotion, ForwardResult, ForwardSample,
                                           InverseResult, inverse_condition, pose_from_edge, pose_to_edge)
from hil.core.loops import rigfile
from hil.core.loops.closure import STATUS_MAX_ITER, STATUS_NOT_FINITE, STATUS_SINGULAR, SolveResult
from hil.core.loops.motion import (H_RATE, LoopSolver, inverse_walk, local, pose_of_transform, solved,
                                   transform_of_pose)

_ROTARY_SLOTS = ("alpha", "beta", "gamma")
# The closure residual below which `inverse` takes a pose as assembled. Looser than a solve's
# 1e-10 mm because a loop file with fewer degrees of freedom than pose coordinates (a 3-RPS) is
# an overdetermined closure: a pose given to nine decimals (hil kin's output) is consistent only
# to about 1e-9 mm; Newton's last step still lands far below it on a consistent pose.
INVERSE_TOL_MM = 1e-8  # `inverse` iterates to 1e-10 mm and accepts up to this
# Direct kinematics below this closure condition (`motion.closure_condition`, σ_min/σ_max of
# the passive variables' B) is flagged DK_SINGULAR, not solved: the tripod gimbal's is 1e-2 at
# home, 2e-5 at 0.09° of yaw from its singular configuration and 1e-12 at it.
SINGULAR_CLOSURE_BELOW = 1e-6
# ... or when the first-order error bound of the pose, residual / condition, exceeds this (mm):
# near a singular configuration Newton stops below a loose tolerance far from the root.
SINGULAR_ERROR_MM = 1e-3


class LoopStep(tuple):
    """One warm-started solve in plain values: (pose (n_pose,), q (n_q,) every pair variable,
    actuators (n_act,), residual mm, iterations, status DK_*)."""

    __slots__ = ()

    def __new__(cls, pose, q, actuators, residual, iterations, status):
        return super().__new__(cls, (pose, q, actuators, residual, iterations, status))

    pose = property(lambda s: s[0])
    q = property(lambda s: s[1])
    actuators = property(lambda s: s[2])
    residual = property(lambda s: s[3])
    iterations = property(lambda s: s[4])
    status = property(lambda s: s[5])


def _status(result: SolveResult) -> int:
    status = DK_OK
    if result.status & STATUS_NOT_FINITE:
        status |= DK_INVALID_INPUT
    if result.status & STATUS_SINGULAR:
        status |= DK_SINGULAR
    if result.status & STATUS_MAX_ITER:
        status |= DK_NOT_CONVERGED
    return status


@register_kind
@dataclass(frozen=True, eq=False)
class LoopClosure:
    """A compiled loop file (`hil.core.loops.rigfile.LoopFile`) behind the mechanism interface."""

    kind: ClassVar[str] = "loop_closure"
    estimator_defaults_origin: ClassVar[str] = "the loop-closure kind's documented choices (estimator_defaults)"
    loops: rigfile.LoopFile
    form: str = "fast"
    planar: bool = field(init=False)
    pose_coordinates: tuple = field(init=False)
    bodies: tuple = field(init=False)
    actuators: tuple = field(init=False)

    @classmethod
    def from_table(cls, reader) -> "LoopClosure":
        return cls(rigfile.from_table(reader))

    def __post_init__(self):
        lf, model = self.loops, self.loops.model
        planar = lf.pose_form == "planar"
        coords = PLANAR_POSE if planar else SPATIAL_POSE
        angles_leg, angles_platform = (("phi",), ("gamma",)) if planar else (("roll", "pitch"),) * 2
        legs = [b for b in lf.bodies if b.role == "leg"]
        bodies = tuple(Body(b.name, "platform" if b.role == "platform" else "leg",
                            angles_platform if b.role == "platform" else angles_leg,
                            legs.index(b) if b.role == "leg" else None, needed=False) for b in lf.bodies)
        actuators = tuple(Actuator(ref, "rotary" if ref.rpartition(".")[2] in _ROTARY_SLOTS else "prismatic")
                          for ref in lf.actuated)
        closed = model.direct(model.initial[model.actuated], model.initial)
        home_q = closed.q if closed.converged else model.initial
        home_t = model.platform_transform(home_q)
        for name, value in (("planar", planar), ("pose_coordinates", coords), ("bodies", bodies),
                            ("actuators", actuators), ("_solver", LoopSolver(model, self.form)),
                            ("_home_q", home_q), ("_home_z", float(home_t[2, 3])),
                            ("_links", tuple(b.link for b in lf.bodies))):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "_home_pose", pose_of_transform(home_t, lf.pose_form))
        object.__setattr__(self, "base_joints_mm", self._element_points(lf.base_joints))
        object.__setattr__(self, "platform_joints_mm", self._element_points(lf.platform_joints))

    def _element_points(self, refs) -> np.ndarray:
        pts = [self.loops.model.elements[r.partition(".")[0]][r.partition(".")[2]][:3, 3] for r in refs]
        arr = np.array(pts, dtype=float).reshape(len(pts), 3)
        return arr[:, :2] if self.planar else arr

    # --- the warm-started solves (the plant's and the trajectory's entry points) -------------

    @property
    def solver_form(self) -> str:
        """"fast" (the C form) or "reference" (Python: asked for, or the library is not built)."""
        return self._solver.form

    @property
    def home_pose(self) -> np.ndarray:
        """The platform pose of the file's assembly (the pairs' `initial` values), mm + rad."""
        return self._home_pose.copy()

    @property
    def home_q(self) -> np.ndarray:
        """Every pair variable of the file's assembly, closed (mm, rad; `loops.model.variable_names`)."""
        return self._home_q.copy()

    def _step(self, result: SolveResult) -> LoopStep:
        model = self.loops.model
        ok = solved(result)
        pose = pose_of_transform(self._solver.platform_rows(result.q), self.loops.pose_form) if ok else \
            np.full(len(self.pose_coordinates), np.nan)
        q = result.q if ok else np.full_like(result.q, np.nan)
        return LoopStep(pose, q, q[model.actuated], float(result.residual), int(result.iterations), _status(result))

    def solve_direct(self, actuators, guess_q, *, iterations: int = 50, tol_mm: float = 1e-10) -> LoopStep:
        """Direct kinematics of one sample warm-started at `guess_q` (every pair variable, e.g.
        the previous sample's `LoopStep.q`)."""
        acts = np.asarray(actuators, dtype=float)
        # a sum is NaN or infinite when an entry is (or, harmlessly, when absurd values overflow)
        if not (math.isfinite(acts.sum()) and math.isfinite(np.sum(guess_q))):
            n = len(self.loops.model.variable_names)
            return LoopStep(np.full(len(self.pose_coordinates), np.nan), np.full(n, np.nan), acts, math.nan, 0,
                            DK_INVALID_INPUT)
        raw = self._solver.direct(acts, guess_q, tol=tol_mm, max_iterations=iterations)
        step = self._step(raw)
        if step.status != DK_OK:
            return step
        # the solver's condition of B at the last iterate (the reference's SVD; the C form's
        # Cholesky pivots, about twice it): `motion.closure_condition` at no extra cost
        condition = 1.0 / raw.condition
        if SINGULAR_CLOSURE_BELOW <= condition and step.residual > SINGULAR_ERROR_MM * condition:
            # converged to `tol_mm` but ill-conditioned: iterate on to the error bound (Newton's
            # steps are still sound at this condition), counting the extra steps
            raw = self._solver.direct(acts, step.q, tol=0.5 * SINGULAR_ERROR_MM * condition, max_iterations=iterations)
            more = self._step(raw)
            step = LoopStep(more.pose, more.q, more.actuators, more.residual, step.iterations + more.iterations,
                            more.status)
            if step.status != DK_OK:
                return step
            condition = 1.0 / raw.condition
        if condition < SINGULAR_CLOSURE_BELOW or step.residual > SINGULAR_ERROR_MM * condition:
            n = len(step.q)
            return LoopStep(np.full(len(self.pose_coordinates), np.nan), np.full(n, np.nan), acts, step.residual,
                            step.iterations, DK_SINGULAR)
        return step

    def solve_inverse(self, pose, guess_q=None, guess_pose=None, *, iterations: int = 30,
                      tol_mm: float = 1e-10, accept_mm: float = 0.0) -> LoopStep:
        """Inverse kinematics of one pose (mm, rad), walked from `guess_pose` with its variables
        `guess_q` (the previous sample's), or from the home assembly when not given; iterated to
        `tol_mm`, and taken as assembled within `accept_mm` (`motion.inverse_walk`)."""
        if guess_q is None:
            guess_q, guess_pose = self._home_q, self._home_pose
        elif guess_pose is None:
            guess_pose = pose_of_transform(self.loops.model.platform_transform(guess_q), self.loops.pose_form)
        result = inverse_walk(self._solver, self.loops.pose_form, self._home_z, pose, guess_pose, guess_q,
                              tol=tol_mm, max_iterations=iterations, accept_mm=accept_mm)
        return self._step(result)

    # --- the interface ----------------------------------------------------------------------

    @property
    def dof(self) -> int:
        return len(self.pose_coordinates)

    @property
    def capabilities(self) -> frozenset[str]:
        return frozenset()

    def estimator_defaults(self, workspace: dict | None = None) -> dict:
        """Documented choices, not from a paper: tau = 0.93, Q = diag(0.001, 0.005), R = 1.5 deg²
        for every body; one leg set of every leg body (the configuration needs at least two);
        NR from the centre of the rig's [workspace], else the file's home assembly."""
        n = len(self.bodies)
        legs = sum(1 for b in self.bodies if b.role == "leg")
        names = [c.edge_name for c in self.pose_coordinates]
        if workspace and all(k in workspace for k in names):
            guess = tuple(float(sum(workspace[k]) / 2) for k in names)
        else:
            guess = tuple(float(v) for v in pose_to_edge(self, self._home_pose))
        return dict(tau=(0.93,) * n, kalman_q=((0.001, 0.005),) * n, kalman_r=(1.5,) * n,
                    lls_leg_sets=(tuple(range(1, max(legs, 2) + 1)),), nr_initial_guess=guess)

    def _each(self, poses):
        poses = np.asarray(poses, dtype=float)
        flat = poses.reshape(-1, poses.shape[-1])
        return poses.shape[:-1], flat

    def inverse(self, pose) -> InverseResult:
        shape, flat = self._each(pose)
        n_b, n_j = len(self.bodies), len(self.loops.platform_joints)
        acts = np.full((len(flat), len(self.actuators)), np.nan)
        rot = np.full((len(flat), n_b, 3, 3), np.nan)
        joints = np.full((len(flat), n_j, 3), np.nan)
        ok = np.zeros(len(flat), dtype=bool)
        pj = np.zeros((n_j, 3))
        pj[:, :self.platform_joints_mm.shape[1] if n_j else 0] = self.platform_joints_mm
        for i, p in enumerate(flat):
            step = self.solve_inverse(p, accept_mm=INVERSE_TOL_MM)
            if step.status != DK_OK:
                continue
            ok[i] = True
            acts[i] = step.actuators
            model = self.loops.model
            for b, link in enumerate(self._links):
                rot[i, b] = model.link_transform(link, step.q)[:3, :3]
            t = self._solver.platform_rows(step.q)
            joints[i] = pj @ t[:3, :3].T + t[:3, 3]
        return InverseResult(acts.reshape(shape + acts.shape[1:]), rot.reshape(shape + rot.shape[1:]),
                             joints.reshape(shape + joints.shape[1:]), ok.reshape(shape))

    def lengths(self, pose) -> np.ndarray:
        """`inverse(pose).actuators` alone (..., n_act), NaN where it does not assemble: the
        plant's and the trajectories' hot call, without the bodies' rotations and the joints."""
        shape, flat = self._each(pose)
        acts = np.full((len(flat), len(self.actuators)), np.nan)
        for i, p in enumerate(flat):
            step = self.solve_inverse(p, accept_mm=INVERSE_TOL_MM)
            if step.status == DK_OK:
                acts[i] = step.actuators
        return acts.reshape(shape + acts.shape[1:])

    def _local(self, pose, links=None):
        step = self.solve_inverse(pose, accept_mm=INVERSE_TOL_MM)
        if step.status != DK_OK:
            return None
        return local(self.loops.model, step.q, pose, self.loops.pose_form, self._links if links is None else links,
                     self._home_z)

    def jacobian(self, pose) -> np.ndarray:
        shape, flat = self._each(pose)
        out = np.full((len(flat), len(self.actuators), len(self.pose_coordinates)), np.nan)
        for i, p in enumerate(flat):
            loc = self._local(p, links=())  # dq/dpose only: no link frames
            if loc is not None:
                out[i] = loc.dq_dpose[self.loops.model.actuated]
        return out.reshape(shape + out.shape[1:])

    def singularity(self, pose) -> np.ndarray:
        return inverse_condition(self, self.jacobian(pose), self.loops.model.length_scale)

    def _motion(self, pose, pose_dot, pose_ddot):
        """Per sample: (Local at pose, Local at pose ± H_RATE·pose_dot), for rates and accelerations."""
        pose, pd, pdd = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (pose, pose_dot, pose_ddot)))
        shape = pose.shape[:-1]
        n = pose.shape[-1]
        out = []
        for p, v, a in zip(pose.reshape(-1, n), pd.reshape(-1, n), pdd.reshape(-1, n)):
            out.append((self._local(p), self._local(p + H_RATE * v), self._local(p - H_RATE * v), v, a))
        return shape, out

    def body_motion(self, pose, pose_dot, pose_ddot) -> BodyMotion:
        shape, samples = self._motion(pose, pose_dot, pose_ddot)
        n_b = len(self.bodies)
        rot = np.full((len(samples), n_b, 3, 3), np.nan)
        omega = np.full((len(samples), n_b, 3), np.nan)
        alpha = np.full((len(samples), n_b, 3), np.nan)
        for i, (loc, plus, minus, v, a) in enumerate(samples):
            if loc is None or plus is None or minus is None:
                continue
            w = loc.angular_rates()
            dw = (plus.angular_rates() - minus.angular_rates()) / (2 * H_RATE)
            rot[i] = loc.frames[:, :3, :3]
            omega[i] = w @ v
            alpha[i] = w @ a + dw @ v
        return BodyMotion(rot.reshape(shape + (n_b, 3, 3)), omega.reshape(shape + (n_b, 3)),
                          alpha.reshape(shape + (n_b, 3)))

    def point_motion(self, pose, pose_dot, pose_ddot, body: int, point_body_mm):
        shape, samples = self._motion(pose, pose_dot, pose_ddot)
        point = np.append(np.asarray(point_body_mm, dtype=float), 1.0)
        pos, vel, acc = (np.full((len(samples), 3), np.nan) for _ in range(3))
        for i, (loc, plus, minus, v, a) in enumerate(samples):
            if loc is None or plus is None or minus is None:
                continue
            jac = np.einsum("kab,b->ak", loc.dframes[body][:, :3, :], point)
            djac = (np.einsum("kab,b->ak", plus.dframes[body][:, :3, :], point)
                    - np.einsum("kab,b->ak", minus.dframes[body][:, :3, :], point)) / (2 * H_RATE)
            pos[i] = (loc.frames[body] @ point)[:3]
            vel[i] = jac @ v
            acc[i] = jac @ a + djac @ v
        return tuple(x.reshape(shape + (3,)) for x in (pos, vel, acc))

    def body_angles(self, pose) -> np.ndarray:
        rot = self.inverse(pose).rotations
        if self.planar:
            return np.arctan2(rot[..., 1, 0], rot[..., 0, 0])
        roll = np.arctan2(rot[..., 2, 1], rot[..., 2, 2])
        pitch = np.arcsin(np.clip(-rot[..., 2, 0], -1.0, 1.0))
        return np.stack([roll, pitch], axis=-1).reshape(rot.shape[:-3] + (2 * len(self.bodies),))

    def forward_nr(self, actuators, guess, iterations: int = 3, tol_mm: float = 1e-6) -> ForwardResult:
        """Direct kinematics by the loop iteration, at most `iterations` steps from the assembly
        at the pose `guess` (its variables by inverse kinematics walked from the home assembly)."""
        acts, guess = np.broadcast_arrays(np.asarray(actuators, dtype=float)[..., None, :],
                                          np.asarray(guess, dtype=float)[..., :, None])
        acts, guess = acts[..., 0, :], guess[..., :, 0]
        shape = acts.shape[:-1]
        fa, fg = acts.reshape(-1, acts.shape[-1]), guess.reshape(-1, guess.shape[-1])
        pose = np.full((len(fa), len(self.pose_coordinates)), np.nan)
        residual = np.full(len(fa), np.nan)
        status = np.zeros(len(fa), dtype=np.int64)
        iters = np.zeros(len(fa), dtype=np.int64)
        for i, (a, g) in enumerate(zip(fa, fg)):
            start = self.solve_inverse(g, accept_mm=INVERSE_TOL_MM) if np.all(np.isfinite(g)) else None
            q0 = start.q if start is not None and start.status == DK_OK else self._home_q
            step = self.solve_direct(a, q0, iterations=iterations, tol_mm=tol_mm)
            pose[i], residual[i], status[i], iters[i] = step.pose, step.residual, step.status, step.iterations
        return ForwardResult(pose.reshape(shape + pose.shape[1:]), residual.reshape(shape), status.reshape(shape),
                             iters.reshape(shape))

    def forward_nr_float(self, actuators, guess, iterations: int = 3, tol_mm: float = 1e-6) -> ForwardSample:
        r = self.forward_nr(np.array(actuators, dtype=float), np.array(guess, dtype=float), iterations, tol_mm)
        return ForwardSample(tuple(float(v) for v in r.pose), float(r.residual), int(r.status), int(r.iterations))

    def forward_all(self, actuators) -> ForwardResult:
        raise NotImplementedError("the loop-closure kind solves by iteration from a warm start; it does not "
                                  "enumerate assembly modes")

    def forward_orientation(self, angles, legs=None, **options) -> ForwardResult:
        raise NotImplementedError("the loop-closure kind has no orientation-based direct kinematics")

    def sample_workspace(self, rng: np.random.Generator, n: int, workspace: dict) -> np.ndarray:
        names = [c.edge_name for c in self.pose_coordinates]
        lo = np.array([workspace[k][0] for k in names])
        hi = np.array([workspace[k][1] for k in names])
        out: list[np.ndarray] = []
        for _ in range(50):
            draw = pose_from_edge(self, rng.uniform(lo, hi, size=(max(n, 8), len(names))))
            ok = self.inverse(draw).reachable
            out.extend(draw[ok])
            if len(out) >= n:
                return np.array(out[:n])
        raise ValueError(f"{self.kind}: fewer than {n} of the workspace's poses assemble; narrow the [workspace]")

    def platform_transform(self, pose) -> np.ndarray:
        """The platform frame (4×4) in the base frame of one pose (mm, rad)."""
        return transform_of_pose(pose, self.loops.pose_form, self._home_z)
