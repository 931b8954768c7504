"""Linear least-squares pose from the platform angle and ≥ 2 leg angles, eqs. (7)–(22).

Planar reduction of the paper's 3-D form. With r_k = (cos phi_k, sin phi_k, 0) and
x = (x, y, z), r̃_k x = (r_ky z, −r_kx z, n_k · (x, y)) with n_k = (−sin phi_k, cos phi_k).
So eq. (13), A_k x − c_k = b_k with c_k = r̃_k (1p_1J_k,1 − 1R_2 2p_2J_k,2) (eqs. 11–12),
splits into one in-plane row per leg,

    n_k · p = n_k · q_k,   q_k = a_k − R(gamma) b_k,

and two rows that only involve z with zero right-hand side. Stacking legs (eqs. 15–16,
or all three for the fusion of eqs. 21–22), the normal equations (18) are block
diagonal: Aᵀ A = [[Σ n nᵀ, 0], [0, m]] with m legs, Aᵀ c = [Σ n (n·q), 0], so z = 0 and
eq. (19) reduces to the 2×2 system solved here in closed form — the same solution as
the Moore-Penrose inverse of the stacked 3·m × 3 matrix, without forming it.

Rank and conditioning: det(Σ n nᵀ) = Σ_{k<l} sin²(phi_k − phi_l) (Cauchy–Binet); the
system is rank-deficient when the used legs are parallel. Samples whose condition
number exceeds the limit get NaN and the status flag, never a pose.
"""

from __future__ import annotations

import math

import numpy as np

STATUS_LLS_RANK = 1  # rank-deficient or ill-conditioned leg set: no LLS pose


def leg_geometry(geom, legs):
    """(a_x, a_y, b_x, b_y) of each used leg, as plain floats, from a planar kind's public
    `base_joints_mm` / `platform_joints_mm` (or the flat (a, b) float tuples)."""
    if hasattr(geom, "base_joints_mm"):
        a = tuple(map(float, np.ravel(geom.base_joints_mm)))
        b = tuple(map(float, np.ravel(geom.platform_joints_mm)))
    else:
        a, b = geom
    return tuple((a[2 * k], a[2 * k + 1], b[2 * k], b[2 * k + 1]) for k in legs)


def lls_leg_row(leg_geom, cg, sg, phi, cos, sin):
    """One leg's in-plane row of eqs. (11)–(13): (n_x, n_y, n · q) with n = (−sin phi, cos phi)
    and q = a − R(gamma) b; ``cg``, ``sg`` = cos, sin of gamma. Floats or arrays."""
    ax, ay, bx, by = leg_geom
    nx, ny = -sin(phi), cos(phi)
    qx = ax - (cg * bx - sg * by)
    qy = ay - (sg * bx + cg * by)
    return nx, ny, nx * qx + ny * qy


def lls_sums(rows):
    """Normal-equation sums of eq. (18) over the stacked rows: Σ n nᵀ and Σ n (n·q)."""
    sxx = sxy = syy = cx = cy = 0.0
    for nx, ny, nq in rows:
        sxx = sxx + nx * nx
        sxy = sxy + nx * ny
        syy = syy + ny * ny
        cx = cx + nx * nq
        cy = cy + ny * nq
    return sxx, sxy, syy, cx, cy


def lls_terms(leg_geoms, gamma, phis, cos, sin):
    """Normal-equation sums for one leg set, written once for floats and arrays.

    ``leg_geoms``: ``leg_geometry`` of the used legs; ``phis``: their angles, same
    order; radians. Returns (s_xx, s_xy, s_yy, c_x, c_y) of Σ n nᵀ and Σ n (n·q).
    """
    cg, sg = cos(gamma), sin(gamma)
    return lls_sums([lls_leg_row(lg, cg, sg, phi, cos, sin) for lg, phi in zip(leg_geoms, phis)])


