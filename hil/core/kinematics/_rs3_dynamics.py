"""The inverse dynamics of the generalised scheme (dynamics-3rps-3rrs, Fig. 3) in component
arithmetic: the mixin `FastDynamicsRS` of `_rs3.ThreeLegRS`, the fast form of
`hil.core.dynamics.inverse` (tested equal to its Lagrangian reference and to its virtual-work
form, tests/dynamics/test_rs3_dynamics_fast.py).

The same principle of virtual work as `inverse.actuator_forces`, Q_j = Σ_b m_b (a_b − g)·∂v_b/∂ṡ_j
+ (I_b α_b + ω_b × I_b ω_b)·∂ω_b/∂ṡ_j, with closed-form Jacobians in place of the kind's motion
called once per independent rate:
- the tangent map from the constraint rows t_i·v + (ρ_i × t_i)·ω = 0 (ρ_i = R p_i), one 3×3
  inverse per sample in (ẋ, ẏ, yaw') for the three unit rates of z, roll, pitch and for the
  accelerations (the twice differentiated constraints, the same matrix);
- each leg's bodies move with its angle θ_i and equivalent length L_i only, so their share of
  Q is the leg's generalised forces (Q_θ, Q_L) in (θ_i, L_i), projected by ∂θ̇_i/∂ṡ_j and
  ∂L̇_i/∂ṡ_j; a kind describes its leg bodies in the leg plane by `_leg_chain` (rods whose
  angles are θ + β_k(L) and whose centres are sums r(L) x(φ_k) from the base joint);
- the platform a plate (`plate_body`'s inertia) in its own frame;
- the actuator forces from Jᵀ F = Q, J_ij = du_i/dL_i ∂L̇_i/∂ṡ_j.
Every quantity is an array over the samples (legs in a last axis of 3), in SI units: lengths in
m, so z's rates are converted at the entry.
"""

from __future__ import annotations

import numpy as np

from hil.core.kinematics.interface import wrap_angle


def _inverse3(m):
    """Inverse of 3×3 matrices given as nested lists of arrays (m[row][col]), by the adjugate."""
    c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1]
    c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2]
    c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_det = 1.0 / (m[0][0] * c00 + m[0][1] * c01 + m[0][2] * c02)
    return [
        [c00 * inv_det, (m[0][2] * m[2][1] - m[0][1] * m[2][2]) * inv_det, (m[0][1] * m[1][2] - m[0][2] * m[1][1]) * inv_det],
        [c01 * inv_det, (m[0][0] * m[2][2] - m[0][2] * m[2][0]) * inv_det, (m[0][2] * m[1][0] - m[0][0] * m[1][2]) * inv_det],
        [c02 * inv_det, (m[0][1] * m[2][0] - m[0][0] * m[2][1]) * inv_det, (m[0][0] * m[1][1] - m[0][1] * m[1][0]) * inv_det],
    ]


