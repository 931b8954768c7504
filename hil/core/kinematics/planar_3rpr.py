"""Planar 3-RPR parallel mechanism: inverse kinematics, body motion, Newton-Raphson
and all assembly modes of the direct kinematics.

Pose ``(x_mm, y_mm, gamma_rad)``: position of the platform frame origin {2} in the
base frame {1} and the platform rotation (radians inside the maths, degrees only at
the edges). Every function is vectorised over leading axes of its array arguments.

Bodies: ``leg1..leg3`` (frame origin at base joint J_k,1, x axis towards J_k,2, i.e.
{1} rotated by phi_k) and ``platform`` (origin {2}, {1} rotated by gamma).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hil.core.estimation.lls import leg_geometry, lls_batch, lls_leg_row
from hil.core.kinematics import register_kind
from hil.core.kinematics._planar_3rpr_dynamics import PlanarDynamics, PlanarDynamicsModel
from hil.core.kinematics._planar_3rpr_kinematics import (  # noqa: F401  (the kind's public names, re-exported)
    body_motion,
    DEFAULT_TOL_MM,
    forward_all,
    forward_all_batch,
    forward_nr,
    forward_nr_float,
    inverse,
    KinematicsError,
    length_errors,
    platform_joints,
    point_kinematics,
    sextic,
    _along_z,
    _forward_nr,
    _nr_evaluate,
    _SINGULAR_LIMIT,
    _rz,
)
from hil.core.kinematics.interface import (
    GeometryByValue,
    DK_INVALID_INPUT,
    DK_NOT_CONVERGED,
    DK_OK,
    DK_SINGULAR,
    PLANAR_POSE,
    Actuator,
    Body,
    BodyMotion,
    ForwardResult,
    ForwardSample,
    InverseResult,
    inverse_condition,
    pose_from_edge,
    pose_names,
)

BODY_NAMES = ("leg1", "leg2", "leg3", "platform")


@register_kind
@dataclass(frozen=True, eq=False)
class Planar3RPR(PlanarDynamics, GeometryByValue):
    """Geometry of a planar 3-RPR: base joints in {1}, platform joints in {2}, mm; and the
    bench's dynamic model where the rig file gives one (`_planar_3rpr_dynamics`)."""

    base_joints_mm: np.ndarray  # (3, 2): 1p_1J_k,1
    platform_joints_mm: np.ndarray  # (3, 2): 2p_2J_k,2
    # None: the kind is kinematic, its capabilities without "dynamics" (the rig switch)
    dynamics_model: PlanarDynamicsModel | None = None

    kind = "planar_3rpr"
    planar = True  # bodies turn about the plane normal; eq. (3) needs in-plane gravity
    pose_names = ("x_mm", "y_mm", "gamma_deg")
    body_names = BODY_NAMES
    n_actuators = 3
    # Values the streaming estimators read as plain floats (no per-sample numpy).
    _floats: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        a = np.array(self.base_joints_mm, dtype=float).reshape(3, 2)
        b = np.array(self.platform_joints_mm, dtype=float).reshape(3, 2)
        a.setflags(write=False)
        b.setflags(write=False)
        object.__setattr__(self, "base_joints_mm", a)
        object.__setattr__(self, "platform_joints_mm", b)
        object.__setattr__(self, "_floats", (tuple(map(float, a.ravel())), tuple(map(float, b.ravel()))))

    @classmethod
    def from_table(cls, reader) -> "Planar3RPR":
        a = reader.matrix("base_joints_mm", (3, 2), limit_abs=1e5)
        b = reader.matrix("platform_joints_mm", (3, 2), limit_abs=1e5)
        geom = cls(a, b, PlanarDynamicsModel.from_table(reader))
        # A degenerate (collinear) platform or base makes every pose singular.
        for key, pts in (("base_joints_mm", a), ("platform_joints_mm", b)):
            d1, d2 = pts[1] - pts[0], pts[2] - pts[0]
            area2 = abs(d1[0] * d2[1] - d1[1] * d2[0])
            scale = max(np.dot(d1, d1), np.dot(d2, d2), 1e-300)
            if area2 < 1e-6 * scale:
                reader.fail(key, "the three joints are collinear (degenerate triangle)")
        return geom

    @staticmethod
    def check_rig(rig, reader) -> None:
        """The workspace centre must be reachable with the actuators: catches geometry and
        actuator lengths given in different units (m vs mm) or a misplaced workspace."""
        ws = rig.workspace
        if ws is None:  # a rig for `hil kin` only
            return
        centre = np.array([sum(ws["x_mm"]) / 2, sum(ws["y_mm"]) / 2, math.radians(sum(ws["gamma_deg"]) / 2)])
        lengths = inverse(rig.mechanism, centre)[0]
        lim = rig.length_limits_mm()
        bad = [k for k in range(3) if not lim[k, 0] <= lengths[k] <= lim[k, 1]]
        if bad:
            k = bad[0]
            reader.fail(
                "workspace",
                f"its centre needs {rig.actuators[k].name} at {lengths[k]:.1f} mm, outside the actuator "
                f"range [{lim[k, 0]:g}, {lim[k, 1]:g}] mm (geometry, workspace and actuators in mm?)",
            )

    def body_index(self, body: str | int) -> int:
        if isinstance(body, (int, np.integer)):
            if not 0 <= int(body) < 4:
                raise ValueError(f"body index {body} not in 0..3")
            return int(body)
        try:
            return BODY_NAMES.index(body)
        except ValueError:
            raise ValueError(f"unknown body {body!r}; expected one of {BODY_NAMES}") from None

    # --- the mechanism interface (hil/core/kinematics/interface.py) ------------------------------
    # Every method delegates to the module's reference functions below: no second copy.

    pose_coordinates = PLANAR_POSE
    bodies = (
        Body("leg1", "leg", ("phi",), 0), Body("leg2", "leg", ("phi",), 1), Body("leg3", "leg", ("phi",), 2),
        Body("platform", "platform", ("gamma",)),
    )
    actuators = (Actuator("leg1", "prismatic"), Actuator("leg2", "prismatic"), Actuator("leg3", "prismatic"))
    _kinematic_capabilities = frozenset({"forward_all", "forward_orientation"})

    @property
    def capabilities(self) -> frozenset:
        """With "dynamics" only where the rig file gives the dynamic model (the rig switch)."""
        caps = self._kinematic_capabilities
        return caps if self.dynamics_model is None else caps | {"dynamics"}

    # |det J| / (product of row norms) below which NR stops: the firmware's generated config
    # carries the same limit.
    nr_singular_limit = _SINGULAR_LIMIT
    estimator_defaults_origin = "paper eqs. (23)-(24)"

    @classmethod
    def estimator_defaults(cls, workspace: dict | None = None) -> dict:
        """The paper's settings, whatever the workspace: tau = 0.93 for every body (Section
        3.2); Kalman Q = diag(0.001, 0.005) for every body and R = 3.75, 0.5, 3.75, 1.5 deg²
        for leg 1, 2, 3 and the platform (eq. 23); leg sets [1, 3] (the base case, Fig. 8) and
        [1, 2, 3] (the fusion, Fig. 10); NR from (230 mm, 150 mm, 45°) (eq. 24)."""
        return dict(tau=(0.93, 0.93, 0.93, 0.93), kalman_q=((0.001, 0.005),) * 4, kalman_r=(3.75, 0.5, 3.75, 1.5),
                    lls_leg_sets=((1, 3), (1, 2, 3)), nr_initial_guess=(230.0, 150.0, 45.0))

    @property
    def dof(self) -> int:
        return 3

    def inverse(self, pose) -> InverseResult:
        lengths, phi, joints = inverse(self, pose)
        angles = np.concatenate([phi, np.asarray(pose, dtype=float)[..., 2:3] + 0.0 * phi[..., :1]], axis=-1)
        joints3 = np.concatenate([joints, np.zeros(joints.shape[:-1] + (1,))], axis=-1)
        return InverseResult(lengths, _rz(angles), joints3, np.all(np.isfinite(lengths), axis=-1))

    def lengths(self, pose) -> np.ndarray:
        """Leg lengths (..., 3) mm, eq. (20), from the NR terms (`_nr_terms`): the estimators'
        check of a pose against the actuator range (`lengths_float` is its streaming form)."""
        pose = np.asarray(pose, dtype=float)
        zero = np.zeros(pose.shape[:-1])
        _, _, errs = _nr_evaluate(self._floats, pose[..., 0], pose[..., 1], pose[..., 2], (zero,) * 3, np.cos, np.sin)
        return np.stack(errs, axis=-1)

    def lengths_float(self, pose) -> tuple:
        """`lengths` for one pose in plain floats: `_nr_terms`' distance |p + R b_k − a_k| written
        out for the three legs (the streaming chain calls it per leg set and sample, where
        function calls cost more than the arithmetic); tested equal to `lengths`."""
        (a0, a1, a2, a3, a4, a5), (b0, b1, b2, b3, b4, b5) = self._floats
        x, y, g = pose[0], pose[1], pose[2]
        c, s = math.cos(g), math.sin(g)
        dx0, dy0 = x + (c * b0 - s * b1) - a0, y + (s * b0 + c * b1) - a1
        dx1, dy1 = x + (c * b2 - s * b3) - a2, y + (s * b2 + c * b3) - a3
        dx2, dy2 = x + (c * b4 - s * b5) - a4, y + (s * b4 + c * b5) - a5
        return (dx0 * dx0 + dy0 * dy0) ** 0.5, (dx1 * dx1 + dy1 * dy1) ** 0.5, (dx2 * dx2 + dy2 * dy2) ** 0.5

    def body_motion(self, pose, pose_dot, pose_ddot) -> BodyMotion:
        angle, rate, accel = body_motion(self, pose, pose_dot, pose_ddot)
        return BodyMotion(_rz(angle), _along_z(rate), _along_z(accel))

    def planar_body_motion(self, pose, pose_dot, pose_ddot):
        """The plain planar form of `body_motion`: angle, rate and angular acceleration about z
        (..., 4) for leg1..3 and the platform (the module function `body_motion`)."""
        return body_motion(self, pose, pose_dot, pose_ddot)

    def point_motion(self, pose, pose_dot, pose_ddot, body, point_body_mm):
        return point_kinematics(self, pose, pose_dot, pose_ddot, body, point_body_mm)

    def body_angles(self, pose) -> np.ndarray:
        _, phi, _ = inverse(self, pose)
        gamma = np.asarray(pose, dtype=float)[..., 2:3] + 0.0 * phi[..., :1]
        return np.concatenate([phi, gamma], axis=-1)

    def forward_nr(self, actuators, guess, iterations: int = 3, tol_mm: float = 1e-6) -> ForwardResult:
        """A sample that did not converge keeps its last iterate (finite), flagged
        DK_NOT_CONVERGED, plus DK_SINGULAR where a singular Jacobian stopped it early and
        DK_INVALID_INPUT where an input is not finite."""
        actuators = np.asarray(actuators, dtype=float)
        guess = np.asarray(guess, dtype=float)
        pose, done, steps, residual = _forward_nr(self, actuators, guess, iterations, tol_mm)
        invalid = ~(np.all(np.isfinite(actuators), axis=-1) & np.all(np.isfinite(guess), axis=-1))
        invalid = np.broadcast_to(invalid, done.shape)
        stopped_early = ~done & (steps < int(iterations)) & ~invalid
        status = np.where(done, DK_OK, DK_NOT_CONVERGED)
        status = status | np.where(stopped_early, DK_SINGULAR, 0) | np.where(invalid, DK_INVALID_INPUT, 0)
        return ForwardResult(pose, residual, status.astype(np.int64), steps)

    def forward_nr_float(self, lengths, guess, iterations: int = 3, tol_mm: float = DEFAULT_TOL_MM) -> ForwardSample:
        """The plain-float streaming form of `forward_nr` (the module function `forward_nr_float`)."""
        return forward_nr_float(self, lengths, guess, iterations, tol_mm)

    def forward_all(self, actuators) -> ForwardResult:
        """Every real assembly mode (sextic), sorted by gamma; zero modes when the legs cannot
        close. Lengths with infinitely many modes raise KinematicsError."""
        actuators = np.asarray(actuators, dtype=float)
        if actuators.shape != (3,):
            raise ValueError(f"forward_all takes one set of 3 lengths, got shape {actuators.shape}")
        modes = forward_all(self, actuators)
        pose = np.array([p for p, _ in modes], dtype=float).reshape(-1, 3)
        residual = np.array([r for _, r in modes], dtype=float)
        n = len(modes)
        return ForwardResult(pose, residual, np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64))

    def forward_all_batch(self, lengths, **kwargs):
        """The batch form of `forward_all` (the module function `forward_all_batch`)."""
        return forward_all_batch(self, lengths, **kwargs)

    def forward_orientation(self, angles, legs=None, cond_limit: float = 1e4) -> ForwardResult:
        """The paper's LLS (eqs. 7-22, hil.core.estimation.lls): (x, y) from the platform angle and
        the leg angles of `legs` (0-based, at least two; all three = the fusion of eqs. 21-22);
        gamma is the measured platform angle. `residual` is the largest distance (mm) of a used
        leg's platform joint from the line its measured angle gives. DK_SINGULAR where the
        condition number exceeds `cond_limit` (parallel legs), DK_INVALID_INPUT on NaN."""
        angles = np.asarray(angles, dtype=float)
        legs = (0, 1, 2) if legs is None else tuple(int(k) for k in legs)
        gamma, phi = angles[..., 3], angles[..., :3]
        x, y, _, lls_status = lls_batch(self, gamma, phi, legs, cond_limit)
        pose = np.stack([x, y, np.where(np.isfinite(x), gamma, np.nan)], axis=-1)
        cg, sg = np.cos(gamma), np.sin(gamma)
        residual = np.zeros(gamma.shape)
        for lg, k in zip(leg_geometry(self._floats, legs), legs):
            nx, ny, nq = lls_leg_row(lg, cg, sg, phi[..., k], np.cos, np.sin)
            residual = np.maximum(residual, np.abs(nx * x + ny * y - nq))
        invalid = ~np.all(np.isfinite(angles[..., list(legs) + [3]]), axis=-1)
        status = np.where(invalid, DK_INVALID_INPUT, np.where(lls_status != 0, DK_SINGULAR, DK_OK))
        return ForwardResult(pose, residual, status.astype(np.int64), np.zeros(gamma.shape, dtype=np.int64))

    def jacobian(self, pose) -> np.ndarray:
        """dL/d(x, y, gamma): the gradient rows of the NR terms (`_nr_terms`) over |d_k|."""
        pose = np.asarray(pose, dtype=float)
        zero = np.zeros(pose.shape[:-1])
        rows, _, errs = _nr_evaluate(self._floats, pose[..., 0], pose[..., 1], pose[..., 2], (zero,) * 3,
                                     np.cos, np.sin)
        return np.stack([np.stack(r, axis=-1) / L[..., None] for r, L in zip(rows, errs)], axis=-2)

    def singularity(self, pose) -> np.ndarray:
        # The angular column in mm per rad of platform size: the platform's joint radius.
        return inverse_condition(self, self.jacobian(pose), self._platform_radius_mm)

    @property
    def _platform_radius_mm(self) -> float:
        b = self.platform_joints_mm
        return float(np.sqrt(np.mean(np.sum((b - b.mean(axis=0)) ** 2, axis=1))))

    def sample_workspace(self, rng, n: int, workspace: dict) -> np.ndarray:
        """Uniform in the box; a planar 3-RPR assembles at every pose (actuator limits are the
        rig's, not the kind's)."""
        lo = np.array([workspace[c][0] for c in pose_names(self)], dtype=float)
        hi = np.array([workspace[c][1] for c in pose_names(self)], dtype=float)
        return pose_from_edge(self, rng.uniform(lo, hi, (int(n), 3)))