def lls_solve_terms(sxx, sxy, syy, cx, cy):
    """Eq. (19) for the 2×2 block and its condition number (floats or arrays)."""
    det = sxx * syy - sxy * sxy
    tr = sxx + syy
    # Eigenvalues of the symmetric 2×2: (tr ± sqrt(tr² − 4 det)) / 2; cond = λmax/λmin.
    disc = tr * tr - 4.0 * det
    disc = disc * (disc > 0.0)  # rounding can make it slightly negative
    root = disc**0.5
    lmin = 0.5 * (tr - root)
    lmax = 0.5 * (tr + root)
    x = (syy * cx - sxy * cy) / det
    y = (sxx * cy - sxy * cx) / det
    return x, y, lmax, lmin


_BLOCK = 8192  # samples per block: keeps the ~60 temporaries of a block in cache


def lls_batch(geom, gamma_rad, phi_rad, legs, cond_limit: float):
    """Batch LLS pose. ``gamma_rad`` (N,), ``phi_rad`` (N, 3), ``legs`` 0-based, ≥ 2.

    Returns x_mm (N,), y_mm (N,), cond (N,), status (N,) (STATUS_LLS_RANK where the
    condition number exceeds ``cond_limit`` or inputs are not finite; x, y NaN there).
    """
    legs = tuple(int(k) for k in legs)
    if len(legs) < 2 or len(set(legs)) != len(legs):
        raise ValueError(f"LLS needs at least two distinct legs, got {legs}")
    gamma = np.asarray(gamma_rad, dtype=float)
    phi = np.asarray(phi_rad, dtype=float)
    if gamma.ndim != 1:
        x, y, cond, status = lls_batch(geom, gamma.reshape(-1), phi.reshape(-1, phi.shape[-1]), legs, cond_limit)
        return x.reshape(gamma.shape), y.reshape(gamma.shape), cond.reshape(gamma.shape), status.reshape(gamma.shape)
    n = gamma.shape[0]
    leg_geoms = leg_geometry(geom, legs)
    x = np.empty(n)
    y = np.empty(n)
    cond = np.empty(n)
    for lo in range(0, n, _BLOCK):
        hi = min(lo + _BLOCK, n)
        phis = [phi[lo:hi, k] for k in legs]
        with np.errstate(divide="ignore", invalid="ignore"):
            bx, by, lmax, lmin = lls_solve_terms(*lls_terms(leg_geoms, gamma[lo:hi], phis, np.cos, np.sin))
            np.divide(lmax, lmin, out=cond[lo:hi])
        x[lo:hi] = bx
        y[lo:hi] = by
    with np.errstate(invalid="ignore"):
        bad = ~((cond > 0.0) & (cond <= cond_limit)) | ~np.isfinite(x) | ~np.isfinite(y)
    x[bad] = np.nan
    y[bad] = np.nan
    cond[~np.isfinite(cond)] = np.inf
    status = bad.astype(np.uint32) * np.uint32(STATUS_LLS_RANK)
    return x, y, cond, status


def lls_float(leg_geoms, gamma_rad: float, phis_rad, cond_limit: float):
    """Streaming LLS pose for one sample in plain floats: (x_mm, y_mm, cond, status).

    ``leg_geoms`` from ``leg_geometry``; ``phis_rad`` the used legs' angles in that order.
    """
    return lls_float_from_sums(lls_terms(leg_geoms, gamma_rad, phis_rad, math.cos, math.sin), cond_limit)


def lls_float_from_sums(sums, cond_limit: float):
    """Eq. (19) and the rank check for one sample's sums (``lls_sums``), plain floats."""
    try:
        x, y, lmax, lmin = lls_solve_terms(*sums)
        cond = lmax / lmin
    except ZeroDivisionError:
        return math.nan, math.nan, math.inf, STATUS_LLS_RANK
    if not 0.0 < cond <= cond_limit or not (abs(x) < math.inf and abs(y) < math.inf):
        return math.nan, math.nan, (cond if cond == cond else math.inf), STATUS_LLS_RANK
    return x, y, cond, 0
