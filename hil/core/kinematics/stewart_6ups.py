"""6-UPS Stewart–Gough platform: inverse kinematics, body motion, Jacobian, Newton-Raphson
and the orientation-based direct kinematics (leg directions + platform roll and pitch).

Pose (mm, rad), `SPATIAL_POSE`: t = (x, y, z), the platform frame origin in the base frame,
and R = Rz(yaw)·Ry(pitch)·Rx(roll). Leg k joins the base joint b_k (base frame) to the
platform joint p_k (platform frame): d_k = t + R p_k − b_k, length |d_k|.

Leg frames and the U joint (one convention, used by `inverse`, `body_angles` and
`forward_orientation`): a_k is the U joint's first, base-fixed axis (unit; default the
horizontal tangent a_k = e_z × b_k / |e_z × b_k|). The leg's zero frame R0_k has columns
(x0, y0, a_k) with x0 = the vertical e_z made perpendicular to a_k and y0 = a_k × x0. The
leg's body frame is R_k = R0_k · Rz(u1) · Ry(u2): u1 turns about the base-fixed axis a_k,
u2 about the second axis, the leg's y axis, which the first rotation carries. The leg's x
axis is its direction: d_k/|d_k| = R0_k (cos u1 cos u2, sin u1 cos u2, −sin u2). With the
default axes, positive u1 tilts the leg outwards, positive u2 tilts it against a_k. The
spin about the leg axis is fixed by the U joint (the leg's angular velocity lies in the span
of a_k and its y axis); |u2| < 90° (the leg never lies along a_k, the U joint's own
singularity).

The batch forms work on blocks of `_BLOCK` samples in explicit component arithmetic; the
same term functions serve the plain-float streaming forms (`forward_nr_float`,
`forward_orientation_float`), tested equal to the batch forms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from hil.core.kinematics import register_kind
from hil.core.kinematics.interface import (
    GeometryByValue,
    DK_INVALID_INPUT,
    DK_NOT_CONVERGED,
    DK_SINGULAR,
    SPATIAL_POSE,
    Actuator,
    Body,
    BodyMotion,
    ForwardResult,
    ForwardSample,
    InverseResult,
    pose_from_edge,
    rigid_point_motion,
    wrap_angle,
)
from hil.core.kinematics import _stewart_6ups_motion as _motion
from hil.core.kinematics._stewart_6ups_geometry import geometry_constants, geometry_problem, plain_limits
from hil.core.kinematics import _stewart_6ups_newton_c as _newton_c
from hil.core.kinematics import _stewart_6ups_orientation_c as _orientation_c
from hil.core.kinematics import stewart_6ups_modes as _modes
# The term functions live in the kind's private modules; the names stay importable from here
# (tests and the kind's other modules use them).
from hil.core.kinematics._stewart_6ups_newton import (  # noqa: F401
    _nr_block,
    _nr_system,
    _nr_system_float,
    _solve6,
    _solve6_float,
)
from hil.core.kinematics._stewart_6ups_orientation import (  # noqa: F401
    _orientation_terms,
    _reachable,
    _second_minimum,
    orientation_sets_float,
)
from hil.core.kinematics._stewart_6ups_terms import (  # noqa: F401
    DEFAULT_TOL_MM,
    N_LEGS,
    _BLOCK,
    _IK_BLOCK,
    _PIVOT_LIMIT,
    _RANK_LIMIT,
    _ROWS5,
    _SECULAR_STEPS,
    _SMALL_BLOCK,
    _ArrayOps,
    _FloatOps,
    _cross3,
    _cross5,
    _dot3,
    _rows5,
    _rpy_terms,
    _sym_mul,
)

@register_kind
@dataclass(frozen=True, eq=False)
class Stewart6UPS(GeometryByValue):
    """Geometry of a 6-UPS: `base_joints_mm` (6, 3) in the base frame, `platform_joints_mm`
    (6, 3) in the platform frame, `u_axes` (6, 3) the U joints' first axes (None: tangential)."""

    base_joints_mm: np.ndarray
    platform_joints_mm: np.ndarray
    u_axes: np.ndarray | None = None

    kind: ClassVar[str] = "6ups"
    planar: ClassVar[bool] = False
    pose_coordinates: ClassVar[tuple] = SPATIAL_POSE
    bodies: ClassVar[tuple] = tuple(Body(f"leg{k + 1}", "leg", ("u1", "u2"), k) for k in range(N_LEGS)) + (
        Body("platform", "platform", ("roll", "pitch")),
    )
    actuators: ClassVar[tuple] = tuple(Actuator(f"L{k + 1}", "prismatic") for k in range(N_LEGS))
    # Names of the pre-interface registry (hil.core.kinematics' docstring).
    pose_names: ClassVar[tuple] = tuple(c.edge_name for c in SPATIAL_POSE)
    body_names: ClassVar[tuple] = tuple(b.name for b in bodies)
    n_actuators: ClassVar[int] = N_LEGS
    capabilities: ClassVar[frozenset] = frozenset({"forward_orientation", "forward_all"})
    estimator_defaults_origin: ClassVar[str] = "the 6ups kind's documented choices, Stewart6UPS.estimator_defaults"

    @classmethod
    def estimator_defaults(cls, workspace: dict | None = None) -> dict:
        """Documented choices, not from a paper (tune them with ``hil tune``): tau = 0.93 and
        Q = diag(0.001, 0.005) for every body, R = 1.5 deg² for every body (the planar paper's
        platform value); leg sets [1, 3, 5] and all six legs; NR from the centre of the rig's
        [workspace], else x = y = 0, z = 200 mm, level."""
        n, names = len(cls.bodies), [c.edge_name for c in cls.pose_coordinates]
        if workspace and all(k in workspace for k in names):
            guess = tuple(float(sum(workspace[k]) / 2) for k in names)
        else:
            guess = tuple(200.0 if k == "z_mm" else 0.0 for k in names)
        return dict(tau=(0.93,) * n, kalman_q=((0.001, 0.005),) * n, kalman_r=(1.5,) * n,
                    lls_leg_sets=(tuple(range(1, N_LEGS + 1, 2)), tuple(range(1, N_LEGS + 1))),
                    nr_initial_guess=guess)
    dof: ClassVar[int] = 6

    _floats: tuple = field(init=False, repr=False, compare=False)
    _frames: np.ndarray = field(init=False, repr=False, compare=False)
    _char_mm: float = field(init=False, repr=False, compare=False)
    # per-geometry constants of the component forms: each (6,) over the legs, contiguous
    _frame_columns: tuple = field(init=False, repr=False, compare=False)
    # `inverse`'s constants over (legs, 1): the platform joints' and base joints' components, the axes'
    _ik_columns: tuple = field(init=False, repr=False, compare=False)
    # `body_motion`'s constants as (rows, 1, legs): base joints (3 rows), U-joint axes (5 rows)
    _base_rows: np.ndarray = field(init=False, repr=False, compare=False)
    _axis_rows: np.ndarray = field(init=False, repr=False, compare=False)
    # the small-block forms' constants: platform joint components (legs,), base joints
    # (5, 1, legs), the zero frames R0_k[i, j] as (j, i, 1, legs); and their last legs (a memo)
    _platform_columns: tuple = field(init=False, repr=False, compare=False)
    _base_rows5: np.ndarray = field(init=False, repr=False, compare=False)
    _frame_rows: np.ndarray = field(init=False, repr=False, compare=False)
    _legs_memo: tuple | None = field(init=False, repr=False, compare=False, default=None)
    _base_platform: tuple = field(init=False, repr=False, compare=False)  # ((b_k), (p_k)) floats per leg

    def __post_init__(self):
        b = np.array(self.base_joints_mm, dtype=float)
        p = np.array(self.platform_joints_mm, dtype=float)
        a = None if self.u_axes is None else np.array(self.u_axes, dtype=float)
        for name, arr in (("base_joints_mm", b), ("platform_joints_mm", p), ("u_axes", a)):
            if arr is not None and (arr.shape != (N_LEGS, 3) or not np.all(np.isfinite(arr))):
                raise ValueError(f"6ups: {name} must be 6×3 finite numbers, got shape {arr.shape}")
        problem = geometry_problem(b, p, a)
        if problem:
            raise ValueError(f"6ups: {problem[0]}: {problem[1]}")
        for name, value in geometry_constants(b, p, a).items():
            object.__setattr__(self, name, value)

    @classmethod
    def from_table(cls, reader) -> "Stewart6UPS":
        b = reader.matrix("base_joints_mm", (N_LEGS, 3), limit_abs=1e5)
        p = reader.matrix("platform_joints_mm", (N_LEGS, 3), limit_abs=1e5)
        a = reader.matrix("u_axis", (N_LEGS, 3), required=False, limit_abs=1e5)
        problem = geometry_problem(b, p, a)
        if problem:
            reader.fail(*problem)
        return cls(b, p, a)

    @staticmethod
    def check_rig(rig, reader) -> None:
        """The workspace centre must be reachable with the actuators (catches m vs mm)."""
        ws = getattr(rig, "workspace", None)
        names = Stewart6UPS.pose_names
        if not ws or not all(n in ws for n in names):
            return
        centre = pose_from_edge(rig.mechanism, [sum(ws[n]) / 2 for n in names])
        lengths = rig.mechanism.lengths(centre)
        lim = rig.length_limits_mm()
        for k in range(N_LEGS):
            if not lim[k, 0] <= lengths[k] <= lim[k, 1]:
                reader.fail("workspace", f"its centre needs {rig.actuators[k].name} at {lengths[k]:.1f} mm, outside "
                            f"the actuator range [{lim[k, 0]:g}, {lim[k, 1]:g}] mm (geometry, workspace and actuators in mm?)")

    @classmethod
    def semi_regular(cls, base_radius_mm=150.0, platform_radius_mm=100.0, base_gap_deg=30.0,
                              platform_gap_deg=30.0) -> "Stewart6UPS":
        """The classic semi-regular hexagons: base joint pairs `base_gap_deg` apart around 0°,
        120°, 240°; platform pairs around 60°, 180°, 300°; leg k from a base pair to the
        neighbouring platform pair (the legs lean alternately)."""
        tb, tp = [], []
        for k in range(3):
            c = 120.0 * k
            tb += [c - base_gap_deg / 2, c + base_gap_deg / 2]
            tp += [c - 60.0 + platform_gap_deg / 2, c + 60.0 - platform_gap_deg / 2]
        tb, tp = np.radians(tb), np.radians(tp)
        b = np.column_stack([base_radius_mm * np.cos(tb), base_radius_mm * np.sin(tb), np.zeros(6)])
        p = np.column_stack([platform_radius_mm * np.cos(tp), platform_radius_mm * np.sin(tp), np.zeros(6)])
        return cls(b, p)

    # --- inverse kinematics ----------------------------------------------------------------

    def _legs_block(self, pose):
        """Components of d_k (m, 6) each, R p_k and R for a block of poses (m, 6)."""
        R = _rpy_terms(pose[:, 3], pose[:, 4], pose[:, 5], _ArrayOps)
        R = [c[:, None] for c in R]
        p, b = self.platform_joints_mm, self.base_joints_mm
        rp = [R[3 * i] * p[:, 0] + R[3 * i + 1] * p[:, 1] + R[3 * i + 2] * p[:, 2] for i in range(3)]
        d = [pose[:, i, None] + rp[i] - b[:, i] for i in range(3)]
        return d, rp, R

    def lengths(self, pose) -> np.ndarray:
        """Leg lengths |t + R p_k − b_k| (..., 6), mm: the fast part of `inverse`."""
        pose = _poses(pose)
        flat = pose.reshape(-1, 6)
        if len(flat) <= _SMALL_BLOCK:
            d = _motion.legs5(self, flat)[2]
            return np.sqrt(_dot3(d, d)).reshape(pose.shape[:-1] + (N_LEGS,))
        out = np.empty((len(flat), N_LEGS))
        for i in range(0, len(flat), _BLOCK):
            d, _, _ = self._legs_block(flat[i:i + _BLOCK])
            np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2], out=out[i:i + _BLOCK])
        return out.reshape(pose.shape[:-1] + (N_LEGS,))

    def lengths_float(self, pose) -> tuple:
        """`lengths` for one pose in plain floats (streaming), the same arithmetic."""
        x, y, z, roll, pitch, yaw = pose
        x, y, z = float(x), float(y), float(z)
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = _rpy_terms(float(roll), float(pitch), float(yaw), _FloatOps)
        sqrt, out = math.sqrt, []
        for (bx, by, bz), (px, py, pz) in self._base_platform:
            d0 = x + (r0 * px + r1 * py + r2 * pz) - bx
            d1 = y + (r3 * px + r4 * py + r5 * pz) - by
            d2 = z + (r6 * px + r7 * py + r8 * pz) - bz
            out.append(sqrt(d0 * d0 + d1 * d1 + d2 * d2))
        return tuple(out)

    def inverse(self, pose) -> InverseResult:
        """Lengths (..., 6) mm, rotations (..., 7, 3, 3) of leg1..leg6 and the platform, the
        platform joints in the base frame (..., 6, 3) and `reachable` (finite, positive
        lengths, no leg along its U joint's first axis); the component form is
        `_stewart_6ups_motion.inverse_arrays`."""
        pose = _poses(pose)
        shape = pose.shape[:-1]
        lengths, rot, joints, reach = _motion.inverse_arrays(self, pose.reshape(-1, 6))
        return InverseResult(lengths.reshape(shape + (N_LEGS,)), rot.reshape(shape + (N_LEGS + 1, 3, 3)),
                             joints.reshape(shape + (N_LEGS, 3)), reach.reshape(shape))

    def body_angles(self, pose) -> np.ndarray:
        """(u1, u2) of each leg, then the platform's (roll, pitch): (..., 14) rad;
        `body_angles_reference` from the leg vectors alone (no rotations built; tested equal)."""
        pose = _poses(pose)
        flat = pose.reshape(-1, 6)
        out = np.empty((len(flat), 2 * N_LEGS + 2))
        f = self._frame_columns
        with np.errstate(invalid="ignore", divide="ignore"):
            if len(flat) <= _SMALL_BLOCK:
                x = _motion.small_legs(self, flat)[4]
                F = self._frame_rows
                xr = F[:, 0] * x[0]
                xr += F[:, 1] * x[1]
                xr += F[:, 2] * x[2]
                out[:, 0:2 * N_LEGS:2] = np.arctan2(xr[1], xr[0])
                out[:, 1:2 * N_LEGS:2] = np.arctan2(-xr[2], np.hypot(xr[0], xr[1]))
            for i in range(0, len(flat) if len(flat) > _SMALL_BLOCK else 0, _BLOCK):
                d, _, _ = self._legs_block(flat[i:i + _BLOCK])
                L = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
                x = [c / L for c in d]
                # the leg direction in R0_k: R0_kᵀ x, f[3 j + i] = R0_k[i, j] over the legs
                xr = [f[3 * j] * x[0] + f[3 * j + 1] * x[1] + f[3 * j + 2] * x[2] for j in range(3)]
                o = out[i:i + _BLOCK]
                o[:, 0:2 * N_LEGS:2] = np.arctan2(xr[1], xr[0])
                o[:, 1:2 * N_LEGS:2] = np.arctan2(-xr[2], np.hypot(xr[0], xr[1]))
        out[:, 2 * N_LEGS:] = wrap_angle(flat[:, 3:5])
        return out.reshape(pose.shape[:-1] + (2 * N_LEGS + 2,))

    def body_angles_reference(self, pose) -> np.ndarray:
        """(u1, u2) of each leg, then the platform's (roll, pitch): (..., 14) rad."""
        pose = _poses(pose)
        rot = self.inverse(pose).rotations
        xr = np.einsum("kji,...kj->...ki", self._frames, rot[..., :N_LEGS, :, 0])  # leg direction in R0_k
        u1 = np.arctan2(xr[..., 1], xr[..., 0])
        u2 = np.arctan2(-xr[..., 2], np.hypot(xr[..., 0], xr[..., 1]))
        legs = np.stack([u1, u2], axis=-1).reshape(pose.shape[:-1] + (2 * N_LEGS,))
        return np.concatenate([legs, wrap_angle(pose[..., 3:5])], axis=-1)

    def leg_directions(self, leg_angles) -> np.ndarray:
        """Unit leg directions (..., 6, 3) in the base frame from (u1, u2) per leg (..., 12)."""
        u = np.asarray(leg_angles, dtype=float).reshape(np.shape(leg_angles)[:-1] + (N_LEGS, 2))
        c2 = np.cos(u[..., 1])
        local = np.stack([np.cos(u[..., 0]) * c2, np.sin(u[..., 0]) * c2, -np.sin(u[..., 1])], axis=-1)
        return np.einsum("kij,...kj->...ki", self._frames, local)

    # --- velocities and accelerations --------------------------------------------------------

    def body_motion(self, pose, pose_dot, pose_ddot) -> BodyMotion:
        """Rotations, angular velocities and accelerations (base frame) of the six legs and
        the platform from the pose and its first two time derivatives: the equations of
        `body_motion_reference` in component arithmetic (`_stewart_6ups_motion`)."""
        pose, pd, pdd = (np.asarray(v, dtype=float) for v in (pose, pose_dot, pose_ddot))
        if not pose.shape == pd.shape == pdd.shape:
            pose, pd, pdd = np.broadcast_arrays(pose, pd, pdd)
        shape = pose.shape[:-1]
        pose, pd, pdd = (v.reshape(-1, 6) for v in (pose, pd, pdd))
        inv = self.inverse(pose)
        omega, alpha = _motion.body_motion_arrays(self, pose, pd, pdd, inv.rotations, inv.platform_joints_mm)
        return BodyMotion(inv.rotations.reshape(shape + (N_LEGS + 1, 3, 3)), omega.reshape(shape + (N_LEGS + 1, 3)),
                          alpha.reshape(shape + (N_LEGS + 1, 3)))

    def body_motion_reference(self, pose, pose_dot, pose_ddot) -> BodyMotion:
        """The readable form of `body_motion` (the same rotations, angular velocities and
        accelerations; the equations in `_stewart_6ups_motion.body_motion_reference`)."""
        return _motion.body_motion_reference(self, pose, pose_dot, pose_ddot)

    def point_motion(self, pose, pose_dot, pose_ddot, body: int, point_body_mm):
        """Position, velocity and acceleration (mm, mm/s, mm/s², base frame) of a point fixed
        on body `body` (0..5 legs, whose frames sit at their base joints; 6 the platform)."""
        k = int(body)
        if not 0 <= k <= N_LEGS:
            raise ValueError(f"body index {body} not in 0..{N_LEGS}")
        pose, pd, pdd = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (pose, pose_dot, pose_ddot)))
        m = self.body_motion(pose, pd, pdd)
        R, w, a = m.rotations[..., k, :, :], m.angular_velocity[..., k, :], m.angular_acceleration[..., k, :]
        if k == N_LEGS:
            o, ov, oa = pose[..., :3], pd[..., :3], pdd[..., :3]
        else:
            o, ov, oa = self.base_joints_mm[k], 0.0, 0.0
        return rigid_point_motion(R, w, a, o, ov, oa, point_body_mm)

    # --- Jacobian and singularity ----------------------------------------------------------

    def _twist_jacobian(self, pose):
        """Rows [n_k, (R p_k) × n_k]: d length / d(t, ω), ω the platform's angular velocity."""
        inv = self.inverse(pose)
        rp = inv.platform_joints_mm - np.asarray(pose, dtype=float)[..., None, :3]
        n = (inv.platform_joints_mm - self.base_joints_mm) / inv.actuators[..., None]
        return np.concatenate([n, np.cross(rp, n)], axis=-1), inv

    def jacobian(self, pose) -> np.ndarray:
        """d lengths / d(x, y, z, roll, pitch, yaw) (..., 6, 6): `jacobian_reference` in
        component arithmetic from the legs' vectors (no rotations built; tested equal)."""
        pose = _poses(pose)
        flat = pose.reshape(-1, 6)
        out = np.empty((len(flat), N_LEGS, 6))
        if len(flat) <= _SMALL_BLOCK:
            R, rp, _, _, n = _motion.small_legs(self, flat)
            m = _cross5(rp, n)
            out.transpose(2, 0, 1)[:3] = n[:3]
            out[..., 3] = m[0] * R[0, 0, :, None] + m[1] * R[1, 0, :, None] + m[2] * R[2, 0, :, None]
            out[..., 4] = m[0] * -np.sin(flat[:, 5, None]) + m[1] * np.cos(flat[:, 5, None])
            out[..., 5] = m[2]
            return out.reshape(pose.shape[:-1] + (N_LEGS, 6))
        for i in range(0, len(flat), _BLOCK):
            blk = flat[i:i + _BLOCK]
            d, rp, R = self._legs_block(blk)
            L = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            n = [c / L for c in d]
            m = _cross3(rp, n)
            o = out[i:i + _BLOCK]
            o[..., 0], o[..., 1], o[..., 2] = n
            o[..., 3] = m[0] * R[0] + m[1] * R[3] + m[2] * R[6]
            o[..., 4] = m[0] * -np.sin(blk[:, 5, None]) + m[1] * np.cos(blk[:, 5, None])
            o[..., 5] = m[2]
        return out.reshape(pose.shape[:-1] + (N_LEGS, 6))

    def jacobian_reference(self, pose) -> np.ndarray:
        """d lengths / d(x, y, z, roll, pitch, yaw) (..., 6, 6): the twist rows times
        E = [u_x, u_y, e_z] (ω = E · (roll', pitch', yaw'))."""
        pose = _poses(pose)
        jt, inv = self._twist_jacobian(pose)
        R = inv.rotations[..., N_LEGS, :, :]
        cy, sy = np.cos(pose[..., 5]), np.sin(pose[..., 5])
        E = np.stack([R[..., :, 0], np.stack([-sy, cy, np.zeros_like(cy)], -1),
                      np.broadcast_to([0.0, 0.0, 1.0], R.shape[:-1])], axis=-1)
        return np.concatenate([jt[..., :3], np.einsum("...ki,...ij->...kj", jt[..., 3:], E)], axis=-1)

    def singularity(self, pose) -> np.ndarray:
        """σ_min/σ_max of the twist Jacobian with its angular columns divided by the
        platform's RMS joint radius, in [0, 1] (0: singular); NaN for a non-finite pose.
        The twist form keeps the Euler angles' own singularity (pitch ±90°) out."""
        pose = _poses(pose)
        out = np.full(pose.shape[:-1], np.nan)
        ok = np.all(np.isfinite(pose), axis=-1)
        if ok.any():
            jt, _ = self._twist_jacobian(pose[ok])
            jt[..., 3:] /= self._char_mm
            sv = np.linalg.svd(jt, compute_uv=False)
            out[ok] = sv[..., -1] / sv[..., 0]
        return out

    # --- direct kinematics -----------------------------------------------------------------

    def forward_nr(self, actuators, guess, iterations: int = 3, tol_mm: float = DEFAULT_TOL_MM) -> ForwardResult:
        """Newton-Raphson on the six lengths from `guess` (..., 6): F_k = (|d_k|² − L_k²)/2,
        stopped when every length error is below `tol_mm` or after `iterations` steps.
        Status: DK_INVALID_INPUT (NaN, non-positive length, NaN guess; pose NaN, no step
        taken), DK_SINGULAR (a pivot below 1e-10 of the largest in the length-scaled system;
        pose NaN), DK_NOT_CONVERGED (the last iterate is kept with its residual)."""
        L = np.asarray(actuators, dtype=float)
        g = np.asarray(guess, dtype=float)
        shape = np.broadcast_shapes(L.shape[:-1], g.shape[:-1])
        L = np.broadcast_to(L, shape + (N_LEGS,)).reshape(-1, N_LEGS)
        g = np.broadcast_to(g, shape + (6,)).reshape(-1, 6)
        n = len(L)
        pose, res = np.empty((n, 6)), np.empty(n)
        status, steps = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
        with np.errstate(all="ignore"):
            for i in range(0, n, _BLOCK):
                b = slice(i, i + _BLOCK)
                pose[b], res[b], status[b], steps[b] = _nr_block(self, L[b], g[b], int(iterations), tol_mm)
        return ForwardResult(pose.reshape(shape + (6,)), res.reshape(shape), status.reshape(shape), steps.reshape(shape))

    def forward_nr_float(self, lengths, guess, iterations: int = 3, tol_mm: float = DEFAULT_TOL_MM) -> ForwardSample:
        """`forward_nr` for one sample in plain floats (streaming): the interface's
        `ForwardSample`, the same terms and stopping rule as the batch form."""
        rho = tuple(map(float, lengths))
        q = list(map(float, guess))
        if len(rho) != N_LEGS or len(q) != 6:
            raise ValueError("6ups forward_nr_float: 6 lengths and a 6-coordinate guess")
        # every length finite, then the smallest positive: the same test as each one positive
        if not (all(map(math.isfinite, rho)) and all(map(math.isfinite, q)) and min(rho) > 0):
            return ForwardSample((math.nan,) * 6, math.nan, DK_INVALID_INPUT, 0)
        char_mm = self._char_mm
        if _newton_c.available():
            q, err, status, steps = _newton_c.forward_nr(self._floats, rho, q, int(iterations), tol_mm, char_mm,
                                                         _PIVOT_LIMIT)
            if status & DK_SINGULAR:
                return ForwardSample((math.nan,) * 6, err, DK_SINGULAR, steps)
            return _nr_sample(q, err, status, steps)
        steps = 0
        while True:
            rows, fs, err = _nr_system_float(self._floats, q, rho, self._char_mm)
            if err < tol_mm:
                status = 0
                break
            if steps >= iterations or not err == err:
                status = DK_NOT_CONVERGED
                break
            try:
                delta, rc = _solve6_float(rows, fs)
            except ZeroDivisionError:
                delta, rc = None, 0.0
            if not rc > _PIVOT_LIMIT:
                return ForwardSample((math.nan,) * 6, err, DK_SINGULAR, steps)
            # the angular columns were scaled by 1/char_mm (the batch form divides the others by 1.0, exactly)
            q = [q[0] - delta[0], q[1] - delta[1], q[2] - delta[2],
                 q[3] - delta[3] / char_mm, q[4] - delta[4] / char_mm, q[5] - delta[5] / char_mm]
            steps += 1
        return _nr_sample(q, err, status, steps)

    def forward_all(self, actuators) -> ForwardResult:
        """Every real assembly mode of one set of leg lengths (6,) mm: the parameter homotopy of
        `stewart_6ups_modes` (40 paths from a shipped generic start system)."""
        return _modes.forward_all(self, actuators)

    def forward_orientation(self, angles, legs=None, *, yaw_guess=0.0, inconsistent_mm: float = 20.0,
                            ambiguity_mm: float = 5.0, length_limits_mm=None) -> ForwardResult:
        """The pose from the legs' U-joint angles and the platform's roll and pitch (..., 14),
        in `body_angles` order, fusing the legs in `legs` (≥ 2, default all six).

        For known roll and pitch, R p_k = Rz(yaw) q_k with q_k = Ry(pitch) Rx(roll) p_k, and
        [r_k]× (t + R p_k − b_k) = 0 is linear in (t, cos yaw, sin yaw). Its least squares is
        Σ_k |P_k (t + R p_k − b_k)|², P_k = I − r_k r_kᵀ: the squared distances of the platform
        joints from their measured leg lines. Eliminating t leaves a quadratic form in
        w = (cos yaw, sin yaw), minimised on the unit circle exactly (its secular equation,
        solved by monotone Newton steps); t follows.

        Two branches: where the form has a second local minimum on the circle (always with two
        legs; over the whole workspace for alternate legs 1, 3, 5 or 2, 4, 6 of a semi-regular
        hexapod, whose second pose sits some 60-380 mm higher, turned 20-60°), and its sum of
        squared distances is within `ambiguity_mm`² per leg of the best, the data do not tell
        the two apart: the pose whose yaw is nearest `yaw_guess` (rad, scalar or (...); the
        streaming warm start) is returned, flagged DK_AMBIGUOUS. With `length_limits_mm`
        ((6, 2) or (2,) mm, the actuators' range) a branch with a leg outside the range does
        not fit: if only the other is reachable, that one is the pose (not flagged).

        Status: DK_INVALID_INPUT (NaN; pose NaN), DK_SINGULAR (all leg lines parallel, or the
        yaw does not enter; pose NaN), DK_INCONSISTENT (a joint farther than `inconsistent_mm`
        from its leg line, or behind its base joint), DK_AMBIGUOUS (above). Residual: the
        largest joint-to-line distance, mm."""
        legs = _leg_subset(legs)
        limits = plain_limits(length_limits_mm)
        a = np.asarray(angles, dtype=float)
        if a.shape[-1] != 2 * N_LEGS + 2:
            raise ValueError(f"6ups forward_orientation: angles must have 14 entries, got {a.shape[-1]}")
        shape = np.broadcast_shapes(a.shape[:-1], np.shape(yaw_guess))
        a = np.broadcast_to(a, shape + (14,)).reshape(-1, 14)
        yg = np.broadcast_to(np.asarray(yaw_guess, dtype=float), shape).reshape(-1)
        n = len(a)
        pose, res, status = np.empty((n, 6)), np.empty(n), np.empty(n, dtype=np.int64)
        with np.errstate(all="ignore"):
            for i in range(0, n, _BLOCK):
                b = slice(i, i + _BLOCK)
                cols = [a[b, j] for j in range(14)]
                p, r, s = _orientation_terms(self._floats, cols, legs, yg[b], inconsistent_mm, ambiguity_mm, limits,
                                             _ArrayOps)
                pose[b] = np.column_stack(p)
                res[b], status[b] = r, s
        return ForwardResult(pose.reshape(shape + (6,)), res.reshape(shape), status.reshape(shape),
                             np.zeros(shape, dtype=np.int64))

    def forward_orientation_float(self, angles, legs=None, *, yaw_guess=0.0, inconsistent_mm: float = 20.0,
                                  ambiguity_mm: float = 5.0, length_limits_mm=None):
        """`forward_orientation` for one sample in plain floats (streaming):
        (pose tuple, residual_mm, status)."""
        cols = [float(v) for v in angles]
        if len(cols) != 14:
            raise ValueError(f"6ups forward_orientation_float: 14 angles, got {len(cols)}")
        p, r, s = _orientation_terms(self._floats, cols, _leg_subset(legs), float(yaw_guess), inconsistent_mm,
                                     ambiguity_mm, plain_limits(length_limits_mm), _FloatOps)
        return tuple(p), r, s

    @property
    def orientation_sets_form(self) -> str:
        """The form `forward_orientation_sets_float` takes by default: "c" where the library is built."""
        return "c" if _orientation_c.available() else "python"

    def forward_orientation_sets_float(self, angles, leg_sets, yaw_guesses, *, inconsistent_mm: float = 20.0,
                                       ambiguity_mm: float = 5.0, length_limits_mm=None, form: str = "auto") -> list:
        """`forward_orientation_float` for several leg sets of one sample (the streaming chain's):
        a (pose tuple, residual_mm, status) per set, each with its yaw guess, the per-leg terms
        computed once (`_stewart_6ups_orientation.orientation_sets_float`, tested equal).
        `length_limits_mm` as for `forward_orientation`, or already six (low, high) float pairs
        in a tuple (the streaming caller converts once). `form`: "python", "c" (the same floats
        from firmware_proto/orientation6 through ctypes, `_stewart_6ups_orientation_c`) or "auto"
        (C where the library is built)."""
        cols = [float(v) for v in angles]
        if len(cols) != 14:
            raise ValueError(f"6ups forward_orientation_sets_float: 14 angles, got {len(cols)}")
        try:
            sets = [_CHECKED_SETS[legs] for legs in leg_sets]
        except (KeyError, TypeError):
            sets = [_leg_subset(legs) for legs in leg_sets]
            _CHECKED_SETS.update((legs, legs) for legs in sets)
        limits = length_limits_mm if isinstance(length_limits_mm, tuple) else plain_limits(length_limits_mm)
        if form == "c" or (form == "auto" and _orientation_c.available()):
            return _orientation_c.for_geometry(self._floats)(cols, sets, yaw_guesses, inconsistent_mm, ambiguity_mm,
                                                             limits)
        if form not in ("auto", "python"):
            raise ValueError(f"6ups forward_orientation_sets_float: form must be auto, c or python, got {form!r}")
        return orientation_sets_float(self._floats, cols, sets, [float(g) for g in yaw_guesses], inconsistent_mm,
                                      ambiguity_mm, limits)

    # --- workspace -------------------------------------------------------------------------

    def sample_workspace(self, rng: np.random.Generator, n: int, workspace: dict, length_limits_mm=None) -> np.ndarray:
        """n poses (n, 6), mm and rad, uniform in the box `workspace` (edge units: keys
        x_mm .. yaw_deg, each [low, high]) and kept where `inverse` is reachable and, if
        `length_limits_mm` ((6, 2) or (2,), mm) is given, every length is within its limits.
        Raises ValueError if fewer than 1 in 10⁵ draws are kept."""
        names = self.pose_names
        missing = [k for k in names if k not in workspace]
        if missing:
            raise ValueError(f"6ups workspace: missing {', '.join(missing)}")
        lim = None if length_limits_mm is None else np.broadcast_to(np.asarray(length_limits_mm, float), (N_LEGS, 2))
        lo = pose_from_edge(self, [workspace[k][0] for k in names])
        hi = pose_from_edge(self, [workspace[k][1] for k in names])
        out, kept, drawn = [], 0, 0
        while kept < n:
            m = max(2 * (n - kept), 1024)
            p = lo + (hi - lo) * rng.random((m, 6))
            inv = self.inverse(p)
            ok = inv.reachable
            if lim is not None:
                ok &= np.all((inv.actuators >= lim[:, 0]) & (inv.actuators <= lim[:, 1]), axis=1)
            out.append(p[ok])
            kept += int(ok.sum())
            drawn += m
            if kept < n and drawn > 1e5 * max(kept, 1) and drawn > 1e6:
                raise ValueError(f"6ups workspace: only {kept} of {drawn} poses in the box are within the actuator range")
        return np.concatenate(out)[:n]


