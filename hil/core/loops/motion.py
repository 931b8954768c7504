"""Poses, rates and warm-started solves of a compiled loop mechanism (`LoopModel`): what the
loop-closure kind (hil/core/kinematics) builds its interface on, in the core's units (mm, rad).

- A pose is the platform link's frame in the base frame: "spatial" (x, y, z, roll, pitch, yaw),
  R = Rz(yaw)·Ry(pitch)·Rx(roll); "planar" (x, y, gamma), R = Rz(gamma), the platform frame's
  z and its origin's height those of the home assembly.
- `LoopSolver` runs the tripod paper's iteration (eqs. 4-12) through the C fast form when its
  library is built (`hil.core.loops.fast`, tested equal to the reference) and the Python
  reference (`hil.core.loops.closure.solve`) otherwise, or when asked (`form="reference"`).
  Every solve takes its warm start explicitly (the previous sample's variables along a
  trajectory, eq. 4's r̄), so the emulator's plant can step it sample by sample.
- Inverse kinematics without a warm start walks from the home assembly to the pose in short
  steps (a continuation), so the answer for a pose is the branch connected to the file's
  assembly and does not depend on where a batch happened to be.
- Rates: at a closed configuration the closure Jacobian J_c (eq. 11's B over every variable)
  and the platform's J_p give dq/dpose from [J_c; J_p]·dq = [0; dT(pose)], exact to first
  order; body angular velocities and point velocities follow. Accelerations add the change of
  those maps along the motion, by a central difference of the exact first-order map.
Pure functions and frozen data over numpy arrays: no clocks, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hil.core.loops.closure import (STATUS_CONVERGED, STATUS_NOT_FINITE, STATUS_SINGULAR, SolveResult,
                                    chain_and_derivatives, closure_system)
from hil.core.loops.fast import FastLoops, LoopLibraryError
from hil.core.loops.model import LoopModel

FORMS = ("fast", "reference")
# continuation steps of an inverse solve from the home assembly: mm as a fraction of the
# model's length scale, and rad
STEP_LENGTH = 0.25
STEP_ANGLE_RAD = 0.25
# along the motion, the first-order maps' change by central differences: pose steps of
# H_RATE times the rate (per s), small against the mechanism, large against the solve's 1e-12
H_RATE = 1e-4


def pose_size(form: str) -> int:
    return 3 if form == "planar" else 6


def _rpy(roll, pitch, yaw) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _skew(axis: int) -> np.ndarray:
    k = np.zeros((3, 3))
    i, j = (axis + 1) % 3, (axis + 2) % 3
    k[i, j], k[j, i] = -1.0, 1.0
    return k


def transform_of_pose(pose, form: str, home_z: float = 0.0) -> np.ndarray:
    """The platform frame (4×4) in the base frame of one pose (mm, rad)."""
    t = np.eye(4)
    if form == "planar":
        x, y, g = (float(v) for v in pose)
        t[:3, :3] = _rpy(0.0, 0.0, g)
        t[:3, 3] = (x, y, home_z)
    else:
        t[:3, :3] = _rpy(*(float(v) for v in pose[3:6]))
        t[:3, 3] = [float(v) for v in pose[:3]]
    return t


def pose_of_transform(t: np.ndarray, form: str) -> np.ndarray:
    r = t[:3, :3]
    if form == "planar":
        return np.array([t[0, 3], t[1, 3], math.atan2(r[1, 0], r[0, 0])])
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    return np.array([t[0, 3], t[1, 3], t[2, 3], math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])])


def transform_derivatives(pose, form: str, home_z: float = 0.0) -> np.ndarray:
    """dT/dpose (n_pose, 4, 4) of `transform_of_pose`, analytically."""
    n = pose_size(form)
    d = np.zeros((n, 4, 4))
    for k in range(2 if form == "planar" else 3):
        d[k, k, 3] = 1.0
    if form == "planar":
        d[2, :3, :3] = _skew(2) @ _rpy(0.0, 0.0, float(pose[2]))
        return d
    roll, pitch, yaw = (float(v) for v in pose[3:6])
    rz, ry, rx = _rpy(0, 0, yaw), _rpy(0, pitch, 0), _rpy(roll, 0, 0)
    d[3, :3, :3] = rz @ ry @ rx @ _skew(0)
    d[4, :3, :3] = rz @ ry @ _skew(1) @ rx
    d[5, :3, :3] = _skew(2) @ rz @ ry @ rx
    return d


def _vec(w: np.ndarray) -> np.ndarray:
    return np.array([w[2, 1], w[0, 2], w[1, 0]])


@dataclass(frozen=True)
class Local:
    """First-order kinematics at one assembled pose: the variables `q`, dq/dpose (n_q, n_pose),
    every listed link's frame (n_links, 4, 4) and its derivative by the pose (n_links, n_pose, 4, 4)."""

    q: np.ndarray
    dq_dpose: np.ndarray
    frames: np.ndarray
    dframes: np.ndarray

    def angular_rates(self) -> np.ndarray:
        """Ω (n_links, 3, n_pose): a link's angular velocity (base frame) per unit pose rate."""
        out = np.empty((len(self.frames), 3, self.dq_dpose.shape[1]))
        for b, (t, dt) in enumerate(zip(self.frames, self.dframes)):
            for k in range(dt.shape[0]):
                out[b, :, k] = _vec(dt[k, :3, :3] @ t[:3, :3].T)
        return out


