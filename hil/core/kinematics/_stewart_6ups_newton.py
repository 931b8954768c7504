"""6-UPS Newton-Raphson direct kinematics: the length-scaled Newton system and its 6×6
elimination, written once for floats and arrays (each with a plain-float twin, bit-equal, for
the streaming form), and the batch iteration over a block of samples. Private to the 6ups kind
(hil/core/kinematics/stewart_6ups.py)."""

from __future__ import annotations

import math

import numpy as np

from hil.core.kinematics._stewart_6ups_terms import N_LEGS, _PIVOT_LIMIT, _ArrayOps, _FloatOps, _rpy_terms
from hil.core.kinematics.interface import DK_INVALID_INPUT, DK_NOT_CONVERGED, DK_SINGULAR, wrap_angle


def _nr_system(geom_floats, q, rho, char_mm, ops):
    """Rows of the length-scaled Newton system (angular columns times 1/char_mm), the right
    side F_k = (|d_k|² − rho_k²)/2 and the largest length error (mm). The gradient of F_k is
    (d_k, ((R p_k) × d_k)·E), E = [u_x, u_y, e_z]."""
    base, plat, _ = geom_floats
    R = _rpy_terms(q[3], q[4], q[5], ops)
    ux = (R[0], R[3], R[6])
    uy0, uy1 = -ops.sin(q[5]), ops.cos(q[5])
    rows, fs, err = [], [], None
    for k in range(N_LEGS):
        px, py, pz = plat[k]
        r0 = R[0] * px + R[1] * py + R[2] * pz
        r1 = R[3] * px + R[4] * py + R[5] * pz
        r2 = R[6] * px + R[7] * py + R[8] * pz
        d0, d1, d2 = q[0] + r0 - base[k][0], q[1] + r1 - base[k][1], q[2] + r2 - base[k][2]
        m0, m1, m2 = r1 * d2 - r2 * d1, r2 * d0 - r0 * d2, r0 * d1 - r1 * d0
        s = 1.0 / char_mm
        rows.append((d0, d1, d2, (m0 * ux[0] + m1 * ux[1] + m2 * ux[2]) * s, (m0 * uy0 + m1 * uy1) * s, m2 * s))
        dd = d0 * d0 + d1 * d1 + d2 * d2
        fs.append(0.5 * (dd - rho[k] * rho[k]))
        e = abs(ops.sqrt(dd) - rho[k])
        err = e if err is None else ops.maximum(err, e)
    return rows, fs, err


def _solve6(rows, f, ops):
    """Gaussian elimination with partial pivoting of the 6×6 system rows·δ = f, floats or
    arrays (per-sample pivots via `ops.where`); returns (δ, smallest/largest |pivot|).
    Hand-written: on arrays of samples it costs less than batched np.linalg.solve."""
    a = [list(r) + [fi] for r, fi in zip(rows, f)]
    pmin = pmax = None
    for k in range(N_LEGS):
        for i in range(k + 1, N_LEGS):
            swap = abs(a[i][k]) > abs(a[k][k])
            for j in range(k, N_LEGS + 1):
                ak, ai = a[k][j], a[i][j]
                a[k][j], a[i][j] = ops.where(swap, ai, ak), ops.where(swap, ak, ai)
        piv = abs(a[k][k])
        pmin = piv if pmin is None else ops.minimum(pmin, piv)
        pmax = piv if pmax is None else ops.maximum(pmax, piv)
        inv = 1.0 / a[k][k]
        for i in range(k + 1, N_LEGS):
            m = a[i][k] * inv
            for j in range(k + 1, N_LEGS + 1):
                a[i][j] = a[i][j] - m * a[k][j]
    x = [None] * N_LEGS
    for k in range(N_LEGS - 1, -1, -1):
        s = a[k][N_LEGS]
        for j in range(k + 1, N_LEGS):
            s = s - a[k][j] * x[j]
        x[k] = s / a[k][k]
    return x, pmin / pmax