def _poses(pose) -> np.ndarray:
    pose = np.asarray(pose, dtype=float)
    if pose.ndim == 0 or pose.shape[-1] != 6:
        raise ValueError(f"6ups: a pose has 6 coordinates (x, y, z, roll, pitch, yaw), got shape {pose.shape}")
    return pose


# the leg sets `_leg_subset` has checked: the streaming chain asks for the same few every sample
_CHECKED_SETS: dict = {}


def _leg_subset(legs) -> tuple:
    legs = tuple(range(N_LEGS)) if legs is None else tuple(int(k) for k in legs)
    if len(legs) < 2 or len(set(legs)) != len(legs) or not all(0 <= k < N_LEGS for k in legs):
        raise ValueError(f"6ups orientation DK: legs must be ≥ 2 distinct indices in 0..5, got {legs}")
    return legs


def _nr_sample(q, err, status, steps) -> ForwardSample:
    """`forward_nr_float`'s answer from its last iterate, for both forms of its loop."""
    if not all(map(math.isfinite, q)):
        return ForwardSample((math.nan,) * 6, math.nan, DK_NOT_CONVERGED, steps)
    return ForwardSample((q[0], q[1], q[2], wrap_angle(q[3]), wrap_angle(q[4]), wrap_angle(q[5])), err, status, steps)
