"""The generalised scheme (dynamics-3rps-3rrs, Fig. 3) shared by the 3-RPS and 3-RRS kinds: three
legs, each a revolute joint on the base whose axis is tangential to the base circle, an
equivalent leg of length L_i = |A_i B_i| (the 3-RPS's prismatic actuator; the 3-RRS's two links
through eq. 1) and a spherical joint on the platform. A kind module subclasses `ThreeLegRS` with
its bodies, actuators and energies; this module names no kind.

Geometry (eq. 2): base joints a_i = (R2 cos ψ_i, R2 sin ψ_i, 0), ψ_i = (2i − 1)π/3, platform
joints p_i = (R1 cos ψ_i, R1 sin ψ_i, 0) in the platform frame; or explicit joint coordinates.
The revolute axis of leg i is t_i = e_z × a_i / |e_z × a_i|; the leg moves in the plane through
a_i spanned by e_i = t_i × e_z (a_i's horizontal direction) and e_z, so the platform joint
B_i = r0 + R p_i must satisfy t_i · (B_i − a_i) = 0: three constraints, leaving three degrees
of freedom (z, roll, pitch); x, y and yaw are the parasitic, coupled coordinates.

Pose (mm, rad): x y z roll pitch yaw, R = Rz(yaw)·Ry(pitch)·Rx(roll) (the interface's spatial
convention), with x, y, yaw flagged dependent. The equivalent leg's direction is
d_i = sin θ_i e_i + cos θ_i e_z: θ_i is 0 for a vertical leg and positive tilting outwards. A
leg body turning by an angle φ about t_i has the frame Rot(t_i, φ) · [e_z, e_i, t_i] (x along
the link, z along the axis).

Direct kinematics (`_rs3_forward`): with B_i = a_i + L_i d_i(θ_i), the three distances |B_i − B_j| = |p_i − p_j|
are eq. (4) (six quadratics in (u_i, v_i) = (U_i, V_i)/R1 with (U_i − R2)² + V_i² = L_i²,
written here in the leg angles). `forward_all` finds every real solution, mirrored ones
(θ → π − θ, the platform below the base) included; `forward_nr` is Newton-Raphson on the same
three equations in (θ1, θ2, θ3), warm-started from a pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from hil.core.kinematics._rs3_dynamics import FastDynamicsRS
from hil.core.kinematics._rs3_forward import _EZ, N_LEGS, DirectKinematicsRS, cross3
from hil.core.kinematics._rs3_motion import ConstrainedMotionRS
from hil.core.kinematics.interface import (
    BodyMotion,
    GeometryByValue,
    InverseResult,
    PoseCoordinate,
    coincident_joints,
    pose_from_edge,
    rigid_point_motion,
    rotation_rpy,
    wrap_angle,
)

# x, y and yaw follow from z, roll and pitch (the three constraints t_i · (B_i − a_i) = 0).
RS3_POSE = (
    PoseCoordinate("x", False, False), PoseCoordinate("y", False, False), PoseCoordinate("z", False),
    PoseCoordinate("roll", True), PoseCoordinate("pitch", True), PoseCoordinate("yaw", True, False),
)
INDEPENDENT = (2, 3, 4)  # z, roll, pitch in RS3_POSE
DEPENDENT = (0, 1, 5)  # x, y, yaw
_PLANE_TOL_MM = 1e-6  # a platform joint this far off its leg plane makes a pose unreachable


def regular_joints(radius_mm: float, z_mm: float = 0.0) -> np.ndarray:
    """Eq. (2): (R cos ψ_i, R sin ψ_i, z), ψ_i = (2i − 1)π/3, i = 1, 2, 3."""
    psi = (2 * np.arange(1, N_LEGS + 1) - 1) * np.pi / 3
    return np.column_stack([radius_mm * np.cos(psi), radius_mm * np.sin(psi), np.full(N_LEGS, z_mm)])


def _platform_rates(pose, pose_dot, pose_ddot):
    """Platform ω and α (base frame) from rpy and its derivatives: ω = roll' u_x + pitch' u_y +
    yaw' e_z with u_x = R e_x, u_y = Rz(yaw) e_y."""
    R = rotation_rpy(pose[..., 3], pose[..., 4], pose[..., 5])
    ux = R[..., :, 0]
    cy, sy = np.cos(pose[..., 5]), np.sin(pose[..., 5])
    uy = np.stack([-sy, cy, np.zeros_like(cy)], axis=-1)
    ez = np.broadcast_to(_EZ, ux.shape)
    r = pose_dot[..., 3:, None]
    w = r[..., 0, :] * ux + r[..., 1, :] * uy + r[..., 2, :] * ez
    ux_dot = cross3(r[..., 1, :] * uy + r[..., 2, :] * ez, ux)
    uy_dot = cross3(r[..., 2, :] * ez, uy)
    a = pose_ddot[..., 3:, None]
    alpha = a[..., 0, :] * ux + a[..., 1, :] * uy + a[..., 2, :] * ez + r[..., 0, :] * ux_dot + r[..., 1, :] * uy_dot
    return R, np.stack([ux, uy, ez], axis=-1), w, alpha


