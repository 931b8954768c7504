"""The planar 3-RPR's rigid-body dynamics, the "dynamics" capability of
`hil.core.dynamics.inverse` (the mixin `PlanarDynamics` of `planar_3rpr.Planar3RPR`), active
only where the rig file gives the model (`PlanarDynamicsModel.from_table`: the keys of the
3-RPS's, all or none): without them the kind's capabilities, and so its plant, sessions and
emulator output, are exactly the kinematic ones.

The bench (imu-direct-kinematics-planar-3rpr, Table 1): per leg an L16 actuator, its body
(link 1, m1) pivoting at the base revolute joint a_k and turning with the leg angle φ_k, its
rod (link 2, m2) sliding in it along u_k = (cos φ_k, sin φ_k) and ending at the platform joint;
both slender rods (m l²/12 about their centres), link 1's centre at e1 from a_k (J_A1 =
m1 (l1²/12 + e1²), the paper's m1 l1²/3 at e1 = l1/2), link 2's at e2 before the platform
joint, i.e. at r_k = L_k − e2 from a_k. The platform (M) a uniform triangular plate spanning
its three joints: its centre of mass at their centroid, I_z = M (a² + b² + c²)/36.

Gravity is the rig's `gravity_base` (3,): only its in-plane part does work (the joints carry
the normal part), so a bench lying on a table needs only the inertial forces and a vertical
bench (the paper's, gravity along −y) carries the weight.

Three forms, tested equal (tests/dynamics/test_planar_dynamics.py), each reached through
`hil.core.dynamics.inverse`: `energies` (its Lagrangian reference), `dynamic_bodies` (its
generic virtual-work form) and `actuator_forces_fast`, the virtual work in component
arithmetic: each leg's generalised forces in (φ_k, L_k),
    Q_φ = (m1 e1² + I1) φ̈ − m1 e1 g·n + m2 r (r φ̈ + 2 L̇ φ̇ − g·n) + I2 φ̈,
    Q_L = m2 (L̈ − r φ̇² − g·u),      n = (−sin φ, cos φ),
projected on the pose by ∂φ̇/∂ṗ = n·∂ḋ/∂ṗ / L and ∂L̇/∂ṗ = u·∂ḋ/∂ṗ (the rows of J), plus the
plate's M (c̈ − g)·∂ċ/∂ṗ + I_z γ̈ ∂γ̇/∂ṗ; then Jᵀ F = Q. All three pose coordinates are
independent, so the "constraint" hooks are identities. The emulated plant's affine force model
F = A L̈ + b (`plant_dynamics.affine_forces`) has the same terms in plain floats and exact
(`affine_length_forces`, tested equal to the generic one).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from hil.core.kinematics._planar_3rpr_kinematics import body_motion

# The rig keys, named as the 3-RPS's: the three masses and the two inertia lengths, all or
# none (the switch); the links' centres and the force limit optional beside them.
MASS_KEYS = ("platform_mass_kg", "link1_mass_kg", "link2_mass_kg")
LENGTH_KEYS = ("link1_length_mm", "link2_length_mm")
CENTRE_KEYS = ("link1_centre_mm", "link2_centre_mm")
LIMIT_KEY = "force_limit_n"


@dataclass(frozen=True)
class PlanarDynamicsModel:
    """The rig's dynamic model of the bench: masses (M, m1, m2) kg, the links' lengths l1, l2
    (mm; their rod inertias m l²/12), their centres e1 (from the base joint) and e2 (from the
    platform joint), mm, and the actuators' rated force (N, or None: forces computed, the
    plant kinematic)."""

    masses_kg: tuple
    link1_length_mm: float
    link2_length_mm: float
    link1_centre_mm: float
    link2_centre_mm: float
    force_limit_n: float | None = None

    @classmethod
    def from_table(cls, reader) -> "PlanarDynamicsModel | None":
        """The model from the [mechanism] table, or None where it gives none of the keys; a key
        missing beside the others, or a value out of range, fails naming the key."""
        model_keys = MASS_KEYS + LENGTH_KEYS
        present = [reader.has(k) for k in model_keys]
        if not any(present):
            for k in CENTRE_KEYS + (LIMIT_KEY,):
                if reader.has(k):
                    reader.fail(k, f"given without the dynamic model: the dynamics need all of {', '.join(model_keys)}")
            return None
        if not all(present):
            reader.fail(model_keys[present.index(False)],
                        f"missing: the dynamics need all of {', '.join(model_keys)}")
        masses = tuple(reader.number(k, lo=0.0, hi=1e4, lo_open=True) for k in MASS_KEYS)
        l1, l2 = (reader.number(k, lo=0.0, hi=1e4, lo_open=True) for k in LENGTH_KEYS)
        e1 = reader.number("link1_centre_mm", lo=0.0, hi=l1, default=l1 / 2)
        e2 = reader.number("link2_centre_mm", lo=0.0, hi=l2, default=l2 / 2)
        limit = reader.number(LIMIT_KEY, lo=0.0, hi=1e6, lo_open=True, required=False)
        return cls(masses, l1, l2, e1, e2, limit)


@functools.lru_cache(maxsize=16)
def _plate(platform_joints_flat: tuple):
    """(covariance (2, 2) m², centroid (2,) m) of the platform's joints (x1, y1, x2, ...) mm:
    the second moments per unit mass of a uniform triangle about its centroid, Σ r_i r_iᵀ / 12
    over its vertices r_i from the centroid (trace (a² + b² + c²)/36). Cached per geometry: the
    plant asks for the forces of a few states at a time."""
    joints = np.array(platform_joints_flat).reshape(3, 2) / 1000
    centroid = joints.mean(axis=0)
    r = joints - centroid
    cov = r.T @ r / 12
    cov.setflags(write=False)
    centroid.setflags(write=False)
    return cov, centroid


def _leg_state(geom, pose, pd, pdd):
    """Per leg (..., 3), SI: the unit u = (cu, su), L, L̇, L̈, φ̇, φ̈, and the platform joints'
    offsets R b_k (m) from the platform origin."""
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    b = geom.platform_joints_mm / 1000
    rbx = c[..., None] * b[:, 0] - s[..., None] * b[:, 1]
    rby = s[..., None] * b[:, 0] + c[..., None] * b[:, 1]
    a = geom.base_joints_mm / 1000
    x, y = pose[..., 0, None] / 1000, pose[..., 1, None] / 1000
    vx, vy, w = pd[..., 0, None] / 1000, pd[..., 1, None] / 1000, pd[..., 2, None]
    ax, ay, al = pdd[..., 0, None] / 1000, pdd[..., 1, None] / 1000, pdd[..., 2, None]
    dx, dy = x + rbx - a[:, 0], y + rby - a[:, 1]
    # ḋ = v + ω J R b, d̈ = a + α J R b − ω² R b (J the 90° turn)
    ddx, ddy = vx - w * rby, vy + w * rbx
    dddx, dddy = ax - al * rby - w * w * rbx, ay + al * rbx - w * w * rby
    L = np.sqrt(dx * dx + dy * dy)
    cu, su = dx / L, dy / L
    Ld = cu * ddx + su * ddy
    # along n = (−su, cu): the transverse rate L φ̇
    tr = cu * ddy - su * ddx
    phid = tr / L
    # d̈ = (L̈ − L φ̇²) u + (L φ̈ + 2 L̇ φ̇) n
    Ldd = cu * dddx + su * dddy + L * phid * phid
    phidd = ((cu * dddy - su * dddx) - 2 * Ld * phid) / L
    return cu, su, L, Ld, Ldd, phid, phidd, rbx, rby


class PlanarDynamics:
    """The "dynamics" hooks of the planar 3-RPR (see the module docstring); the kind's geometry
    (`base_joints_mm`, `platform_joints_mm`, `jacobian`) and its `dynamics_model` field."""

    independent = (0, 1, 2)
    generalised_force = ("force", "N")
    # the rig keys that switch the model on (`hil dyn forces` names them to a rig without)
    dynamics_switch = MASS_KEYS + LENGTH_KEYS

    # --- the rig's model ------------------------------------------------------------------

    @property
    def masses_kg(self):
        model = self.dynamics_model
        return None if model is None else model.masses_kg

    @property
    def actuator_limit(self):
        model = self.dynamics_model
        return None if model is None else model.force_limit_n

    def __eq__(self, other):
        # two rigs with the same joints but different dynamic models are different mechanisms
        same = super().__eq__(other)
        return same if same is not True else self.dynamics_model == other.dynamics_model

    def __hash__(self):
        return super().__hash__()

    # --- the constraint hooks: every pose coordinate is independent -------------------------

    def complete_independent(self, s) -> np.ndarray:
        return np.array(s, dtype=float)

    def complete_motion(self, pose, rates, accels):
        return np.asarray(rates, dtype=float), np.asarray(accels, dtype=float)

    def independent_jacobian(self, pose) -> np.ndarray:
        return self.jacobian(pose)

    # --- the model's numbers, SI ---------------------------------------------------------------

    def _model_si(self, masses_kg):
        """(M, m1, m2, e1, I1, e2, I2, plate covariance (2, 2), centroid (2,) m) for the masses
        given (the Lagrangian's and the virtual work's callers pass them explicitly)."""
        model = self.dynamics_model
        if model is None:
            raise ValueError(f"the {self.kind} has no dynamic model: its rig file gives none of {', '.join(MASS_KEYS + LENGTH_KEYS)}")
        M, m1, m2 = masses_kg
        l1, l2 = model.link1_length_mm / 1000, model.link2_length_mm / 1000
        cov, centroid = _plate(tuple(map(float, self.platform_joints_mm.ravel())))
        return (M, m1, m2, model.link1_centre_mm / 1000, m1 * l1 * l1 / 12, model.link2_centre_mm / 1000,
                m2 * l2 * l2 / 12, cov, centroid)

    # --- the Lagrangian reference's energies --------------------------------------------------

    def energies(self, pose, pose_dot, masses_kg, gravity_mps2):
        """Kinetic and potential energy (J) at poses with their rates (mm, rad, per s): link 1
        T1 = ½ (I1 + m1 e1²) φ̇², link 2 T2 = ½ m2 (L̇² + r² φ̇²) + ½ I2 φ̇² (r = L − e2), the
        plate ½ M |ċ|² + ½ I_z γ̇²; P = −Σ m g·c over the bodies' centres."""
        M, m1, m2, e1, I1, e2, I2, cov, centroid = self._model_si(masses_kg)
        pose, pd = np.broadcast_arrays(np.asarray(pose, dtype=float), np.asarray(pose_dot, dtype=float))
        g = np.asarray(gravity_mps2, dtype=float)[:2]
        angle, rate, _ = body_motion(self, pose, pd, np.zeros(pd.shape))
        phi, phid = angle[..., :3], rate[..., :3]
        cu, su = np.cos(phi), np.sin(phi)
        _, _, L, Ld, _, _, _, _, _ = _leg_state(self, pose, pd, np.zeros(pd.shape))
        r = L - e2
        T_legs = np.sum(0.5 * (I1 + m1 * e1 * e1) * phid ** 2 + 0.5 * m2 * (Ld ** 2 + r * r * phid ** 2)
                        + 0.5 * I2 * phid ** 2, axis=-1)
        c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
        cx = pose[..., 0] / 1000 + c * centroid[0] - s * centroid[1]
        cy = pose[..., 1] / 1000 + s * centroid[0] + c * centroid[1]
        w = pd[..., 2]
        vcx = pd[..., 0] / 1000 - w * (s * centroid[0] + c * centroid[1])
        vcy = pd[..., 1] / 1000 + w * (c * centroid[0] - s * centroid[1])
        T_plate = 0.5 * M * (vcx ** 2 + vcy ** 2) + 0.5 * M * np.trace(cov) * w * w
        a = self.base_joints_mm / 1000
        ga = a @ g
        gu = cu * g[0] + su * g[1]
        P = (-M * (cx * g[0] + cy * g[1])
             - np.sum(m1 * (ga + e1 * gu) + m2 * (ga + r * gu), axis=-1))
        return T_legs + T_plate, P

    # --- the generic virtual-work form's bodies -----------------------------------------------

    def dynamic_bodies(self, pose, pose_dot, pose_ddot, masses_kg):
        """Every moving body for Newton-Euler, SI: a list of (mass kg, inertia about the centre
        of mass in the base frame (..., 3, 3) kg m², centre (..., 3) m, its velocity, its
        acceleration, ω, α (..., 3)); the plate first, then link 1 and link 2 of each leg."""
        M, m1, m2, e1, I1, e2, I2, cov, centroid = self._model_si(masses_kg)
        pose, pd, pdd = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (pose, pose_dot, pose_ddot)))
        cu, su, L, Ld, Ldd, phid, phidd, _, _ = _leg_state(self, pose, pd, pdd)
        zero = np.zeros(pose.shape[:-1])

        def vec(x, y):
            x, y = np.broadcast_arrays(x, y)
            return np.stack([x, y, np.zeros(x.shape)], axis=-1)

        def about_z(rate):
            return np.stack([zero, zero, rate], axis=-1)

        c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
        rcx, rcy = c * centroid[0] - s * centroid[1], s * centroid[0] + c * centroid[1]
        w, al = pd[..., 2], pdd[..., 2]
        centre = vec(pose[..., 0] / 1000 + rcx, pose[..., 1] / 1000 + rcy)
        velocity = vec(pd[..., 0] / 1000 - w * rcy, pd[..., 1] / 1000 + w * rcx)
        accel = vec(pdd[..., 0] / 1000 - al * rcy - w * w * rcx, pdd[..., 1] / 1000 + al * rcx - w * w * rcy)
        # the lamina's tensor: I_xx = M C_yy, I_yy = M C_xx, I_xy = −M C_xy, I_zz = M tr C, turned by γ
        R2 = np.stack([np.stack([c, -s], axis=-1), np.stack([s, c], axis=-1)], axis=-2)
        C = R2 @ cov @ np.swapaxes(R2, -1, -2)
        plate = np.zeros(pose.shape[:-1] + (3, 3))
        plate[..., 0, 0], plate[..., 1, 1] = M * C[..., 1, 1], M * C[..., 0, 0]
        plate[..., 0, 1] = plate[..., 1, 0] = -M * C[..., 0, 1]
        plate[..., 2, 2] = M * (C[..., 0, 0] + C[..., 1, 1])
        out = [(M, plate, centre, velocity, accel, about_z(w), about_z(al))]
        a = self.base_joints_mm / 1000
        for k in range(3):
            u, n = (cu[..., k], su[..., k]), (-su[..., k], cu[..., k])
            ldk, lddk = Ld[..., k], Ldd[..., k]
            ph, phh = phid[..., k], phidd[..., k]
            u3 = vec(*u)
            rod_axis = np.eye(3) - u3[..., :, None] * u3[..., None, :]
            for mass, inertia, r, rd, rdd in ((m1, I1, e1 + 0 * ldk, 0 * ldk, 0 * ldk),
                                              (m2, I2, L[..., k] - e2, ldk, lddk)):
                # c = a + r u: ċ = ṙ u + r φ̇ n, c̈ = (r̈ − r φ̇²) u + (2 ṙ φ̇ + r φ̈) n
                radial, tang = rdd - r * ph * ph, 2 * rd * ph + r * phh
                out.append((mass, inertia * rod_axis,
                            vec(a[k, 0] + r * u[0], a[k, 1] + r * u[1]),
                            vec(rd * u[0] + r * ph * n[0], rd * u[1] + r * ph * n[1]),
                            vec(radial * u[0] + tang * n[0], radial * u[1] + tang * n[1]),
                            about_z(ph), about_z(phh)))
        return out

    # --- the plant's force model -----------------------------------------------------------------

    def length_jacobian(self, pose) -> np.ndarray:
        """d lengths / d pose: the plant's lengths are the legs themselves (the kind's `jacobian`)."""
        return self.jacobian(pose)

    def affine_length_forces(self, masses_kg, gravity_mps2, pose, pose_dot, step_s: float = 0.0):
        """(A (3, 3), b (3,)) with F = A L̈ + b the actuator forces (N) at one pose (3,) and its
        rate, L̈ the legs' accelerations (mm/s²): `plant_dynamics.affine_forces` for this kind,
        in plain floats and exact (no differences: `step_s` is not needed). With p̈ the pose's
        acceleration (SI) and J the legs' Jacobian (rows u_k, u_k·(J R b_k)), the forces are
        F = J⁻ᵀ (Mq p̈ + Q₀) + m2 (J p̈ + L̈₀ − r φ̇² − g·u), Mq = Σ_k I_k nrow_k nrow_kᵀ / L_k²
        + the plate's mass matrix (I_k = I1 + m1 e1² + I2 + m2 r_k², nrow_k = (−s, c, n·J R b)),
        and L̈ = J p̈ + L̈₀; so A = (J⁻ᵀ Mq J⁻¹ + m2)/1000 and b = F(p̈ = 0) − A L̈₀ (mm/s²)."""
        M, m1, m2, e1, I1, e2, I2, cov, centroid = self._model_si(masses_kg)
        gx, gy = float(gravity_mps2[0]), float(gravity_mps2[1])
        x, y, gam = float(pose[0]) / 1000, float(pose[1]) / 1000, float(pose[2])
        vx, vy, w = float(pose_dot[0]) / 1000, float(pose_dot[1]) / 1000, float(pose_dot[2])
        c, s = math.cos(gam), math.sin(gam)
        a, b = self._floats
        rows, nrows, l0dd, q_len0, q_phi0 = [], [], [], [], []
        mq = [[0.0] * 3 for _ in range(3)]
        for k in range(3):
            bx, by = b[2 * k] / 1000, b[2 * k + 1] / 1000
            rbx, rby = c * bx - s * by, s * bx + c * by
            dx, dy = x + rbx - a[2 * k] / 1000, y + rby - a[2 * k + 1] / 1000
            L = math.hypot(dx, dy)
            cu, su = dx / L, dy / L
            jrb = -rby * cu + rbx * su  # u·(J R b)
            nrb = rby * su + rbx * cu  # n·(J R b)
            ddx, ddy = vx - w * rby, vy + w * rbx
            Ld = cu * ddx + su * ddy
            phid = (cu * ddy - su * ddx) / L
            urb, nrbv = cu * rbx + su * rby, -su * rbx + cu * rby  # u·R b, n·R b
            r = L - e2
            inertia = I1 + m1 * e1 * e1 + I2 + m2 * r * r
            gu, gn = cu * gx + su * gy, cu * gy - su * gx
            phidd0 = (-w * w * nrbv - 2 * Ld * phid) / L
            q_phi0.append((inertia * phidd0 - m1 * e1 * gn + m2 * r * (2 * Ld * phid - gn)) / L)
            l0 = -w * w * urb + L * phid * phid
            l0dd.append(l0)
            q_len0.append(m2 * (l0 - r * phid * phid - gu))
            nrow = (-su, cu, nrb)
            rows.append((cu, su, jrb))
            nrows.append(nrow)
            f = inertia / (L * L)
            for i in range(3):
                for j in range(3):
                    mq[i][j] += f * nrow[i] * nrow[j]
        rcx, rcy = c * centroid[0] - s * centroid[1], s * centroid[0] + c * centroid[1]
        plate = ((M, 0.0, -M * rcy), (0.0, M, M * rcx),
                 (-M * rcy, M * rcx, M * (rcx * rcx + rcy * rcy + float(cov[0, 0] + cov[1, 1]))))
        for i in range(3):
            for j in range(3):
                mq[i][j] += plate[i][j]
        fx, fy = M * (-w * w * rcx - gx), M * (-w * w * rcy - gy)
        q0 = [sum(q_phi0[k] * nrows[k][i] for k in range(3)) for i in range(3)]
        q0[0] += fx
        q0[1] += fy
        q0[2] += -fx * rcy + fy * rcx
        Ji = _inverse3(rows)  # J⁻¹: (pose, leg)
        # J⁻ᵀ Mq J⁻¹ = Jiᵀ Mq Ji
        mj = [[sum(mq[i][t] * Ji[t][j] for t in range(3)) for j in range(3)] for i in range(3)]
        A = [[(sum(Ji[t][i] * mj[t][j] for t in range(3)) + (m2 if i == j else 0.0)) / 1000 for j in range(3)]
             for i in range(3)]
        F0 = [sum(Ji[t][i] * q0[t] for t in range(3)) + q_len0[i] for i in range(3)]
        l0dd_mm = [v * 1000 for v in l0dd]
        bvec = [F0[i] - sum(A[i][j] * l0dd_mm[j] for j in range(3)) for i in range(3)]
        return np.array(A), np.array(bvec)

    # --- the fast form --------------------------------------------------------------------------

    def actuator_forces_fast(self, masses_kg, s, s_dot, s_ddot, gravity_mps2) -> np.ndarray:
        """Forces (..., 3) N along (s, ṡ, s̈) (..., 3) of (x mm, y mm, γ rad), by virtual work in
        component arithmetic (the module docstring's Q_φ, Q_L and the plate)."""
        M, m1, m2, e1, I1, e2, I2, cov, centroid = self._model_si(masses_kg)
        pose, pd, pdd = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (s, s_dot, s_ddot)))
        g = np.asarray(gravity_mps2, dtype=float)
        gx, gy = g[0], g[1]
        cu, su, L, Ld, Ldd, phid, phidd, rbx, rby = _leg_state(self, pose, pd, pdd)
        r = L - e2
        gu, gn = cu * gx + su * gy, cu * gy - su * gx
        q_phi = (I1 + m1 * e1 * e1 + I2) * phidd - m1 * e1 * gn + m2 * r * (r * phidd + 2 * Ld * phid - gn)
        q_len = m2 * (Ldd - r * phid * phid - gu)
        # ∂ḋ/∂ṗ for ṗ = (ẋ, ẏ, γ̇) in SI: (1, 0), (0, 1), (−R b_y, R b_x)
        t_phi = q_phi / L
        qx = np.sum(-t_phi * su, axis=-1)
        qy = np.sum(t_phi * cu, axis=-1)
        qg = np.sum(t_phi * (su * rby + cu * rbx), axis=-1)
        # the plate: its centroid at p + R c̄
        c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
        rcx, rcy = c * centroid[0] - s * centroid[1], s * centroid[0] + c * centroid[1]
        w, al = pd[..., 2], pdd[..., 2]
        fx = M * (pdd[..., 0] / 1000 - al * rcy - w * w * rcx - gx)
        fy = M * (pdd[..., 1] / 1000 + al * rcx - w * w * rcy - gy)
        qx = qx + fx
        qy = qy + fy
        qg = qg - fx * rcy + fy * rcx + M * np.trace(cov) * al
        # Jᵀ F = Q − (the rods' axial share, Σ Q_L,k J_k, i.e. F_k += Q_L,k): J_k = (u, u·(J R b))
        j3 = cu * (-rby) + su * rbx
        q = np.stack([qx, qy, qg], axis=-1)
        J = np.stack([cu, su, j3], axis=-1)  # (..., leg, pose)
        F = np.linalg.solve(np.swapaxes(J, -1, -2), q[..., None])[..., 0]
        return F + q_len


def _inverse3(m):
    """The inverse (nested lists) of a 3×3 matrix of floats given as rows, by the adjugate."""
    (a, b, c), (d, e, f), (g, h, i) = m
    co = ((e * i - f * h, f * g - d * i, d * h - e * g),
          (c * h - b * i, a * i - c * g, b * g - a * h),
          (b * f - c * e, c * d - a * f, a * e - b * d))
    inv_det = 1.0 / (a * co[0][0] + b * co[0][1] + c * co[0][2])
    return [[co[j][r] * inv_det for j in range(3)] for r in range(3)]
