"""6-UPS inverse kinematics and body motion in component arithmetic: the batch forms behind
`Stewart6UPS.inverse` and `Stewart6UPS.body_motion` (and the readable reference beside them,
`body_motion_reference`; the class keeps the conventions). Private to the 6ups kind
(hil/core/kinematics/stewart_6ups.py)."""

from __future__ import annotations

import numpy as np

from hil.core.kinematics.interface import BodyMotion
from hil.core.kinematics._stewart_6ups_terms import (
    N_LEGS,
    _IK_BLOCK,
    _ROWS5,
    _SMALL_BLOCK,
    _ArrayOps,
    _cross5,
    _dot3,
    _rows5,
    _rpy_terms,
)


def inverse_arrays(geom, flat):
    """`Stewart6UPS.inverse` of poses (n, 6): lengths (n, 6), rotations (n, 7, 3, 3), platform
    joints (n, 6, 3) and reachable (n,).

    Component arithmetic over (legs, samples) arrays, so every numpy call runs along the
    samples: each component is computed once into a (63, m) block laid out as a sample's 63
    rotation entries, which one transposed copy writes out (tests/kinematics check it
    bit-equal to the same expressions evaluated pose by pose)."""
    n = len(flat)
    if n <= _SMALL_BLOCK:
        return _inverse_small(geom, flat)
    lengths = np.empty((n, N_LEGS))
    rot = np.empty((n, N_LEGS + 1, 3, 3))
    joints = np.empty((n, N_LEGS, 3))
    reach = np.empty(n, dtype=bool)
    block = min(n, _IK_BLOCK)
    work = np.empty((9 * (N_LEGS + 1), block))  # a sample's rotation entries, in rot's order
    work_j = np.empty((3 * N_LEGS, block))  # a sample's joint coordinates, in joints' order
    columns = geom._ik_columns
    if block > _SMALL_BLOCK:
        # numpy's inner loop along the samples is about twice as fast when neither operand
        # repeats along it: the per-leg constants, laid out over the block once per call
        columns = [[np.repeat(c, block, axis=1) for c in v] for v in columns]
    with np.errstate(invalid="ignore", divide="ignore"):
        for i in range(0, n, _IK_BLOCK):
            blk = slice(i, i + _IK_BLOCK)
            q = flat[blk].T
            m = q.shape[1]
            if m < block:  # the last block of a long batch
                columns = [[c[:, :m] for c in v] for v in columns]
            (p0, p1, p2), bc, (a0, a1, a2) = columns
            w = work[:, :m]
            R = w[9 * N_LEGS:]
            R[...] = _rpy_terms(q[3], q[4], q[5], _ArrayOps)
            # d_k = t + R p_k − b_k, component i over (legs, samples)
            d = []
            for c in range(3):
                rp = R[3 * c, None] * p0
                rp += R[3 * c + 1, None] * p1
                rp += R[3 * c + 2, None] * p2
                dc = q[c, None] + rp
                dc -= bc[c]
                d.append(dc)
            L = d[0] * d[0]
            L += d[1] * d[1]
            L += d[2] * d[2]
            np.sqrt(L, out=L)
            axes = w[:9 * N_LEGS].reshape(N_LEGS, 3, 3, m)  # (leg, row, column, sample)
            x = [np.divide(d[c], L, out=axes[:, c, 0]) for c in range(3)]
            # The leg's y axis is the U joint's second axis: a_k × x normalised.
            y = [axes[:, c, 1] for c in range(3)]
            for c, (u, xv, v, xu) in enumerate(((a1, x[2], a2, x[1]), (a2, x[0], a0, x[2]),
                                                (a0, x[1], a1, x[0]))):
                np.multiply(u, xv, out=y[c])
                y[c] -= v * xu
            ny = y[0] * y[0]
            ny += y[1] * y[1]
            ny += y[2] * y[2]
            np.sqrt(ny, out=ny)
            for c in range(3):
                y[c] /= ny
            for c, (xu, yv, xv, yu) in enumerate(((x[1], y[2], x[2], y[1]), (x[2], y[0], x[0], y[2]),
                                                  (x[0], y[1], x[1], y[0]))):
                z = np.multiply(xu, yv, out=axes[:, c, 2])
                z -= xv * yu
            rot[blk].reshape(m, 9 * (N_LEGS + 1))[...] = w.T
            lengths[blk] = L.T
            wj = work_j[:, :m].reshape(N_LEGS, 3, m)
            for c in range(3):
                np.add(d[c], bc[c], out=wj[:, c])
            joints[blk].reshape(m, 3 * N_LEGS)[...] = work_j[:, :m].T
            ok = (L > 0) & (ny > 1e-9)
            reach[blk] = ok[0] & ok[1] & ok[2] & ok[3] & ok[4] & ok[5]
    return lengths, rot, joints, reach