@dataclass(frozen=True, eq=False)
class ThreeLegRS(DirectKinematicsRS, FastDynamicsRS, ConstrainedMotionRS, GeometryByValue):
    """The generalised scheme (Fig. 3) shared by the 3-RPS and 3-RRS kinds: `base_joints_mm`
    (3, 3) base frame, `platform_joints_mm` (3, 3) platform frame, the two links of a leg
    (`link1_length_mm`, `link2_length_mm`), the masses (M, m1, m2) of the dynamics (None where
    the rig gives none) and `actuator_limit` (the actuator's force, N, or torque, N·m; None:
    unknown). A kind subclasses it with its bodies, actuators, the map between its actuator
    values and the equivalent leg lengths L_i = |A_i B_i|, and its energies."""

    base_joints_mm: np.ndarray
    platform_joints_mm: np.ndarray
    link1_length_mm: float = 150.0
    link2_length_mm: float = 150.0
    masses_kg: tuple | None = None
    actuator_limit: float | None = None

    planar: ClassVar[bool] = False
    pose_coordinates: ClassVar[tuple] = RS3_POSE
    independent: ClassVar[tuple] = INDEPENDENT
    dof: ClassVar[int] = 3
    capabilities: ClassVar[frozenset] = frozenset({"forward_all", "forward_orientation", "dynamics"})
    # The leg of each non-platform body, in body order (the platform is the last body).
    body_legs: ClassVar[tuple] = tuple(range(N_LEGS))

    _floats: tuple = field(init=False, repr=False, compare=False)
    _axes: np.ndarray = field(init=False, repr=False, compare=False)  # t_i (3, 3)
    _radial: np.ndarray = field(init=False, repr=False, compare=False)  # e_i (3, 3)
    _d2: np.ndarray = field(init=False, repr=False, compare=False)  # |p_i − p_j|² for (0,1), (0,2), (1,2)
    _char_mm: float = field(init=False, repr=False, compare=False)

    @classmethod
    def estimator_defaults(cls, workspace: dict | None = None) -> dict:
        """Documented choices, not from the paper: tau = 0.93, Q = diag(0.001, 0.005), R = 1.5
        deg² for every body (the planar paper's platform values); leg set [1, 2, 3]; NR from
        the centre of the rig's [workspace], else z = 200 mm, level."""
        n, names = len(cls.bodies), [c.edge_name for c in cls.pose_coordinates]
        if workspace and all(k in workspace for k in names):
            guess = tuple(float(sum(workspace[k]) / 2) for k in names)
        else:
            guess = tuple(200.0 if k == "z_mm" else 0.0 for k in names)
        return dict(tau=(0.93,) * n, kalman_q=((0.001, 0.005),) * n, kalman_r=(1.5,) * n,
                    lls_leg_sets=((1, 2, 3),), nr_initial_guess=guess)

    def __post_init__(self):
        a = np.array(self.base_joints_mm, dtype=float)
        p = np.array(self.platform_joints_mm, dtype=float)
        for name, arr in (("base_joints_mm", a), ("platform_joints_mm", p)):
            if arr.shape != (N_LEGS, 3) or not np.all(np.isfinite(arr)):
                raise ValueError(f"{self.kind}: {name} must be 3×3 finite numbers, got shape {arr.shape}")
        problem = _geometry_problem(a, p)
        if problem:
            raise ValueError(f"{self.kind}: {problem[0]}: {problem[1]}")
        t = np.column_stack([-a[:, 1], a[:, 0], np.zeros(N_LEGS)])
        t /= np.linalg.norm(t, axis=1, keepdims=True)
        e = cross3(t, _EZ)
        d2 = np.array([np.sum((p[i] - p[j]) ** 2) for i, j in ((0, 1), (0, 2), (1, 2))])
        for arr in (a, p, t, e, d2):
            arr.setflags(write=False)
        object.__setattr__(self, "base_joints_mm", a)
        object.__setattr__(self, "platform_joints_mm", p)
        object.__setattr__(self, "_axes", t)
        object.__setattr__(self, "_radial", e)
        object.__setattr__(self, "_d2", d2)
        object.__setattr__(self, "_char_mm", float(np.sqrt(np.mean(np.sum(p * p, axis=1)))))
        object.__setattr__(self, "_floats", (tuple(map(float, a.ravel())), tuple(map(float, p.ravel())),
                                             float(self.link1_length_mm), float(self.link2_length_mm),
                                             self.masses_kg, self.actuator_limit))

    # --- a kind's hooks: actuator values and leg bodies --------------------------------------

    def actuator_values(self, lengths_mm):
        """Actuator values (mm or rad) of equivalent leg lengths (..., 3); NaN where none."""
        return np.asarray(lengths_mm, dtype=float)

    def _lengths_of(self, actuators):
        """Equivalent leg lengths (mm) of actuator values; NaN where none."""
        return np.asarray(actuators, dtype=float)

    def _actuator_per_length(self, lengths_mm):
        """d(actuator value)/dL (..., 3)."""
        return np.ones_like(np.asarray(lengths_mm, dtype=float))

    def _leg_body_angles(self, theta, theta_d, theta_dd, L, Ld, Ldd):
        """Angles about t_k of the non-platform bodies (order `body_legs`), and their first and
        second time derivatives: each (..., n), from the equivalent leg's angle θ and length L."""
        return theta, theta_d, theta_dd

    def _leg_body_origins(self, angles, rates, accels):
        """Origins of the non-platform bodies' frames (mm), their velocities and accelerations
        (..., n, 3): the base joints."""
        o = np.broadcast_to(self.base_joints_mm[list(self.body_legs)], angles.shape + (3,))
        return o, np.zeros(o.shape), np.zeros(o.shape)

    def actuator_limits(self, rig) -> np.ndarray:
        """(3, 2) low and high actuator values (mm or rad): the rig's actuator range."""
        return rig.length_limits_mm()

    # --- rigid bodies for the dynamics ------------------------------------------------------

    def platform_rotation_and_rate(self, pose, pose_dot):
        """R (..., 3, 3) and ω (..., 3) rad/s (base frame) of the platform."""
        pose = np.asarray(pose, dtype=float)
        R, _, w, _ = _platform_rates(pose, np.asarray(pose_dot, dtype=float), np.zeros(pose.shape))
        return R, w

    def plate_body(self, mass, pose, pose_dot, pose_ddot, motion):
        """The platform as a circular plate of radius R1 (eq. 12: I_x = I_y = M R1²/4,
        I_z = M R1²/2) with its mass at the platform origin, SI units (see `dynamic_bodies`)."""
        r1 = self._char_mm / 1000
        n = len(self.body_legs)
        R = motion.rotations[..., n, :, :]
        inertia = (R * np.array([mass * r1 * r1 / 4] * 2 + [mass * r1 * r1 / 2])) @ np.swapaxes(R, -1, -2)
        return (mass, inertia, pose[..., :3] / 1000, pose_dot[..., :3] / 1000, pose_ddot[..., :3] / 1000,
                motion.angular_velocity[..., n, :], motion.angular_acceleration[..., n, :])

    @staticmethod
    def rod_body(mass, length_m, origin_m, R, w, alpha, s, sd, sdd):
        """A slender rod (m l²/12 about its centre, perpendicular to it) along the x axis of the
        frame R (..., 3, 3) turning at ω, α, its centre at distance s(t) (m, with its rates)
        along x from `origin_m` (a point fixed in the base, or (position, velocity,
        acceleration) of a moving one), SI units (see `dynamic_bodies`)."""
        x = R[..., :, 0]
        xd = cross3(w, x)
        xdd = cross3(alpha, x) + cross3(w, xd)
        s, sd, sdd = (np.asarray(v)[..., None] for v in (s, sd, sdd))
        if isinstance(origin_m, tuple):
            o, ov, oa = origin_m
        else:
            o, ov, oa = origin_m, 0.0, 0.0
        rod = mass * length_m * length_m / 12
        # I = rod · (1 − x xᵀ): a slender rod has no inertia about its own axis
        inertia = rod * (np.eye(3) - x[..., :, None] * x[..., None, :])
        return (mass, inertia, o + s * x, ov + sd * x + s * xd, oa + sdd * x + 2 * sd * xd + s * xdd, w, alpha)

    # --- rig file -------------------------------------------------------------------------

    @staticmethod
    def check_rig(rig, reader) -> None:
        """The workspace centre must be reachable within the actuator range (catches m vs mm)."""
        _check_workspace_centre(rig, reader)

    # --- coupled coordinates --------------------------------------------------------------

    def complete_pose(self, z, roll, pitch, yaw_near=0.0) -> np.ndarray:
        """The full pose (..., 6) from the independent (z, roll, pitch): x, y and yaw from the
        three constraints t_i · (r0 + R p_i) = t_i · a_i. For fixed roll and pitch they are
        linear in (x, y, cos yaw, sin yaw); the 3×4 system's null vector scaled to
        cos² + sin² = 1 gives two solutions, yaw and yaw + π: the one nearest `yaw_near`."""
        z, roll, pitch, yaw_near = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (z, roll, pitch, yaw_near)))
        Q = rotation_rpy(roll, pitch, np.zeros_like(roll))
        q = (self.platform_joints_mm @ np.swapaxes(Q, -1, -2))  # (..., 3, 3) Ry Rx p_i
        t = self._axes
        ta = np.einsum("ki,ki->k", t, self.base_joints_mm)
        # t·Rz(yaw) q = c (t_x q_x + t_y q_y) + s (t_y q_x − t_x q_y); rhs t·a − t_z q_z
        A = t[:, 0] * q[..., 0] + t[:, 1] * q[..., 1]
        B = t[:, 1] * q[..., 0] - t[:, 0] * q[..., 1]
        rhs = ta - t[:, 2] * q[..., 2]
        # the rhs vanishes for tangential axes (t_i ⟂ a_i, t_z = 0): a homogeneous 3×4 system
        N = np.stack([np.broadcast_to(t[:, 0], A.shape), np.broadcast_to(t[:, 1], A.shape), A, B], axis=-1)
        null = np.stack([(-1) ** j * np.linalg.det(np.delete(N, j, axis=-1)) for j in range(4)], axis=-1)
        scale = np.hypot(null[..., 2], null[..., 3])
        with np.errstate(invalid="ignore", divide="ignore"):
            v = null / scale[..., None]
            ok = (scale > 1e-12 * np.max(np.abs(null), axis=-1)) & np.all(np.abs(rhs) < 1e-9 * (1 + self._char_mm), axis=-1)
        yaw = np.arctan2(v[..., 3], v[..., 2])
        flip = np.cos(yaw - yaw_near) < 0
        v = np.where(flip[..., None], -v, v)
        yaw = wrap_angle(np.where(flip, yaw + np.pi, yaw))
        pose = np.stack([v[..., 0], v[..., 1], z, roll, pitch, yaw], axis=-1)
        return np.where(ok[..., None], pose, np.nan)

    def pose_from_normal(self, z, normal, iterations: int = 40) -> np.ndarray:
        """The full pose (..., 6) at height z whose platform normal R e_z is `normal` (..., 3)
        (eq. 6: k = (x, y, z)ᵀ, normalised here): roll and pitch of R = Rz(yaw) Ry Rx follow
        from k for a given yaw, and the yaw from them (`complete_pose`); the fixed point is
        found by iteration (the yaw's dependence on the tilt is weak: a contraction)."""
        k = np.asarray(normal, dtype=float)
        k = k / np.linalg.norm(k, axis=-1, keepdims=True)
        z = np.broadcast_to(np.asarray(z, dtype=float), k.shape[:-1])
        yaw = np.zeros(k.shape[:-1])
        for _ in range(iterations):
            c, s = np.cos(yaw), np.sin(yaw)
            kx = c * k[..., 0] + s * k[..., 1]  # Rz(−yaw) k = (sp cr, −sr, cp cr)
            ky = -s * k[..., 0] + c * k[..., 1]
            roll = np.arcsin(np.clip(-ky, -1, 1))
            pitch = np.arctan2(kx, k[..., 2])
            pose = self.complete_pose(z, roll, pitch, yaw)
            new = pose[..., 5]
            if np.all(np.abs(wrap_angle(new - yaw)) < 1e-15) or not np.all(np.isfinite(new)):
                break
            yaw = new
        return pose

    def complete_motion(self, pose, rates, accels):
        """Rates and accelerations of the dependent coordinates: given the independent ones
        (z, roll, pitch in `rates`/`accels`, the other entries ignored) at an assembled pose,
        the once and twice differentiated constraints t_i · (ṙ0 + ω × R p_i) = 0 and
        t_i · (r̈0 + α × R p_i + ω × (ω × R p_i)) = 0 are linear in (x, y, yaw)'s."""
        pose = np.asarray(pose, dtype=float)
        rates = np.array(np.broadcast_to(rates, pose.shape), dtype=float)
        accels = np.array(np.broadcast_to(accels, pose.shape), dtype=float)
        t = self._axes
        R = rotation_rpy(pose[..., 3], pose[..., 4], pose[..., 5])
        rp = (self.platform_joints_mm @ np.swapaxes(R, -1, -2))
        # coefficient of yaw' (ω gets e_z yaw'): t · (e_z × R p)
        cyaw = np.sum(t * cross3(_EZ, rp), axis=-1)
        M = np.stack([np.broadcast_to(t[:, 0], cyaw.shape), np.broadcast_to(t[:, 1], cyaw.shape), cyaw], axis=-1)
        part = rates.copy()
        part[..., list(DEPENDENT)] = 0.0
        _, _, w0, _ = _platform_rates(pose, part, np.zeros_like(part))
        b = -(np.sum(t * cross3(w0[..., None, :], rp), axis=-1) + t[:, 2] * part[..., 2, None])
        sol = np.linalg.solve(M, b[..., None])[..., 0]
        rates[..., 0], rates[..., 1], rates[..., 5] = sol[..., 0], sol[..., 1], sol[..., 2]
        part = accels.copy()
        part[..., list(DEPENDENT)] = 0.0
        _, _, w, a0 = _platform_rates(pose, rates, part)
        rhs = (np.sum(t * (cross3(a0[..., None, :], rp) + cross3(w[..., None, :], cross3(w[..., None, :], rp))), axis=-1)
               + t[:, 2] * part[..., 2, None])
        sol = np.linalg.solve(M, -rhs[..., None])[..., 0]
        accels[..., 0], accels[..., 1], accels[..., 5] = sol[..., 0], sol[..., 1], sol[..., 2]
        return rates, accels

    # --- inverse kinematics -----------------------------------------------------------------

    def _legs(self, pose):
        pose = np.asarray(pose, dtype=float)
        R = rotation_rpy(pose[..., 3], pose[..., 4], pose[..., 5])
        rp = (self.platform_joints_mm @ np.swapaxes(R, -1, -2))
        joints = pose[..., None, :3] + rp
        return joints - self.base_joints_mm, joints, rp, R

    def leg_lengths(self, pose) -> np.ndarray:
        """|B_i − a_i| (..., 3) mm (eq. 7)."""
        d, _, _, _ = self._legs(pose)
        return np.sqrt(np.sum(d * d, axis=-1))

    def leg_angles(self, pose) -> np.ndarray:
        """θ_i (..., 3): the leg's angle about t_i from the vertical, of the leg vector
        projected onto its plane (off-plane poses are unreachable, but keep a smooth angle)."""
        d, _, _, _ = self._legs(pose)
        return np.arctan2(np.sum(d * self._radial, axis=-1), d[..., 2])

    def _leg_rotations(self, angles):
        """Rot(t_k, angle) · [e_z, e_k, t_k] of the non-platform bodies (..., n, 3, 3)."""
        legs = list(self.body_legs)
        c, s = np.cos(angles)[..., None], np.sin(angles)[..., None]
        x = s * self._radial[legs] + c * _EZ
        t = self._axes[legs]
        y = cross3(t, x)
        return np.stack([x, y, np.broadcast_to(t, x.shape)], axis=-1)

    def _zero(self, v):
        return np.zeros_like(v)

    def hinge_frame(self, body: int) -> np.ndarray:
        """F (3, 3) of a leg body (an index into `bodies`): its frame at angle 0, [e_z, e_k, t_k]
        for its leg k, so that the body frame is F · Rz(angle) (`_leg_rotations`; t_k × e_z = e_k)
        and an IMU on it observes one angle about the hinge axis t_k (column 2)."""
        k = self.body_legs[int(body)]
        return np.column_stack([_EZ, self._radial[k], self._axes[k]])

    def inverse(self, pose) -> InverseResult:
        """Leg lengths (eq. 7), the rotations of leg1..leg3 and the platform, the platform
        joints, and `reachable`: every joint on its leg plane (the constraints) and finite."""
        pose = np.asarray(pose, dtype=float)
        d, joints, _, R = self._legs(pose)
        lengths = np.sqrt(np.sum(d * d, axis=-1))
        theta = np.arctan2(np.sum(d * self._radial, axis=-1), d[..., 2])
        z = np.zeros_like(theta)
        with np.errstate(invalid="ignore"):
            angles = self._leg_body_angles(theta, z, z, lengths, z, z)[0]
            rot = np.concatenate([self._leg_rotations(angles), R[..., None, :, :]], axis=-3)
            off = np.abs(np.sum(d * self._axes, axis=-1))
            values = self.actuator_values(lengths)
            reach = np.all((off < _PLANE_TOL_MM * (1 + lengths)) & (lengths > 0) & np.isfinite(values), axis=-1)
        return InverseResult(values, rot, joints, reach)

    def body_angles(self, pose, *, form: str = "auto") -> np.ndarray:
        """The angle of each non-platform body about its revolute axis, then the platform's
        roll and pitch (rad); the legs' terms in C when built and `form` is "auto" (as
        `body_motion`)."""
        pose = np.asarray(pose, dtype=float)
        fast = self._leg_angles_c(pose) if form == "auto" else None
        if fast is None:
            d, _, _, _ = self._legs(pose)
            theta, L = np.arctan2(np.sum(d * self._radial, axis=-1), d[..., 2]), np.sqrt(np.sum(d * d, axis=-1))
        else:
            theta, L = fast
        z = np.zeros_like(theta)
        with np.errstate(invalid="ignore"):
            angles = self._leg_body_angles(theta, z, z, L, z, z)[0]
        return np.concatenate([angles, wrap_angle(pose[..., 3:5])], axis=-1)

    # --- velocities and accelerations ---------------------------------------------------------

    def leg_motion(self, pose, pose_dot, pose_ddot):
        """θ, θ', θ'' (..., 3) and L, L', L'' (..., 3) of the legs from the pose's derivatives:
        d = r0 + R p − a, d' = r0' + ω × Rp, d'' = r0'' + α × Rp + ω × (ω × Rp);
        θ = atan2(h, v) with h = e·d, v = e_z·d; L = |d|."""
        pose, pd, pdd = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (pose, pose_dot, pose_ddot)))
        d, _, rp, _ = self._legs(pose)
        _, _, w, alpha = _platform_rates(pose, pd, pdd)
        w, alpha = w[..., None, :], alpha[..., None, :]
        wr = cross3(w, rp)
        dd = pd[..., None, :3] + wr
        ddd = pdd[..., None, :3] + cross3(alpha, rp) + cross3(w, wr)
        e = self._radial
        h, hd, hdd = (np.sum(v * e, axis=-1) for v in (d, dd, ddd))
        v, vd, vdd = d[..., 2], dd[..., 2], ddd[..., 2]
        D = h * h + v * v
        N = v * hd - h * vd
        theta, theta_d = np.arctan2(h, v), N / D
        theta_dd = ((v * hdd - h * vdd) * D - N * 2 * (h * hd + v * vd)) / (D * D)
        L = np.sqrt(np.sum(d * d, axis=-1))
        Ld = np.sum(d * dd, axis=-1) / L
        Ldd = (np.sum(dd * dd, axis=-1) + np.sum(d * ddd, axis=-1) - Ld * Ld) / L
        return (theta, theta_d, theta_dd), (L, Ld, Ldd)

    def body_motion(self, pose, pose_dot, pose_ddot, *, form: str = "auto") -> BodyMotion:
        """Leg bodies turn about their fixed axes: ω = angle' t_k, α = angle'' t_k; the platform
        from its rpy rates. In C around the kind's `_leg_body_angles` (`_rs3_motion`, tested
        equal) when its library is built and `form` is "auto"; this numpy form when "reference"
        or not built."""
        pose, pd, pdd = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (pose, pose_dot, pose_ddot)))
        fast = self._body_motion_c(pose, pd, pdd) if form == "auto" else None
        if fast is not None:
            return BodyMotion(*fast)
        (theta, td, tdd), (L, Ld, Ldd) = self.leg_motion(pose, pd, pdd)
        ang, rate, acc = self._leg_body_angles(theta, td, tdd, L, Ld, Ldd)
        R, _, w, alpha = _platform_rates(pose, pd, pdd)
        t = self._axes[list(self.body_legs)]
        rot = np.concatenate([self._leg_rotations(ang), R[..., None, :, :]], axis=-3)
        omega = np.concatenate([rate[..., None] * t, w[..., None, :]], axis=-2)
        acc = np.concatenate([acc[..., None] * t, alpha[..., None, :]], axis=-2)
        return BodyMotion(rot, omega, acc)

    def point_motion(self, pose, pose_dot, pose_ddot, body: int, point_body_mm):
        """Position, velocity, acceleration (mm, /s, /s², base frame) of a point on body
        `body` (an index into `bodies`; the platform is the last)."""
        k, n = int(body), len(self.body_legs)
        if not 0 <= k <= n:
            raise ValueError(f"body index {body} not in 0..{n}")
        pose, pd, pdd = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (pose, pose_dot, pose_ddot)))
        m = self.body_motion(pose, pd, pdd)
        R, w, a = m.rotations[..., k, :, :], m.angular_velocity[..., k, :], m.angular_acceleration[..., k, :]
        if k == n:
            o, ov, oa = pose[..., :3], pd[..., :3], pdd[..., :3]
        else:
            (theta, td, tdd), (L, Ld, Ldd) = self.leg_motion(pose, pd, pdd)
            ang, rate, acc = self._leg_body_angles(theta, td, tdd, L, Ld, Ldd)
            o, ov, oa = (v[..., k, :] for v in self._leg_body_origins(ang, rate, acc))
        return rigid_point_motion(R, w, a, o, ov, oa, point_body_mm, cross=cross3)

    # --- Jacobian and singularity -------------------------------------------------------------

    def _rows(self, pose):
        """Rows of d(length)/d(pose) and d(constraint)/d(pose): [n, (Rp × n)ᵀ E]."""
        pose = np.asarray(pose, dtype=float)
        d, _, rp, _ = self._legs(pose)
        _, E, _, _ = _platform_rates(pose, np.zeros_like(pose), np.zeros_like(pose))
        n = d / np.sqrt(np.sum(d * d, axis=-1, keepdims=True))
        jl = np.concatenate([n, np.einsum("...ki,...ij->...kj", cross3(rp, n), E)], axis=-1)
        t = np.broadcast_to(self._axes, n.shape)
        jc = np.concatenate([t, np.einsum("...ki,...ij->...kj", cross3(rp, t), E)], axis=-1)
        return jl, jc

    def jacobian(self, pose) -> np.ndarray:
        """d actuators / d(x, y, z, roll, pitch, yaw) (..., 3, 6): the length rows times
        d(actuator)/dL."""
        return self._rows(pose)[0] * self._actuator_per_length(self.leg_lengths(pose))[..., None]

    def independent_jacobian(self, pose) -> np.ndarray:
        """d actuators / d(z, roll, pitch) (..., 3, 3) along the assembled poses: the Jacobian
        times the tangent map of `complete_motion`."""
        pose = np.asarray(pose, dtype=float)
        cols = []
        for j in INDEPENDENT:
            rate = np.zeros(pose.shape)
            rate[..., j] = 1.0
            cols.append(self.complete_motion(pose, rate, np.zeros(pose.shape))[0])
        T = np.stack(cols, axis=-1)
        return self.jacobian(pose) @ T

    def complete_independent(self, values) -> np.ndarray:
        """The full pose (..., 6) from the independent coordinates (..., 3): z, roll, pitch (mm,
        rad)."""
        v = np.asarray(values, dtype=float)
        return self.complete_pose(v[..., 0], v[..., 1], v[..., 2])

    def singularity(self, pose) -> np.ndarray:
        """σ_min/σ_max of the 6×6 system of the three lengths and the three constraints (angular
        columns divided by the platform radius); 0 where the actuators no longer hold the
        platform; NaN for a non-finite pose."""
        pose = np.asarray(pose, dtype=float)
        out = np.full(pose.shape[:-1], np.nan)
        ok = np.all(np.isfinite(pose), axis=-1)
        if np.any(ok):
            jl, jc = self._rows(pose[ok])
            j = np.concatenate([jl, jc], axis=-2)
            j[..., 3:] /= self._char_mm
            sv = np.linalg.svd(j, compute_uv=False)
            out[ok] = sv[..., -1] / sv[..., 0]
        return out

    # --- workspace --------------------------------------------------------------------------

    def sample_workspace(self, rng, n: int, workspace: dict, length_limits_mm=None) -> np.ndarray:
        """n assembled poses: z, roll, pitch drawn uniformly in the box, x, y, yaw completed;
        kept when the completed coordinates lie in the box too, and (given `length_limits_mm`,
        (3, 2)) when the equivalent leg lengths are within those limits."""
        names = [c.edge_name for c in self.pose_coordinates]
        lo = pose_from_edge(self, [workspace[k][0] for k in names])
        hi = pose_from_edge(self, [workspace[k][1] for k in names])
        out = []
        for _ in range(200):
            m = max(4 * n, 64)
            z = rng.uniform(lo[2], hi[2], m)
            roll = rng.uniform(lo[3], hi[3], m)
            pitch = rng.uniform(lo[4], hi[4], m)
            pose = self.complete_pose(z, roll, pitch)
            ok = np.all(np.isfinite(pose), axis=1) & np.all((pose >= lo) & (pose <= hi), axis=1)
            ok &= self.inverse(pose).reachable
            if length_limits_mm is not None:
                lim = np.asarray(length_limits_mm, dtype=float)
                with np.errstate(invalid="ignore"):
                    L = self.leg_lengths(pose)
                    ok &= np.all((L >= lim[:, 0]) & (L <= lim[:, 1]), axis=1)
            out += list(pose[ok])
            if len(out) >= n:
                return np.array(out[:n])
        raise ValueError(f"{self.kind}: the [workspace] box holds almost no assembled pose")