class LoopSolver:
    """A model's solves with a warm start; `form` "fast" (C, when built) or "reference"."""

    def __init__(self, model: LoopModel, form: str = "fast"):
        self.model = model
        self.fast = None
        if form == "fast":
            try:
                self.fast = FastLoops(model)
            except (LoopLibraryError, ValueError):
                self.fast = None  # not built, or beyond the C sizes: the reference solves it
        self.form = "fast" if self.fast is not None else "reference"

    def direct(self, actuated, guess_q, *, tol: float, max_iterations: int) -> SolveResult:
        if self.fast is not None:
            return self.fast.direct(actuated, guess_q, tol=tol, max_iterations=max_iterations)
        return self.model.direct(actuated, guess_q, tol=tol, max_iterations=max_iterations)

    def platform_rows(self, q) -> np.ndarray:
        """The platform frame's top rows (3×4) at q: all `pose_of_transform` reads."""
        return self.fast.platform_rows(q) if self.fast is not None else self.model.platform_transform(q)[:3]

    def inverse(self, platform, guess_q, *, tol: float, max_iterations: int) -> SolveResult:
        if self.fast is not None:
            return self.fast.inverse(platform, guess_q, tol=tol, max_iterations=max_iterations)
        return self.model.inverse(platform, guess_q, tol=tol, max_iterations=max_iterations)


def closure_condition(model: LoopModel, q: np.ndarray) -> float:
    """σ_min/σ_max of the direct kinematics' closure Jacobian (eq. 11's B over the passive
    variables) at q: 0 where the actuators no longer fix the mechanism to first order. The
    iteration itself cannot tell: next to a singular configuration Newton still creeps below a
    loose tolerance (linearly), with the error in the free direction far above its residual."""
    n = len(model.variable_names)
    columns = np.full(n, -1)
    passive = model.passive
    columns[passive] = np.arange(int(passive.sum()))
    b, _ = closure_system(model.circuits, q, columns, model.length_scale)
    s = np.linalg.svd(b, compute_uv=False)
    k = int(passive.sum())
    return float(s[k - 1] / s[0]) if k and s[0] > 0 else 0.0


def solved(result: SolveResult, accept_mm: float = 0.0) -> bool:
    """Converged (to its tolerance, or to `accept_mm`), not singular, finite."""
    if result.status & (STATUS_SINGULAR | STATUS_NOT_FINITE):
        return False
    return bool(result.status & STATUS_CONVERGED) or result.residual <= accept_mm


def accepted(result: SolveResult, accept_mm: float) -> SolveResult:
    """`result` marked converged when its residual is within `accept_mm` (see `inverse_walk`)."""
    if solved(result, accept_mm) and not result.status & STATUS_CONVERGED:
        return SolveResult(result.q, result.residual, result.iterations, STATUS_CONVERGED, result.rank,
                           result.condition)
    return result


def inverse_walk(solver: LoopSolver, form: str, home_z: float, pose, start_pose, start_q, *,
                 tol: float = 1e-10, max_iterations: int = 30, accept_mm: float = 0.0) -> SolveResult:
    """Inverse kinematics of `pose` by steps along the straight line from an assembled
    `start_pose` (its variables `start_q`): the branch connected to the start. Each step
    iterates to `tol`; a step that ends above it but within `accept_mm` is taken as assembled
    (an overdetermined closure, such as a 3-RPS's, given a pose consistent only to its digits)."""
    pose = np.asarray(pose, dtype=float)
    start_pose = np.asarray(start_pose, dtype=float)
    if not np.all(np.isfinite(pose)):
        return SolveResult(np.full_like(start_q, np.nan), math.nan, 0, STATUS_NOT_FINITE, 0, math.inf)
    delta = pose - start_pose
    n = pose_size(form)
    angular = np.array([False, False, True] if n == 3 else [False] * 3 + [True] * 3)
    scale = np.where(angular, STEP_ANGLE_RAD, STEP_LENGTH * solver.model.length_scale)
    steps = max(1, int(math.ceil(float(np.max(np.abs(delta) / scale)))))
    q = np.asarray(start_q, dtype=float)
    result = None
    for k in range(1, steps + 1):
        target = transform_of_pose(start_pose + delta * (k / steps), form, home_z)
        # the intermediate steps need no deep convergence: a few iterations keep the branch
        budget = max_iterations if k == steps else min(max_iterations, 6)
        result = accepted(solver.inverse(target, q, tol=tol, max_iterations=budget), accept_mm)
        if result.status & STATUS_NOT_FINITE:
            return result
        # an intermediate pose only warm-starts the next: on an overdetermined closure (fewer
        # degrees of freedom than pose coordinates) the straight line leaves the constraint
        # and the step ends at its least-squares point, which is still the nearest start
        q = result.q
    return result


def local(model: LoopModel, q: np.ndarray, pose, form: str, links: tuple[str, ...], home_z: float = 0.0) -> Local:
    """First-order kinematics at an assembled configuration q (its platform pose `pose`)."""
    n = len(model.variable_names)
    columns = np.arange(n)
    jc, _ = closure_system(model.circuits, q, columns, model.length_scale)
    weight = np.array([1.0, 1.0, 1.0, 1.0 / model.length_scale])
    _, dp = chain_and_derivatives(list(model.platform_path), q, columns)
    jp = (dp[:, :3, :] * weight).reshape(n, 12).T
    dt = transform_derivatives(pose, form, home_z)
    rhs_p = (dt[:, :3, :] * weight).reshape(len(dt), 12).T
    a = np.vstack([jc, jp])
    rhs = np.vstack([np.zeros((jc.shape[0], len(dt))), rhs_p])
    dq = np.linalg.lstsq(a, rhs, rcond=None)[0]
    frames, dframes = [], []
    for link in links:
        t, d = chain_and_derivatives(list(model.link_paths[link]), q, columns)
        frames.append(t)
        dframes.append(np.einsum("jab,jk->kab", d, dq))
    return Local(q, dq, np.array(frames), np.array(dframes))