def body_motion_arrays(geom, pose, pd, pdd, rot, joints):
    """`Stewart6UPS.body_motion`'s angular velocities and accelerations (n, 7, 3) from poses
    and their derivatives (n, 6) and `inverse`'s rotations and platform joints of the poses:
    the equations of `body_motion_reference` in component arithmetic (a block of a few samples
    costs a few hundred small array operations instead of fourteen `np.cross` calls with
    their axis handling; tested equal to the reference)."""
    # The platform: ω = roll' u_x + pitch' u_y + yaw' e_z and its derivative, with the x and
    # y components (the same products for both) as one (2, m) step each.
    ux = rot[:, N_LEGS, :, 0].T  # (3, m)
    uy = np.empty((2, len(pose)))
    np.negative(np.sin(pose[:, 5]), out=uy[0])
    np.cos(pose[:, 5], out=uy[1])
    r0, r1, r2 = pd[:, 3], pd[:, 4], pd[:, 5]
    c0, c1, c2 = pdd[:, 3], pdd[:, 4], pdd[:, 5]
    w = np.empty((3, len(pose)))
    np.multiply(r0, ux[:2], out=w[:2])
    w[:2] += r1 * uy
    np.multiply(r0, ux[2], out=w[2])
    w[2] += r2
    v = np.empty((3, len(pose)))  # the rate about u_y and e_z, which turns u_x
    np.multiply(r1, uy, out=v[:2])
    v[2] = r2
    uxd = _cross5(_rows5(v), _rows5(ux))
    uyd = np.empty((2, len(pose)))  # (e_z yaw') × u_y
    np.negative(r2 * uy[1], out=uyd[0])
    np.multiply(r2, uy[0], out=uyd[1])
    acc = np.empty((3, len(pose)))
    np.multiply(c0, ux[:2], out=acc[:2])
    acc[:2] += c1 * uy
    acc[:2] += r0 * uxd[:2]
    acc[:2] += r1 * uyd
    np.multiply(c0, ux[2], out=acc[2])
    acc[2] += c2
    acc[2] += r0 * uxd[2]
    # The legs' vectors as (5, samples, legs) stacks, components x y z x y, so that one
    # numpy call does all three components and a × b is a[1:4] b[2:5] − a[2:5] b[1:4]
    # (`_cross5`); elementwise steps keep rows 3-4 equal to rows 0-1 by themselves.
    wp = _rows5(w)[:, :, None]
    ap = _rows5(acc)[:, :, None]
    J = joints.transpose(2, 0, 1)
    rp, d = _rows5(J - pose.T[:3, :, None]), _rows5(J - geom._base_rows)
    wr = _rows5(_cross5(wp, rp))
    dd = pd.T.take(_ROWS5, axis=0)[:, :, None] + wr
    ddd = pdd.T.take(_ROWS5, axis=0)[:, :, None] + _rows5(_cross5(ap, rp))
    ddd += _rows5(_cross5(wp, wr))
    rho2 = _dot3(d, d)
    rho = np.sqrt(rho2)
    dh = d / rho
    ddx = _cross5(d, dd)
    w_perp = ddx / rho2
    d_dd = _dot3(d, dd)
    rho4 = rho2 * rho2
    w_perp_dot = _cross5(d, ddd) / rho2
    w_perp_dot -= 2 * ddx * d_dd / rho4
    y = _rows5(rot[:, :N_LEGS, :, 1].transpose(2, 0, 1))
    a = geom._axis_rows
    nv = _cross5(a, y)
    dn = _dot3(dh, nv)
    sigma = -_dot3(w_perp, nv) / dn
    w_leg = _rows5(w_perp + sigma * dh[:3])
    dh_dot = _cross5(w_leg, dh)
    n_dot = _cross5(a, _rows5(_cross5(w_leg, y)))
    sigma_dot = (-_dot3(w_leg, n_dot) - _dot3(w_perp_dot, nv) - sigma * _dot3(dh_dot, nv)) / dn
    n = len(pose)
    omega, alpha = np.empty((n, N_LEGS + 1, 3)), np.empty((n, N_LEGS + 1, 3))
    omega[:, :N_LEGS].transpose(2, 0, 1)[...] = w_leg[:3]
    a_leg = w_perp_dot + sigma * dh_dot
    a_leg += sigma_dot * dh[:3]
    alpha[:, :N_LEGS].transpose(2, 0, 1)[...] = a_leg
    omega[:, N_LEGS].T[...] = wp[:3, :, 0]
    alpha[:, N_LEGS].T[...] = ap[:3, :, 0]
    return omega, alpha