def _apply3(inv, b):
    """inv (nested 3×3) times the vector b: three arrays (the legs' rows summed)."""
    return [inv[r][0] * b[..., 0] + inv[r][1] * b[..., 1] + inv[r][2] * b[..., 2] for r in range(3)]


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def leg_generalised_forces(chain, theta, td, tdd, L, Ld, Ldd, g_r, g_z):
    """(Q_θ, Q_L) (..., 3) of the legs' bodies in the leg planes (radial, vertical), from the
    kind's `_leg_chain`: body angle φ = θ + β(L), centre c = Σ r(L) x(φ_k) from the base joint
    with x(φ) = (sin φ, cos φ); Q_q = Σ m (c̈ − g)·∂ċ/∂q̇ + I_c φ̈ ∂φ̇/∂q̇ for q = θ, L."""
    angles, bodies = chain
    phi = []
    for beta, b1, b2 in angles:
        p = theta + beta
        s, c = np.sin(p), np.cos(p)
        # φ, φ', φ'' and the direction x = (s, c) with x' = (c, −s)
        phi.append((td + b1 * Ld, tdd + b1 * Ldd + b2 * Ld * Ld, b1, s, c))
    q_theta, q_len = 0.0, 0.0
    for mass, inertia, k_body, terms in bodies:
        acc_r = acc_z = 0.0
        dth_r = dth_z = dl_r = dl_z = 0.0
        for k, r, r1, r2 in terms:
            pd, pdd, b1, s, c = phi[k]
            rd, rdd = r1 * Ld, r1 * Ldd + r2 * Ld * Ld
            # c̈ of r x(φ): r̈ x + (2 ṙ φ̇ + r φ̈) x' − r φ̇² x
            tang, norm = 2 * rd * pd + r * pdd, rdd - r * pd * pd
            acc_r = acc_r + norm * s + tang * c
            acc_z = acc_z + norm * c - tang * s
            # ∂ċ/∂θ̇ = r x'; ∂ċ/∂L̇ = r' x + r β' x'
            dth_r, dth_z = dth_r + r * c, dth_z - r * s
            dl_r, dl_z = dl_r + r1 * s + r * b1 * c, dl_z + r1 * c - r * b1 * s
        fr, fz = mass * (acc_r - g_r), mass * (acc_z - g_z)
        pdd_b, b1_b = phi[k_body][1], phi[k_body][2]
        q_theta = q_theta + fr * dth_r + fz * dth_z + inertia * pdd_b
        q_len = q_len + fr * dl_r + fz * dl_z + inertia * pdd_b * b1_b
    return q_theta, q_len