def _geometry_problem(a, p):
    for key, pts in (("base_joints_mm", a), ("platform_joints_mm", p)):
        if (problem := coincident_joints(pts)) is not None:
            return key, problem
        scale = max(float(np.abs(pts).max()), 1e-300)
        if np.linalg.norm(cross3(pts[1] - pts[0], pts[2] - pts[0])) < 1e-6 * scale * scale:
            return key, "the three joints are collinear"
    for k in range(N_LEGS):
        if math.hypot(a[k, 0], a[k, 1]) < 1e-9 * max(float(np.abs(a).max()), 1e-300):
            return "base_joints_mm", f"leg {k + 1}: the base joint is on the z axis, so its revolute axis has no tangent"
    return None


def joints_from_table(reader):
    """(base, platform) joints from `base_radius_mm` / `platform_radius_mm` (eq. 2), or from
    explicit `base_joints_mm` / `platform_joints_mm` (3×3), one form per side."""
    sides = []
    for radius_key, joints_key in (("base_radius_mm", "base_joints_mm"), ("platform_radius_mm", "platform_joints_mm")):
        if reader.has(radius_key) and reader.has(joints_key):
            reader.fail(joints_key, f"give either {radius_key} or {joints_key}, not both")
        if reader.has(joints_key):
            sides.append(reader.matrix(joints_key, (N_LEGS, 3), limit_abs=1e5))
        else:
            sides.append(regular_joints(reader.number(radius_key, lo=0.0, hi=1e5, lo_open=True)))
    problem = _geometry_problem(*sides)
    if problem:
        reader.fail(*problem)
    return sides