def small_legs(geom, flat):
    """The legs' vectors of a few poses (m, 6), m ≤ `_SMALL_BLOCK`: R (3, 3, m) row-major,
    R p_k, d_k = t + R p_k − b_k and the unit leg directions d_k / |d_k| as (5, m, legs)
    stacks (components x y z x y), and |d_k| (m, legs); the terms of `Stewart6UPS._legs_block`
    in the same products.

    The emulator asks `jacobian`, `inverse` (through `body_motion`) and `body_angles` about the
    same few poses in turn, so the last result is kept on the geometry (a memo of a pure
    function, keyed by the poses' bytes; its arrays are never handed out or written to)."""
    key = flat.tobytes()
    memo = geom._legs_memo
    if memo is not None and memo[0] == key:
        return memo[1]
    R, rp, d = legs5(geom, flat)
    with np.errstate(invalid="ignore", divide="ignore"):
        L = np.sqrt(_dot3(d, d))
        x = d / L
    value = (R, rp, d, L, x)
    object.__setattr__(geom, "_legs_memo", (key, value))
    return value


def legs5(geom, flat):
    """R (3, 3, m), R p_k and d_k (5, m, legs) of a few poses (m, 6): `small_legs` without the
    lengths, directions and memo (for `lengths` of probe poses, which must not evict it)."""
    q = flat.T
    R = np.array(_rpy_terms(q[3], q[4], q[5], _ArrayOps)).reshape(3, 3, -1)
    p0, p1, p2 = geom._platform_columns
    R5 = R.take(_ROWS5, axis=0)
    rp = R5[:, 0, :, None] * p0
    rp += R5[:, 1, :, None] * p1
    rp += R5[:, 2, :, None] * p2
    d = q.take(_ROWS5, axis=0)[:, :, None] + rp
    d -= geom._base_rows5
    return R, rp, d


