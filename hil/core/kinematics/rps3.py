"""3-RPS parallel manipulator (dynamics-3rps-3rrs, Fig. 1): per leg a base revolute joint with a
tangential axis, a prismatic actuator (link 1, the cylinder pivoting at A_i, and link 2, the
rod ending in the spherical joint at B_i) and a spherical joint. The kinematics are the
generalised scheme's (`_rs3`): the actuator value is the leg length L_i itself (eq. 7)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from hil.core.kinematics import register_kind
from hil.core.kinematics._rs3 import ThreeLegRS, joints_from_table, masses_from_table
from hil.core.kinematics._rs3_forward import N_LEGS
from hil.core.kinematics.interface import Actuator, Body


@register_kind
@dataclass(frozen=True, eq=False)
class RPS3(ThreeLegRS):
    """`link1_length_mm` l1 (the cylinder), `link2_length_mm` l2 (the rod), `masses_kg` (M, m1,
    m2), `actuator_limit` the actuator's rated force (N)."""

    kind: ClassVar[str] = "3rps"
    bodies: ClassVar[tuple] = tuple(Body(f"leg{k + 1}", "leg", ("theta",), k) for k in range(N_LEGS)) + (
        Body("platform", "platform", ("roll", "pitch")),
    )
    actuators: ClassVar[tuple] = tuple(Actuator(f"L{k + 1}", "prismatic") for k in range(N_LEGS))
    estimator_defaults_origin: ClassVar[str] = "the 3rps kind's documented choices, ThreeLegRS.estimator_defaults"
    generalised_force: ClassVar[tuple] = ("force", "N")

    @classmethod
    def from_table(cls, reader) -> "RPS3":
        a, p = joints_from_table(reader)
        l1 = reader.number("link1_length_mm", lo=0.0, hi=1e4, lo_open=True, default=150.0)
        l2 = reader.number("link2_length_mm", lo=0.0, hi=1e4, lo_open=True, default=150.0)
        masses = masses_from_table(reader, ("platform_mass_kg", "link1_mass_kg", "link2_mass_kg"))
        limit = reader.number("force_limit_n", lo=0.0, hi=1e6, lo_open=True, required=False)
        return cls(a, p, l1, l2, masses, limit)

    # --- dynamics: the paper's energies (eqs. 10-23) -------------------------------------------

    def energies(self, pose, pose_dot, masses_kg, gravity_mps2):
        """Kinetic and potential energy (J) at assembled poses with their rates (mm, rad, per s),
        the paper's terms with lengths in metres: the platform, eqs. (11)-(12), a circular
        plate with I_x = I_y = M R1²/4, I_z = M R1²/2 and its mass at O2 (the platform origin);
        link 1, eq. (14), T1 = J_A1 ω²/2 with J_A1 = m1 l1²/3 and ω = θ' (eq. 15); link 2,
        eqs. (16)-(18), T2 = m2 (L'² + (L − l2/2)² ω²)/2 + J_C2 ω²/2 with J_C2 = m2 l2²/12;
        the potentials of eqs. (20)-(22), M g z, m1 g (l1/2) cos θ and m2 g (L − l2/2) cos θ
        for g along −z, written as −m g·c for the rig's gravity vector `gravity_mps2` (3,)."""
        M, m1, m2 = masses_kg
        pose = np.asarray(pose, dtype=float)
        pose_dot = np.asarray(pose_dot, dtype=float)
        g = np.asarray(gravity_mps2, dtype=float)
        (theta, td, _), (L, Ld, _) = self.leg_motion(pose, pose_dot, np.zeros_like(pose_dot))
        R, w = self.platform_rotation_and_rate(pose, pose_dot)
        r1 = self._char_mm / 1000
        l1, l2 = self.link1_length_mm / 1000, self.link2_length_mm / 1000
        L, Ld, v = L / 1000, Ld / 1000, pose_dot[..., :3] / 1000
        wb = np.einsum("...ji,...j->...i", R, w)  # ω in the platform frame
        Ix, Iz = M * r1 * r1 / 4, M * r1 * r1 / 2
        Tp = 0.5 * M * np.sum(v * v, axis=-1) + 0.5 * (Ix * wb[..., 0] ** 2 + Ix * wb[..., 1] ** 2 + Iz * wb[..., 2] ** 2)
        JA1, JC2 = m1 * l1 * l1 / 3, m2 * l2 * l2 / 12
        T1 = np.sum(0.5 * JA1 * td * td, axis=-1)
        T2 = np.sum(0.5 * m2 * (Ld * Ld + (L - l2 / 2) ** 2 * td * td) + 0.5 * JC2 * td * td, axis=-1)
        # the leg's direction and the base joints' height, for −m g·c
        s, c = np.sin(theta), np.cos(theta)
        dirs = s[..., None] * self._radial + c[..., None] * np.array([0.0, 0.0, 1.0])
        gd = dirs @ g  # g · d_i
        ga = self.base_joints_mm @ g / 1000
        P = -M * (pose[..., :3] / 1000) @ g - np.sum(m1 * (ga + (l1 / 2) * gd) + m2 * (ga + (L - l2 / 2) * gd), axis=-1)
        return Tp + T1 + T2, P

    def _leg_chain(self, L_m, masses_kg):
        """The leg bodies in the leg plane for `actuator_forces_fast` (see
        `_rs3_dynamics.leg_generalised_forces`): both links turn with θ; link 1's centre at
        l1/2 from A_i, link 2's at L − l2/2; rods, m l²/12 about their centres."""
        _, m1, m2 = masses_kg
        l1, l2 = self.link1_length_mm / 1000, self.link2_length_mm / 1000
        return ([(0.0, 0.0, 0.0)],
                [(m1, m1 * l1 * l1 / 12, 0, [(0, l1 / 2, 0.0, 0.0)]),
                 (m2, m2 * l2 * l2 / 12, 0, [(0, L_m - l2 / 2, 1.0, 0.0)])])

    def dynamic_bodies(self, pose, pose_dot, pose_ddot, masses_kg):
        """Every moving body as a rigid body for Newton-Euler, SI units: a list of (mass kg,
        inertia about the centre of mass in the base frame (..., 3, 3) kg m², centre of mass
        position (..., 3) m, velocity m/s, acceleration m/s², ω, α). The links are slender rods
        along the leg (m l²/12 about their centre, perpendicular to the leg; link 1's centre
        at l1/2 from A_i, link 2's at L − l2/2), the platform a circular plate of radius R1."""
        M, m1, m2 = masses_kg
        pose, pd, pdd = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (pose, pose_dot, pose_ddot)))
        m = self.body_motion(pose, pd, pdd)
        _, (L, Ld, Ldd) = self.leg_motion(pose, pd, pdd)
        out = [self.plate_body(M, pose, pd, pdd, m)]
        for k in range(N_LEGS):
            Rk, w, al = m.rotations[..., k, :, :], m.angular_velocity[..., k, :], m.angular_acceleration[..., k, :]
            a = self.base_joints_mm[k] / 1000
            for mass, length, s, sd, sdd in (
                (m1, self.link1_length_mm, self.link1_length_mm / 2 + 0 * L[..., k], 0 * L[..., k], 0 * L[..., k]),
                (m2, self.link2_length_mm, L[..., k] - self.link2_length_mm / 2, Ld[..., k], Ldd[..., k]),
            ):
                out.append(self.rod_body(mass, length / 1000, a, Rk, w, al, s / 1000, sd / 1000, sdd / 1000))
        return out
