"""3-RRS parallel manipulator (dynamics-3rps-3rrs, Fig. 2): per leg a base revolute joint with a
tangential axis carrying the crank (link 1, length M_i), a second revolute joint (the knee,
axis parallel to the first) driven by a servo, the coupler (link 2, length N_i) and a spherical
joint on the platform. The knee angle φ_i between crank and coupler fixes the equivalent leg
length L_i = |A_i B_i| by eq. (1), L² = M² + N² − 2 M N cos φ, and back by eq. (8); so the
kinematics are the generalised scheme's (`_rs3`) with φ as the actuator value (rad inside,
degrees at the edges).

The knee sits on the outer side of the line A_i B_i: the crank turns by θ + δ about t_i and the
coupler by θ − ε, δ and ε the triangle's angles at A_i and B_i (law of cosines), θ the
equivalent leg's angle. Bodies: crank1..3, coupler1..3, platform; the shipped rig carries IMUs on
the cranks and the platform.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from hil.core.kinematics import _rs3_motion_c, register_kind
from hil.core.kinematics._rs3 import ThreeLegRS, joints_from_table, masses_from_table
from hil.core.kinematics._rs3_forward import N_LEGS, cross3
from hil.core.kinematics.interface import (
    DK_INCONSISTENT,
    DK_INVALID_INPUT,
    Actuator,
    Body,
    ForwardResult,
)

_EZ = np.array([0.0, 0.0, 1.0])


def _angle_terms(a, b, L, Ld, Ldd):
    """The triangle's angle opposite side b between sides a (fixed) and L (varying), and its
    first two time derivatives: δ = acos(c), c = (a² + L² − b²)/(2 a L)."""
    k = (a * a - b * b) / (2 * a)
    c = k / L + L / (2 * a)
    c1 = -k / (L * L) + 1 / (2 * a)  # dc/dL
    c2 = 2 * k / (L * L * L)  # d²c/dL²
    with np.errstate(invalid="ignore", divide="ignore"):
        sq = np.sqrt(1 - c * c)
        d1 = -c1 / sq  # dδ/dL
        d2 = -c2 / sq - c1 * c1 * c / (sq * sq * sq)
        return np.arccos(c), d1 * Ld, d2 * Ld * Ld + d1 * Ldd


@register_kind
@dataclass(frozen=True, eq=False)
class RRS3(ThreeLegRS):
    """`link1_length_mm` M (the crank), `link2_length_mm` N (the coupler), `masses_kg` (M, m1,
    m2) the platform's, the crank's and the coupler's; `actuator_limit` the servo's stall
    torque (N·m); `servo_range_rad` (low, high) of the knee angle φ."""

    servo_range_rad: tuple = (0.0, math.pi)

    kind: ClassVar[str] = "3rrs"
    bodies: ClassVar[tuple] = (
        tuple(Body(f"crank{k + 1}", "leg", ("theta",), k) for k in range(N_LEGS))
        + tuple(Body(f"coupler{k + 1}", "leg", ("theta",), k, needed=False) for k in range(N_LEGS))
        + (Body("platform", "platform", ("roll", "pitch")),)
    )
    body_legs: ClassVar[tuple] = tuple(range(N_LEGS)) * 2
    actuators: ClassVar[tuple] = tuple(Actuator(f"phi{k + 1}", "rotary") for k in range(N_LEGS))
    estimator_defaults_origin: ClassVar[str] = "the 3rrs kind's documented choices, ThreeLegRS.estimator_defaults"
    generalised_force: ClassVar[tuple] = ("torque", "N·m")

    _mn: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "_mn", (float(self.link1_length_mm), float(self.link2_length_mm)))
        object.__setattr__(self, "_floats", self._floats + (tuple(map(float, self.servo_range_rad)),))

    @classmethod
    def from_table(cls, reader) -> "RRS3":
        a, p = joints_from_table(reader)
        m = reader.number("crank_length_mm", lo=0.0, hi=1e4, lo_open=True)
        n = reader.number("coupler_length_mm", lo=0.0, hi=1e4, lo_open=True)
        masses = masses_from_table(reader, ("platform_mass_kg", "crank_mass_kg", "coupler_mass_kg"))
        limit = reader.number("stall_torque_nm", lo=0.0, hi=1e4, lo_open=True, required=False)
        lo, hi = reader.range("servo_range_deg", lo=0.0, hi=180.0)
        return cls(a, p, m, n, masses, limit, (math.radians(lo), math.radians(hi)))

    @staticmethod
    def check_rig(rig, reader) -> None:
        """The rig loader's [[actuators]] are linear (min_length_mm, stroke_mm): for this kind
        they must give the equivalent leg's span that eq. (1) gives at the ends of
        `servo_range_deg` (within 0.5 mm), so the two descriptions cannot drift apart; then the
        workspace centre must be reachable within the servo range."""
        mech = rig.mechanism
        span = mech._lengths_of(np.array(mech.servo_range_rad))
        for k, act in enumerate(rig.actuators):
            for key, want, got in (("min_length_mm", span[0], act.min_length_mm),
                                   ("stroke_mm", span[1] - span[0], act.stroke_mm)):
                if abs(want - got) > 0.5:
                    reader.fail("actuators", f"{act.name}: {key} = {got:g} mm, but eq. (1) at servo_range_deg gives "
                                f"{want:.2f} mm (the equivalent leg's span)")
        ThreeLegRS.check_rig(rig, reader)

    # --- eq. (1) and (8) ---------------------------------------------------------------------

    def _lengths_of(self, actuators):
        """Eq. (1): L = (M² + N² − 2 M N cos φ)^½; NaN outside 0 ≤ φ ≤ π."""
        phi = np.asarray(actuators, dtype=float)
        m, n = self._mn
        with np.errstate(invalid="ignore"):
            ok = (phi >= 0) & (phi <= math.pi)
        return np.where(ok, np.sqrt(np.maximum(m * m + n * n - 2 * m * n * np.cos(phi), 0.0)), np.nan)

    def actuator_values(self, lengths_mm):
        """Eq. (8): φ = arccos((M² + N² − L²)/(2 M N)); NaN where |M − N| ≤ L ≤ M + N fails."""
        L = np.asarray(lengths_mm, dtype=float)
        m, n = self._mn
        c = (m * m + n * n - L * L) / (2 * m * n)
        with np.errstate(invalid="ignore"):
            return np.where(np.abs(c) <= 1, np.arccos(np.clip(c, -1, 1)), np.nan)

    def _actuator_per_length(self, lengths_mm):
        """dφ/dL = L / (M N sin φ)."""
        L = np.asarray(lengths_mm, dtype=float)
        m, n = self._mn
        with np.errstate(invalid="ignore", divide="ignore"):
            return L / (m * n * np.sin(self.actuator_values(L)))

    def actuator_limits(self, rig) -> np.ndarray:
        return np.tile(np.array(self.servo_range_rad, dtype=float), (N_LEGS, 1))

    # --- leg bodies -------------------------------------------------------------------------

    def _leg_body_angles(self, theta, theta_d, theta_dd, L, Ld, Ldd, *, form: str = "auto"):
        m, n = self._mn
        # δ at A (between crank and A B) and ε at B (between coupler and A B): in C (the same
        # terms, tested equal) where built and `form` is "auto", else in one stacked numpy call
        # (the emulator's IMUs and truth ask for them every block)
        if form == "auto" and _rs3_motion_c.available():
            terms = _rs3_motion_c.triangle_angles((m, n), (n, m), L, Ld, Ldd)
        else:
            shape = (2,) + (1,) * np.ndim(L)
            a, b = np.array([m, n]).reshape(shape), np.array([n, m]).reshape(shape)
            terms = _angle_terms(a, b, L, Ld, Ldd)
        return tuple(np.concatenate([t + v[0], t - v[1]], axis=-1) for t, v in zip((theta, theta_d, theta_dd), terms))

    def _knees(self, angles, rates, accels):
        """Knee positions, velocities, accelerations (..., 3, 3) mm from the crank's motion."""
        m, _ = self._mn
        c, s = np.cos(angles[..., :N_LEGS])[..., None], np.sin(angles[..., :N_LEGS])[..., None]
        x = s * self._radial + c * _EZ
        w = rates[..., :N_LEGS, None] * self._axes
        al = accels[..., :N_LEGS, None] * self._axes
        xd = cross3(w, x)
        return self.base_joints_mm + m * x, m * xd, m * (cross3(al, x) + cross3(w, xd))

    def _leg_body_origins(self, angles, rates, accels):
        """Cranks at the base joints, couplers at the knees."""
        k, kd, kdd = self._knees(angles, rates, accels)
        a = np.broadcast_to(self.base_joints_mm, k.shape)
        z = np.zeros(k.shape)
        return np.concatenate([a, k], axis=-2), np.concatenate([z, kd], axis=-2), np.concatenate([z, kdd], axis=-2)

    # --- orientation-based direct kinematics --------------------------------------------------

    def forward_orientation(self, angles, legs=None, **options) -> ForwardResult:
        """The pose from the cranks' angles and the platform's roll and pitch (the coupler
        angles in `angles`, (..., 8) in `body_angles` order, are not used: the shipped rig has
        no IMU on them). x, y and the yaw follow from the constraints; each crank fixes its
        knee K_i, and |B_i(z) − K_i| = N is a quadratic in z whose upper root (the platform
        above the knees) is leg i's height; the legs in `legs` (0-based, all when None) are
        averaged. Residual: the largest coupler-length error (mm) at the fused height;
        DK_INCONSISTENT above `inconsistent_mm` (default 1 mm) or where a leg has no root."""
        ang = np.asarray(angles, dtype=float)
        legs = list(range(N_LEGS) if legs is None else legs)
        inconsistent_mm = float(options.get("inconsistent_mm", 1.0))
        crank, roll, pitch = ang[..., :N_LEGS], ang[..., 2 * N_LEGS], ang[..., 2 * N_LEGS + 1]
        invalid = ~np.all(np.isfinite(ang[..., list(range(N_LEGS)) + [2 * N_LEGS, 2 * N_LEGS + 1]]), axis=-1)
        base = self.complete_pose(np.zeros_like(roll), np.where(invalid, 0, roll), np.where(invalid, 0, pitch))
        _, joints, _, _ = self._legs(base)
        m, n = self._mn
        c, s = np.cos(crank)[..., None], np.sin(crank)[..., None]
        knees = self.base_joints_mm + m * (s * self._radial + c * _EZ)
        w = joints - knees
        disc = w[..., 2] ** 2 - np.sum(w * w, axis=-1) + n * n
        with np.errstate(invalid="ignore"):
            z_leg = -w[..., 2] + np.sqrt(disc)
        z = np.mean(z_leg[..., legs], axis=-1)
        e = w + z[..., None, None] * _EZ
        err = np.abs(np.sqrt(np.sum(e * e, axis=-1)) - n)[..., legs]
        resid = np.max(err, axis=-1)
        pose = base.copy()
        pose[..., 2] = z
        bad = ~np.isfinite(resid) | ~(resid <= inconsistent_mm)
        status = np.where(invalid, DK_INVALID_INPUT, np.where(bad, DK_INCONSISTENT, 0))
        pose = np.where((invalid | ~np.isfinite(resid))[..., None], np.nan, pose)
        return ForwardResult(pose, np.where(invalid, np.nan, resid), status, np.zeros(status.shape, dtype=np.int64))

    # --- dynamics: eqs. (10)-(23) for the 3-RRS ("analogical" to the 3-RPS) --------------------

    def energies(self, pose, pose_dot, masses_kg, gravity_mps2):
        """Kinetic and potential energy (J), the 3-RPS's terms carried over as the paper says:
        the platform a circular plate (eqs. 11-12); the crank a rod turning about A_i,
        T1 = J_A1 ω1²/2 with J_A1 = m1 M²/3; the coupler T2 = m2 |v_C|²/2 + J_C2 ω2²/2 with
        J_C2 = m2 N²/12 and v_C its centre's velocity; potentials −m g·c."""
        Mp, m1, m2 = masses_kg
        pose = np.asarray(pose, dtype=float)
        pose_dot = np.asarray(pose_dot, dtype=float)
        g = np.asarray(gravity_mps2, dtype=float)
        (theta, td, _), (L, Ld, _) = self.leg_motion(pose, pose_dot, np.zeros_like(pose_dot))
        ang, rate, acc = self._leg_body_angles(theta, td, 0 * td, L, Ld, 0 * Ld)
        R, w = self.platform_rotation_and_rate(pose, pose_dot)
        r1 = self._char_mm / 1000
        mm, nn = self.link1_length_mm / 1000, self.link2_length_mm / 1000
        v = pose_dot[..., :3] / 1000
        wb = np.einsum("...ji,...j->...i", R, w)
        Ix, Iz = Mp * r1 * r1 / 4, Mp * r1 * r1 / 2
        Tp = 0.5 * Mp * np.sum(v * v, axis=-1) + 0.5 * (Ix * wb[..., 0] ** 2 + Ix * wb[..., 1] ** 2 + Iz * wb[..., 2] ** 2)
        wc, wn = rate[..., :N_LEGS], rate[..., N_LEGS:]
        xc = np.sin(ang[..., :N_LEGS])[..., None] * self._radial + np.cos(ang[..., :N_LEGS])[..., None] * _EZ
        xn = np.sin(ang[..., N_LEGS:])[..., None] * self._radial + np.cos(ang[..., N_LEGS:])[..., None] * _EZ
        # d/dt of x = sin φ e + cos φ e_z is φ' (cos φ e − sin φ e_z), perpendicular to x
        xc_d = np.cos(ang[..., :N_LEGS])[..., None] * self._radial - np.sin(ang[..., :N_LEGS])[..., None] * _EZ
        xn_d = np.cos(ang[..., N_LEGS:])[..., None] * self._radial - np.sin(ang[..., N_LEGS:])[..., None] * _EZ
        vC = mm * wc[..., None] * xc_d + (nn / 2) * wn[..., None] * xn_d
        T1 = np.sum(0.5 * (m1 * mm * mm / 3) * wc * wc, axis=-1)
        T2 = np.sum(0.5 * m2 * np.sum(vC * vC, axis=-1) + 0.5 * (m2 * nn * nn / 12) * wn * wn, axis=-1)
        a = self.base_joints_mm / 1000
        c1 = a + (mm / 2) * xc
        c2 = a + mm * xc + (nn / 2) * xn
        P = -Mp * (pose[..., :3] / 1000) @ g - np.sum(m1 * (c1 @ g) + m2 * (c2 @ g), axis=-1)
        return Tp + T1 + T2, P

    def _leg_chain(self, L_m, masses_kg):
        """The leg bodies in the leg plane for `actuator_forces_fast` (see
        `_rs3_dynamics.leg_generalised_forces`): the crank at θ + δ(L), its centre at M/2 from
        A_i; the coupler at θ − ε(L), its centre at the knee M x(θ + δ) plus N/2 along it; δ, ε
        and their derivatives in L from `_angle_terms` at unit rate; rods, m l²/12."""
        _, m1, m2 = masses_kg
        mm, nn = self.link1_length_mm / 1000, self.link2_length_mm / 1000
        one, zero = np.ones_like(L_m), np.zeros_like(L_m)
        delta = _angle_terms(mm, nn, L_m, one, zero)
        eps = _angle_terms(nn, mm, L_m, one, zero)
        return ([delta, tuple(-v for v in eps)],
                [(m1, m1 * mm * mm / 12, 0, [(0, mm / 2, 0.0, 0.0)]),
                 (m2, m2 * nn * nn / 12, 1, [(0, mm, 0.0, 0.0), (1, nn / 2, 0.0, 0.0)])])

    def dynamic_bodies(self, pose, pose_dot, pose_ddot, masses_kg):
        """The platform (a plate), the cranks (rods turning about A_i, centre at M/2) and the
        couplers (rods from the knee, centre at N/2), SI units (see ThreeLegRS.rod_body)."""
        Mp, m1, m2 = masses_kg
        pose, pd, pdd = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (pose, pose_dot, pose_ddot)))
        mo = self.body_motion(pose, pd, pdd)
        (theta, td, tdd), (L, Ld, Ldd) = self.leg_motion(pose, pd, pdd)
        ang, rate, acc = self._leg_body_angles(theta, td, tdd, L, Ld, Ldd)
        k, kd, kdd = self._knees(ang, rate, acc)
        out = [self.plate_body(Mp, pose, pd, pdd, mo)]
        mm, nn = self.link1_length_mm / 1000, self.link2_length_mm / 1000
        zero = np.zeros(pose.shape[:-1])
        for i in range(N_LEGS):
            for b, mass, length, origin in ((i, m1, mm, self.base_joints_mm[i] / 1000),
                                            (N_LEGS + i, m2, nn, (k[..., i, :] / 1000, kd[..., i, :] / 1000,
                                                                  kdd[..., i, :] / 1000))):
                out.append(self.rod_body(mass, length, origin, mo.rotations[..., b, :, :], mo.angular_velocity[..., b, :],
                                         mo.angular_acceleration[..., b, :], zero + length / 2, zero, zero))
        return out