def masses_from_table(reader, keys):
    """The three masses (kg) of the dynamics, all or none (a missing one names its key)."""
    present = [reader.has(k) for k in keys]
    if not any(present):
        return None
    if not all(present):
        reader.fail(keys[present.index(False)], f"missing: the dynamics need all of {', '.join(keys)}")
    return tuple(reader.number(k, lo=0.0, hi=1e4, lo_open=True) for k in keys)


def _check_workspace_centre(rig, reader):
    ws = getattr(rig, "workspace", None)
    mech = rig.mechanism
    names = [c.edge_name for c in mech.pose_coordinates]
    if not ws or not all(n in ws for n in names):
        return
    centre = pose_from_edge(mech, [sum(ws[n]) / 2 for n in names])
    pose = mech.complete_pose(centre[2], centre[3], centre[4])
    ik = mech.inverse(pose)
    if not bool(ik.reachable):
        reader.fail("workspace", "its centre cannot be assembled (geometry and workspace in mm?)")
    lim, values = mech.actuator_limits(rig), ik.actuators
    for k, act in enumerate(mech.actuators):
        if not lim[k, 0] <= values[k] <= lim[k, 1]:
            unit, f = ("mm", 1.0) if act.kind == "prismatic" else ("°", 180 / math.pi)
            reader.fail("workspace", f"its centre needs {rig.actuators[k].name} at {values[k] * f:.1f} {unit}, outside "
                        f"the actuator range [{lim[k, 0] * f:g}, {lim[k, 1] * f:g}] {unit} (geometry, workspace and "
                        f"actuators in mm?)")