def _inverse_small(geom, flat):
    """`inverse_arrays` for a few poses from `small_legs` (the same products; a handful of
    calls on (3, m, legs) stacks instead of one per component)."""
    R, _, d, L, x = small_legs(geom, flat)
    m = flat.shape[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        # The leg's y axis is the U joint's second axis: a_k × x normalised.
        y = _cross5(geom._axis_rows, x)
        ny = np.sqrt(_dot3(y, y))
        y /= ny
        z = _cross5(x, _rows5(y))
    rot = np.empty((m, N_LEGS + 1, 3, 3))
    axes = rot[:, :N_LEGS].transpose(3, 2, 0, 1)  # (column, row, sample, leg)
    axes[0] = x[:3]
    axes[1] = y
    axes[2] = z
    rot[:, N_LEGS].reshape(m, 9)[...] = R.reshape(9, m).T
    joints = np.empty((m, N_LEGS, 3))
    np.add(d[:3], geom._base_rows, out=joints.transpose(2, 0, 1))
    reach = np.all((L > 0) & (ny > 1e-9), axis=1)
    return L.copy(), rot, joints, reach


def body_motion_reference(geom, pose, pose_dot, pose_ddot) -> BodyMotion:
    """`Stewart6UPS.body_motion_reference`: rotations, angular velocities and accelerations
    (base frame) of the six legs and the platform from the pose and its first two time
    derivatives (the readable form; `body_motion_arrays` is its component form).

    Platform: ω = roll' u_x + pitch' u_y + yaw' e_z with u_x = R e_x, u_y = Rz(yaw) e_y.
    Leg: its direction turns at ω⊥ = (d × d')/|d|²; the U joint adds the spin σ d̂ that
    keeps ω in the span of a_k and the leg's y axis y_k, i.e. ω·n = 0 with n = a_k × y_k:
    σ = −(ω⊥·n)/(d̂·n). Differentiating, α = ω⊥' + σ d̂' + σ' d̂ with α·n = −ω·n' and
    n' = a_k × (ω × y_k) (y_k is fixed on the leg)."""
    pose, pd, pdd = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (pose, pose_dot, pose_ddot)))
    inv = geom.inverse(pose)
    R = inv.rotations[..., N_LEGS, :, :]
    ux = R[..., :, 0]
    cy, sy = np.cos(pose[..., 5]), np.sin(pose[..., 5])
    uy = np.stack([-sy, cy, np.zeros_like(cy)], axis=-1)
    ez = np.broadcast_to(np.array([0.0, 0.0, 1.0]), ux.shape)
    rates = pd[..., 3:, None]
    w_p = rates[..., 0, :] * ux + rates[..., 1, :] * uy + rates[..., 2, :] * ez
    ux_dot = np.cross(rates[..., 1, :] * uy + rates[..., 2, :] * ez, ux)
    uy_dot = np.cross(rates[..., 2, :] * ez, uy)
    acc = pdd[..., 3:, None]
    a_p = (acc[..., 0, :] * ux + acc[..., 1, :] * uy + acc[..., 2, :] * ez
           + rates[..., 0, :] * ux_dot + rates[..., 1, :] * uy_dot)
    rp = inv.platform_joints_mm - pose[..., None, :3]
    d = inv.platform_joints_mm - geom.base_joints_mm
    wp, ap = w_p[..., None, :], a_p[..., None, :]
    dd = pd[..., None, :3] + np.cross(wp, rp)
    ddd = pdd[..., None, :3] + np.cross(ap, rp) + np.cross(wp, np.cross(wp, rp))
    rho2 = np.sum(d * d, axis=-1, keepdims=True)
    dh = d / np.sqrt(rho2)
    w_perp = np.cross(d, dd) / rho2
    w_perp_dot = np.cross(d, ddd) / rho2 - 2 * np.cross(d, dd) * np.sum(d * dd, axis=-1, keepdims=True) / rho2**2
    y = inv.rotations[..., :N_LEGS, :, 1]
    nvec = np.cross(geom.u_axes, y)
    dn = np.sum(dh * nvec, axis=-1, keepdims=True)
    sigma = -np.sum(w_perp * nvec, axis=-1, keepdims=True) / dn
    w_leg = w_perp + sigma * dh
    dh_dot = np.cross(w_leg, dh)
    n_dot = np.cross(geom.u_axes, np.cross(w_leg, y))
    sigma_dot = (-np.sum(w_leg * n_dot, axis=-1, keepdims=True) - np.sum(w_perp_dot * nvec, axis=-1, keepdims=True)
                 - sigma * np.sum(dh_dot * nvec, axis=-1, keepdims=True)) / dn
    a_leg = w_perp_dot + sigma * dh_dot + sigma_dot * dh
    return BodyMotion(inv.rotations, np.concatenate([w_leg, wp], axis=-2), np.concatenate([a_leg, ap], axis=-2))