def _nr_system_float(geom_floats, q, rho, char_mm):
    """`_nr_system` for plain floats, bit-equal: the same expressions without the ops
    indirection (the plant's per-sample solve)."""
    base, plat, _ = geom_floats
    R0, R1, R2, R3, R4, R5, R6, R7, R8 = _rpy_terms(q[3], q[4], q[5], _FloatOps)
    uy0, uy1 = -math.sin(q[5]), math.cos(q[5])
    q0, q1, q2 = q[0], q[1], q[2]
    s = 1.0 / char_mm
    sqrt = math.sqrt
    rows, fs, err = [], [], None
    for (px, py, pz), (bx, by, bz), r in zip(plat, base, rho):
        r0 = R0 * px + R1 * py + R2 * pz
        r1 = R3 * px + R4 * py + R5 * pz
        r2 = R6 * px + R7 * py + R8 * pz
        d0, d1, d2 = q0 + r0 - bx, q1 + r1 - by, q2 + r2 - bz
        m0, m1, m2 = r1 * d2 - r2 * d1, r2 * d0 - r0 * d2, r0 * d1 - r1 * d0
        rows.append((d0, d1, d2, (m0 * R0 + m1 * R3 + m2 * R6) * s, (m0 * uy0 + m1 * uy1) * s, m2 * s))
        dd = d0 * d0 + d1 * d1 + d2 * d2
        fs.append(0.5 * (dd - r * r))
        e = abs(sqrt(dd) - r)
        err = e if err is None else (err if err > e else e)
    return rows, fs, err


def _solve6_float(rows, f):
    """`_solve6` for plain floats, bit-equal: the same pivots and arithmetic, with a row
    swap where `_solve6` swaps the columns ≥ k per element (no later step reads the others)."""
    a = [list(r) + [fi] for r, fi in zip(rows, f)]
    pmin = pmax = None
    for k in range(N_LEGS):
        piv = abs(a[k][k])  # |the current pivot|, carried along the swaps
        for i in range(k + 1, N_LEGS):
            v = abs(a[i][k])
            if v > piv:
                a[k], a[i] = a[i], a[k]
                piv = v
        ak = a[k]
        pmin = piv if pmin is None else (pmin if pmin < piv else piv)
        pmax = piv if pmax is None else (pmax if pmax > piv else piv)
        inv = 1.0 / ak[k]
        tail = ak[k + 1:]
        for i in range(k + 1, N_LEGS):
            ai = a[i]
            m = ai[k] * inv
            ai[k + 1:] = [v - m * w for v, w in zip(ai[k + 1:], tail)]
    x = [0.0] * N_LEGS
    for k in range(N_LEGS - 1, -1, -1):
        ak = a[k]
        s = ak[N_LEGS]
        for j in range(k + 1, N_LEGS):
            s = s - ak[j] * x[j]
        x[k] = s / ak[k]
    return x, pmin / pmax


def _nr_block(geom, L, g, iterations, tol_mm):
    m = len(L)
    invalid = ~(np.all(np.isfinite(L) & (L > 0), axis=1) & np.all(np.isfinite(g), axis=1))
    rho = [L[:, k] for k in range(N_LEGS)]
    q = [g[:, j].copy() for j in range(6)]
    done = np.zeros(m, dtype=bool)
    failed = invalid.copy()
    singular = np.zeros(m, dtype=bool)
    steps = np.zeros(m, dtype=np.int64)
    scale = [1.0, 1.0, 1.0] + [geom._char_mm] * 3
    for _ in range(iterations + 1):
        rows, fs, err = _nr_system(geom._floats, q, rho, geom._char_mm, _ArrayOps)
        done |= (err < tol_mm) & ~failed
        active = ~done & ~failed & (steps < iterations) & np.isfinite(err)
        if not active.any():
            break
        delta, rc = _solve6(rows, fs, _ArrayOps)
        bad = active & ~(rc > _PIVOT_LIMIT)
        singular |= bad
        failed |= bad
        active &= ~bad
        for j in range(6):
            q[j] = np.where(active, q[j] - delta[j] / scale[j], q[j])
        steps += active
    pose = np.column_stack(q[:3] + [wrap_angle(v) for v in q[3:]])
    status = np.where(done, 0, DK_NOT_CONVERGED)
    status = np.where(singular, DK_SINGULAR, status)
    diverged = ~np.all(np.isfinite(pose), axis=1) & ~invalid
    status = np.where(invalid, DK_INVALID_INPUT, status | np.where(diverged, DK_NOT_CONVERGED, 0))
    pose[invalid | singular | diverged] = np.nan
    err = np.where(invalid | diverged, np.nan, err)
    return pose, err, status, steps