class FastDynamicsRS:
    """`actuator_forces_fast` of `ThreeLegRS` (its geometry: base_joints_mm,
    platform_joints_mm, _axes, _radial, _char_mm; its hooks _leg_chain, _actuator_per_length,
    actuators)."""

    def actuator_forces_fast(self, masses_kg, s, s_dot, s_ddot, gravity_mps2) -> np.ndarray:
        """Forces / torques (..., 3) (N, N·m) along (s, ṡ, s̈) (..., 3) of (z mm, roll, pitch
        rad), by virtual work in component arithmetic (see the module docstring); NaN where
        the pose does not assemble."""
        M = masses_kg[0]  # the links' masses reach the legs through `_leg_chain`
        s, sd, sdd = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (s, s_dot, s_ddot)))
        shape = s.shape[:-1]
        s, sd, sdd = (v.reshape(-1, 3) for v in (s, sd, sdd))
        g = np.asarray(gravity_mps2, dtype=float)
        t, e = self._axes, self._radial
        tx, ty, tz = t[:, 0], t[:, 1], t[:, 2]
        p = self.platform_joints_mm

        # --- the pose: `complete_pose` (x, y, yaw from z, roll, pitch; yaw nearest 0) -------
        roll, pitch = s[:, 1], s[:, 2]
        cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
        zero, one = np.zeros(len(s)), np.ones(len(s))
        Q = [[cp, sp * sr, sp * cr], [zero, cr, -sr], [-sp, cp * sr, cp * cr]]  # Ry(pitch) Rx(roll)
        qx, qy, qz = (Q[r][0][:, None] * p[:, 0] + Q[r][1][:, None] * p[:, 1] + Q[r][2][:, None] * p[:, 2]
                      for r in range(3))
        A, B = tx * qx + ty * qy, ty * qx - tx * qy
        txb, tyb = np.broadcast_to(tx, A.shape), np.broadcast_to(ty, A.shape)

        def det(u, v, w):
            return (u[:, 0] * (v[:, 1] * w[:, 2] - v[:, 2] * w[:, 1]) + u[:, 1] * (v[:, 2] * w[:, 0] - v[:, 0] * w[:, 2])
                    + u[:, 2] * (v[:, 0] * w[:, 1] - v[:, 1] * w[:, 0]))
        null = [det(tyb, A, B), -det(txb, A, B), det(txb, tyb, B), -det(txb, tyb, A)]
        scale = np.hypot(null[2], null[3])
        rhs = np.sum(t * self.base_joints_mm, axis=1) - tz * qz
        with np.errstate(invalid="ignore", divide="ignore"):
            ok = (scale > 1e-12 * np.max(np.abs(np.stack(null)), axis=0)) & np.all(
                np.abs(rhs) < 1e-9 * (1 + self._char_mm), axis=1)
            sign = np.where(null[2] / scale < 0, -1.0, 1.0)  # cos yaw ≥ 0: the yaw nearest 0
            cy, sy = sign * null[2] / scale, sign * null[3] / scale
            yaw = np.arctan2(sy, cy)
            x0, y0 = sign * null[0] / scale / 1000, sign * null[1] / scale / 1000
        yaw = wrap_angle(yaw)
        cy, sy = np.cos(yaw), np.sin(yaw)
        R = [[cy * Q[0][c] - sy * Q[1][c] for c in range(3)], [sy * Q[0][c] + cy * Q[1][c] for c in range(3)], Q[2]]
        pm = p / 1000
        rho = [R[r][0][:, None] * pm[:, 0] + R[r][1][:, None] * pm[:, 1] + R[r][2][:, None] * pm[:, 2] for r in range(3)]

        # --- rates: the constraint rows in (ẋ, ẏ, yaw') -----------------------------------
        k = _cross(rho, (tx, ty, tz))  # ρ_i × t_i
        inv = _inverse3([[txb[:, i], tyb[:, i], k[2][:, i]] for i in range(3)])
        ux = (R[0][0], R[1][0], R[2][0])
        uy = (-sy, cy, zero)
        kux, kuy = (_dot(k, tuple(c[:, None] for c in u)) for u in (ux, uy))
        # per unit rate of z, roll, pitch: (ẋ, ẏ, yaw')
        dep = [_apply3(inv, -np.broadcast_to(tz, kux.shape)), _apply3(inv, -kux), _apply3(inv, -kuy)]
        v_unit = [(dep[0][0], dep[0][1], one), (dep[1][0], dep[1][1], zero), (dep[2][0], dep[2][1], zero)]
        w_unit = [(zero, zero, dep[0][2]), (ux[0], ux[1], ux[2] + dep[1][2]), (uy[0], uy[1], dep[2][2])]
        sdm = [sd[:, 0] / 1000, sd[:, 1], sd[:, 2]]
        sddm = [sdd[:, 0] / 1000, sdd[:, 1], sdd[:, 2]]
        v = tuple(sum(v_unit[j][c] * sdm[j] for j in range(3)) for c in range(3))
        w = tuple(sum(w_unit[j][c] * sdm[j] for j in range(3)) for c in range(3))
        yaw_d = sum(dep[j][2] * sdm[j] for j in range(3))

        # --- accelerations: the twice differentiated constraints, the same matrix ------------
        ux_d = _cross((sdm[2] * uy[0], sdm[2] * uy[1], yaw_d), ux)
        uy_d = (-yaw_d * uy[1], yaw_d * uy[0], zero)
        alpha_k = tuple(sddm[1] * ux[c] + sddm[2] * uy[c] + sdm[1] * ux_d[c] + sdm[2] * uy_d[c] for c in range(3))
        wrho = _dot(tuple(w[c][:, None] for c in range(3)), rho)
        ww = _dot(w, w)[:, None]
        wwr = tuple(w[c][:, None] * wrho - rho[c] * ww for c in range(3))  # ω × (ω × ρ)
        acc_rhs = -(tz * sddm[0][:, None] + _dot(k, tuple(a[:, None] for a in alpha_k)) + _dot((tx, ty, tz), wwr))
        xdd, ydd, yaw_dd = _apply3(inv, acc_rhs)
        a0 = (xdd, ydd, sddm[0])
        alpha = (alpha_k[0], alpha_k[1], alpha_k[2] + yaw_dd)

        # --- the legs: d = r0 + ρ − a, its rates and accelerations; θ, L and their partials --
        am = self.base_joints_mm / 1000
        d = (x0[:, None] + rho[0] - am[:, 0], y0[:, None] + rho[1] - am[:, 1], s[:, 0, None] / 1000 + rho[2] - am[:, 2])
        ex, ey, ez = e[:, 0], e[:, 1], e[:, 2]
        h, vz = ex * d[0] + ey * d[1] + ez * d[2], d[2]
        D = h * h + vz * vz
        L = np.sqrt(_dot(d, d))
        dd_unit = [tuple(v_unit[j][c][:, None] + wc for c, wc in enumerate(
            _cross(tuple(w_unit[j][c][:, None] for c in range(3)), rho))) for j in range(3)]
        th_unit = [(vz * (ex * u[0] + ey * u[1] + ez * u[2]) - h * u[2]) / D for u in dd_unit]
        l_unit = [_dot(d, u) / L for u in dd_unit]
        dd = tuple(sum(dd_unit[j][c] * sdm[j][:, None] for j in range(3)) for c in range(3))
        wr = _cross(tuple(w[c][:, None] for c in range(3)), rho)
        ar = _cross(tuple(alpha[c][:, None] for c in range(3)), rho)
        wwr2 = _cross(tuple(w[c][:, None] for c in range(3)), wr)
        ddd = tuple(a0[c][:, None] + ar[c] + wwr2[c] for c in range(3))
        hd, vzd = ex * dd[0] + ey * dd[1] + ez * dd[2], dd[2]
        hdd, vzdd = ex * ddd[0] + ey * ddd[1] + ez * ddd[2], ddd[2]
        theta = np.arctan2(h, vz)
        td = (vz * hd - h * vzd) / D
        tdd = (vz * hdd - h * vzdd) / D - 2 * td * (h * hd + vz * vzd) / D
        Ld = _dot(d, dd) / L
        Ldd = (_dot(dd, dd) + _dot(d, ddd) - Ld * Ld) / L
        q_theta, q_len = leg_generalised_forces(self._leg_chain(L, masses_kg), theta, td, tdd, L, Ld, Ldd,
                                                ex * g[0] + ey * g[1] + ez * g[2], g[2])

        # --- the platform: a plate, in its own frame ------------------------------------------
        r1 = self._char_mm / 1000
        Ix, Iz = M * r1 * r1 / 4, M * r1 * r1 / 2

        def body(vec):
            return tuple(R[0][c] * vec[0] + R[1][c] * vec[1] + R[2][c] * vec[2] for c in range(3))
        wb, ab = body(w), body(alpha)
        iw = (Ix * wb[0], Ix * wb[1], Iz * wb[2])
        wxiw = _cross(wb, iw)
        moment = (Ix * ab[0] + wxiw[0], Ix * ab[1] + wxiw[1], Iz * ab[2] + wxiw[2])
        force = tuple(M * (a0[c] - g[c]) for c in range(3))
        q = [_dot(force, v_unit[j]) + _dot(moment, body(w_unit[j]))
             + np.sum(q_theta * th_unit[j] + q_len * l_unit[j], axis=1) for j in range(3)]

        # --- Jᵀ F = Q with J_ij = du_i/dL_i ∂L̇_i/∂ṡ_j (actuator values in SI) -------------------
        per_m = self._actuator_per_length(L * 1000) * np.array(
            [1.0 if a.kind == "prismatic" else 1000.0 for a in self.actuators])
        F = _apply3(_inverse3([[per_m[:, i] * l_unit[j][:, i] for i in range(3)] for j in range(3)]),
                    np.stack(q, axis=-1))
        out = np.stack(F, axis=-1)
        out[~ok] = np.nan
        return out.reshape(shape + (3,))
