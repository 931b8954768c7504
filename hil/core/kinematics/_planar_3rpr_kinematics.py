"""The planar 3-RPR's kinematics as pure functions of its geometry (the kind's declaration
and interface methods are in hil.core.kinematics.planar_3rpr, which re-exports these names):
inverse kinematics and body motion, Newton-Raphson on the leg lengths in batch and
plain-float forms, and every real assembly mode from the sextic in tan(gamma/2).

`geom` is the kind's geometry (base and platform joints, `_floats`); a pose is
(x_mm, y_mm, gamma_rad), vectorised over leading axes."""

from __future__ import annotations

import math

import numpy as np

from hil.errors import HilError
from hil.core.kinematics.interface import (
    DK_INVALID_INPUT,
    DK_NOT_CONVERGED,
    DK_OK,
    DK_SINGULAR,
    ForwardSample,
    wrap_angle,
)

DEFAULT_TOL_MM = 1e-6
_SINGULAR_LIMIT = 1e-9  # |det J| / (product of row norms): the legs' constraint lines nearly concurrent


def _rot(gamma):
    c, s = np.cos(gamma), np.sin(gamma)
    return c, s


def _rz(angle):
    """Rz(angle) (..., 3, 3): a planar body's rotation in the base frame."""
    c, s = _rot(np.asarray(angle, dtype=float))
    out = np.zeros(c.shape + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 1] = -s
    out[..., 1, 0] = s
    out[..., 1, 1] = c
    out[..., 2, 2] = 1.0
    return out


def _along_z(rate):
    """Rates about the plane normal (...) as vectors (..., 3) in the base frame."""
    rate = np.asarray(rate, dtype=float)
    out = np.zeros(rate.shape + (3,))
    out[..., 2] = rate
    return out


def platform_joints(geom, pose) -> np.ndarray:
    """1p_J_k,2 = 1p_12 + 1R_2 · 2p_2J_k,2 for k = 1..3, shape (..., 3, 2), mm."""
    pose = np.asarray(pose, dtype=float)
    c, s = _rot(pose[..., 2])
    b = geom.platform_joints_mm
    jx = pose[..., 0, None] + c[..., None] * b[:, 0] - s[..., None] * b[:, 1]
    jy = pose[..., 1, None] + s[..., None] * b[:, 0] + c[..., None] * b[:, 1]
    return np.stack([jx, jy], axis=-1)


def inverse(geom, pose):
    """Inverse kinematics.

    Returns ``lengths_mm`` (..., 3) by eq. (20), the leg orientation angles
    ``phi_rad`` (..., 3) (direction J_k,1 -> J_k,2 from the base x axis) and the
    platform joint positions ``platform_joints_mm`` (..., 3, 2) in {1}.
    """
    joints = platform_joints(geom, pose)
    d = joints - geom.base_joints_mm
    lengths = np.hypot(d[..., 0], d[..., 1])
    phi = np.arctan2(d[..., 1], d[..., 0])
    return lengths, phi, joints


def body_motion(geom, pose, pose_dot, pose_ddot):
    """Angle, angular rate and angular acceleration of the four bodies.

    Returns three arrays (..., 4) in the order leg1, leg2, leg3, platform (rad,
    rad/s, rad/s²) from the pose and its first two time derivatives
    (mm, mm/s, mm/s²; rad, rad/s, rad/s²).
    """
    pose = np.asarray(pose, dtype=float)
    pd = np.asarray(pose_dot, dtype=float)
    pdd = np.asarray(pose_ddot, dtype=float)
    c, s = _rot(pose[..., 2])
    b = geom.platform_joints_mm
    # R·b_k and its derivative direction J·R·b_k (J = 90° rotation).
    rbx = c[..., None] * b[:, 0] - s[..., None] * b[:, 1]
    rby = s[..., None] * b[:, 0] + c[..., None] * b[:, 1]
    dx = pose[..., 0, None] + rbx - geom.base_joints_mm[:, 0]
    dy = pose[..., 1, None] + rby - geom.base_joints_mm[:, 1]
    w = pd[..., 2, None]
    al = pdd[..., 2, None]
    # d' = v + w J R b ; d'' = a + al J R b - w² R b
    ddx = pd[..., 0, None] - w * rby
    ddy = pd[..., 1, None] + w * rbx
    dddx = pdd[..., 0, None] - al * rby - w * w * rbx
    dddy = pdd[..., 1, None] + al * rbx - w * w * rby
    rho2 = dx * dx + dy * dy
    cross1 = dx * ddy - dy * ddx
    cross2 = dx * dddy - dy * dddx
    dot1 = dx * ddx + dy * ddy
    phi = np.arctan2(dy, dx)
    phi_dot = cross1 / rho2
    # d/dt (d x d' / |d|²) = (d x d'')/|d|² - 2 (d x d')(d·d')/|d|⁴
    phi_ddot = cross2 / rho2 - 2.0 * cross1 * dot1 / (rho2 * rho2)
    angle = np.concatenate([phi, pose[..., 2, None]], axis=-1)
    rate = np.concatenate([phi_dot, w], axis=-1)
    accel = np.concatenate([phi_ddot, al], axis=-1)
    return angle, rate, accel


def point_kinematics(geom, pose, pose_dot, pose_ddot, body, point_body_mm):
    """Position, velocity and acceleration in {1} of a point fixed on a body.

    ``body`` is ``"leg1".."leg3"``, ``"platform"`` or its index 0..3;
    ``point_body_mm`` is (..., 2) or (..., 3) in the body frame (a z offset is
    carried through: the motion is planar). Returns three arrays (..., 3) in mm,
    mm/s and mm/s²; the z components of velocity and acceleration are zero.
    """
    k = geom.body_index(body)
    pose = np.asarray(pose, dtype=float)
    point = np.asarray(point_body_mm, dtype=float)
    pz = point[..., 2] if point.shape[-1] == 3 else np.zeros(point.shape[:-1])
    angle, rate, accel = body_motion(geom, pose, pose_dot, pose_ddot)
    th, w, al = angle[..., k], rate[..., k], accel[..., k]
    if k == 3:
        ox, oy = pose[..., 0], pose[..., 1]
        pd = np.asarray(pose_dot, dtype=float)
        pdd = np.asarray(pose_ddot, dtype=float)
        ovx, ovy, oax, oay = pd[..., 0], pd[..., 1], pdd[..., 0], pdd[..., 1]
    else:
        ox, oy = geom.base_joints_mm[k]
        ovx = ovy = oax = oay = 0.0
    c, s = np.cos(th), np.sin(th)
    rx = c * point[..., 0] - s * point[..., 1]
    ry = s * point[..., 0] + c * point[..., 1]
    pos = np.stack(np.broadcast_arrays(ox + rx, oy + ry, pz), axis=-1)
    vel = np.stack(np.broadcast_arrays(ovx - w * ry, ovy + w * rx, 0.0 * rx), axis=-1)
    acc = np.stack(
        np.broadcast_arrays(oax - al * ry - w * w * rx, oay + al * rx - w * w * ry, 0.0 * rx), axis=-1
    )
    return pos, vel, acc


# --- direct kinematics: Newton-Raphson -------------------------------------------------

_BLOCK = 8192


def _nr_terms(ax, ay, bx, by, x, y, c, s, rho):
    """One leg's Newton-Raphson terms, written once for floats and arrays.

    F_k = (|d_k|² − rho_k²)/2 with d_k = p + R b_k − a_k; its gradient over
    (x, y, gamma) is (d_x, d_y, d · (J R b_k)), J the 90° rotation.
    Returns (F, dF/dx, dF/dy, dF/dgamma, length error in mm).
    """
    rbx = c * bx - s * by
    rby = s * bx + c * by
    dx = x + rbx - ax
    dy = y + rby - ay
    d2 = dx * dx + dy * dy
    return 0.5 * (d2 - rho * rho), dx, dy, dy * rbx - dx * rby, d2**0.5 - rho


def _solve3(j, f):
    """Cramer's rule for the 3×3 Newton step J·delta = f; floats or arrays.

    Hand-written because batched np.linalg.solve on 3×3 systems costs several times
    more than these closed-form products; returns (delta, normalised determinant).
    """
    (a, b, c), (d, e, g), (h, i, k) = j
    f0, f1, f2 = f
    c00 = e * k - g * i
    c01 = g * h - d * k
    c02 = d * i - e * h
    det = a * c00 + b * c01 + c * c02
    n0 = (a * a + b * b + c * c) ** 0.5
    n1 = (d * d + e * e + g * g) ** 0.5
    n2 = (h * h + i * i + k * k) ** 0.5
    norm_det = det / (n0 * n1 * n2)
    inv = 1.0 / det
    dx = (f0 * c00 + f1 * (c * i - b * k) + f2 * (b * g - c * e)) * inv
    dy = (f0 * c01 + f1 * (a * k - c * h) + f2 * (c * d - a * g)) * inv
    dg = (f0 * c02 + f1 * (b * h - a * i) + f2 * (a * e - b * d)) * inv
    return (dx, dy, dg), norm_det


def _nr_evaluate(geom_floats, x, y, g, rho, cos, sin):
    (a, b) = geom_floats
    c, s = cos(g), sin(g)
    rows, fs, errs = [], [], []
    for k in range(3):
        F, jx, jy, jg, err = _nr_terms(a[2 * k], a[2 * k + 1], b[2 * k], b[2 * k + 1], x, y, c, s, rho[k])
        rows.append((jx, jy, jg))
        fs.append(F)
        errs.append(err)
    return rows, fs, errs


def forward_nr(geom, lengths, guess, iterations: int = 3, tol_mm: float = DEFAULT_TOL_MM):
    """Newton-Raphson direct kinematics from leg lengths, started at ``guess``.

    ``lengths`` (..., 3) mm, ``guess`` (..., 3) pose (mm, mm, rad). Iterates until every
    leg length error is below ``tol_mm`` or ``iterations`` steps are taken.
    Returns ``pose`` (..., 3), ``converged`` (bool, ...) and ``iterations`` (int, ...)
    (steps taken). A singular Jacobian or NaN input stops that sample unconverged.
    """
    return _forward_nr(geom, lengths, guess, iterations, tol_mm)[:3]


def _forward_nr(geom, lengths, guess, iterations, tol_mm):
    """`forward_nr`, plus the largest leg length error (mm) at the returned pose: the loop's
    last evaluation is always at that pose, so the residual costs nothing extra."""
    lengths = np.asarray(lengths, dtype=float)
    guess = np.asarray(guess, dtype=float)
    shape = np.broadcast_shapes(lengths.shape[:-1], guess.shape[:-1])
    size = math.prod(shape)
    if size > 2 * _BLOCK:
        # Blocks of samples keep the temporaries in cache (about 2x faster on large batches).
        L = np.broadcast_to(lengths, shape + (3,)).reshape(-1, 3)
        G = np.broadcast_to(guess, shape + (3,)).reshape(-1, 3)
        parts = [_forward_nr(geom, L[i : i + _BLOCK], G[i : i + _BLOCK], iterations, tol_mm) for i in range(0, size, _BLOCK)]
        pose = np.concatenate([p[0] for p in parts]).reshape(shape + (3,))
        done = np.concatenate([p[1] for p in parts]).reshape(shape)
        steps = np.concatenate([p[2] for p in parts]).reshape(shape)
        err = np.concatenate([p[3] for p in parts]).reshape(shape)
        return pose, done, steps, err
    rho = [np.broadcast_to(lengths[..., k], shape) for k in range(3)]
    x = np.array(np.broadcast_to(guess[..., 0], shape), dtype=float)
    y = np.array(np.broadcast_to(guess[..., 1], shape), dtype=float)
    g = np.array(np.broadcast_to(guess[..., 2], shape), dtype=float)
    done = np.zeros(shape, dtype=bool)
    failed = np.zeros(shape, dtype=bool)
    steps = np.zeros(shape, dtype=np.int64)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for _ in range(int(iterations) + 1):
            rows, fs, errs = _nr_evaluate(geom._floats, x, y, g, rho, np.cos, np.sin)
            err = np.maximum(np.maximum(np.abs(errs[0]), np.abs(errs[1])), np.abs(errs[2]))
            done |= (err < tol_mm) & ~failed
            active = ~done & ~failed & (steps < iterations)
            if not active.any():
                break
            (dx, dy, dg), norm_det = _solve3(rows, fs)
            bad = active & ~(np.abs(norm_det) > _SINGULAR_LIMIT)
            failed |= bad
            active &= ~bad
            x = np.where(active, x - dx, x)
            y = np.where(active, y - dy, y)
            g = np.where(active, g - dg, g)
            steps += active
    pose = np.stack([x, y, wrap_angle(g)], axis=-1)
    return pose, done, steps, err


def forward_nr_float(geom, lengths, guess, iterations: int = 3,
                     tol_mm: float = DEFAULT_TOL_MM) -> ForwardSample:
    """``forward_nr`` for one sample in plain floats (streaming; no per-sample numpy).

    Same terms (``_nr_terms``, ``_solve3``) and the same stopping rule as the array form.
    Returns the interface's `ForwardSample`: ((x, y, gamma), the max leg length error (mm)
    at that pose, the DK_* status `Planar3RPR.forward_nr` gives, the steps taken).
    """
    x, y, g = float(guess[0]), float(guess[1]), float(guess[2])
    rho = (float(lengths[0]), float(lengths[1]), float(lengths[2]))
    steps = 0
    converged = False
    while True:
        rows, fs, errs = _nr_evaluate(geom._floats, x, y, g, rho, math.cos, math.sin)
        err = max(abs(errs[0]), abs(errs[1]), abs(errs[2]))
        if err < tol_mm:
            converged = True
            break
        if steps >= iterations or err != err:
            break
        try:
            (dx, dy, dg), norm_det = _solve3(rows, fs)
        except ZeroDivisionError:
            break
        if not abs(norm_det) > _SINGULAR_LIMIT:
            break
        x, y, g = x - dx, y - dy, g - dg
        steps += 1
    pose = (x, y, (g + math.pi) % (2.0 * math.pi) - math.pi)
    if converged:
        return ForwardSample(pose, err, DK_OK, steps)
    # the array form's status rule (Planar3RPR.forward_nr): stopped before the limit = singular
    if not all(v == v and abs(v) < math.inf for v in (*rho, float(guess[0]), float(guess[1]), float(guess[2]))):
        return ForwardSample(pose, err, DK_NOT_CONVERGED | DK_INVALID_INPUT, steps)
    return ForwardSample(pose, err, DK_NOT_CONVERGED | (DK_SINGULAR if steps < iterations else 0), steps)


def length_errors(geom, pose, lengths):
    """max_k | |d_k(pose)| − rho_k |, mm: the residual reported for direct kinematics."""
    return np.max(np.abs(inverse(geom, pose)[0] - np.asarray(lengths, dtype=float)), axis=-1)


# --- direct kinematics: all assembly modes ---------------------------------------------


def _lin_to_t(alpha, beta, delta):
    """alpha·cos + beta·sin + delta, with cos = (1−t²)/W, sin = 2t/W, W = 1+t²: numerator
    coefficients (ascending powers of t, last axis) of the degree-2 polynomial over W."""
    return np.stack(np.broadcast_arrays(alpha + delta, 2.0 * beta, delta - alpha), axis=-1)


def _pmul(p, q):
    """Product of polynomials stored ascending along the last axis (vectorised)."""
    n, m = p.shape[-1], q.shape[-1]
    out = np.zeros(np.broadcast_shapes(p.shape[:-1], q.shape[:-1]) + (n + m - 1,))
    for i in range(n):
        out[..., i : i + m] += p[..., i : i + 1] * q
    return out


def _divide_by_w(p):
    """Exact division by W = 1 + t² (ascending coefficients); returns (quotient, remainder norm)."""
    n = p.shape[-1] - 1
    q = np.zeros(p.shape[:-1] + (n - 1,))
    q[..., n - 2] = p[..., n]
    q[..., n - 3] = p[..., n - 1]
    for j in range(n - 4, -1, -1):
        q[..., j] = p[..., j + 2] - q[..., j + 2]
    rem = np.abs(p[..., 0] - q[..., 0]) + np.abs(p[..., 1] - q[..., 1])
    return q, rem


def sextic(geom, lengths, return_scale: bool = False):
    """Coefficients (..., 7), ascending in t = tan(gamma/2), of the classic degree-6
    polynomial of the planar 3-RPR direct kinematics, and the pieces to recover x, y.

    Subtracting leg 1's loop equation from legs 2 and 3 leaves two equations linear in
    (x, y) with coefficients linear in (cos gamma, sin gamma); Cramer's rule gives
    x = Nx/D, y = Ny/D, and substituting into leg 1's equation gives a polynomial of
    degree 10 in t that contains the factor (1 + t²)² exactly; dividing it out leaves
    the sextic (at most six real assembly modes).
    """
    rho = np.asarray(lengths, dtype=float)
    a, b = geom.base_joints_mm, geom.platform_joints_mm
    # e_k = R b_k − a_k: x part = c·bx − s·by − ax, y part = s·bx + c·by − ay.
    ex = [(b[k, 0], -b[k, 1], -a[k, 0]) for k in range(3)]
    ey = [(b[k, 1], b[k, 0], -a[k, 1]) for k in range(3)]
    # h_k = |b|² + |a|² − 2 a·R b − rho²; a·R b = c (a·b) + s (a_y b_x − a_x b_y)
    h = [
        (
            -2.0 * (a[k] @ b[k]),
            -2.0 * (a[k, 1] * b[k, 0] - a[k, 0] * b[k, 1]),
            b[k] @ b[k] + a[k] @ a[k] - rho[..., k] ** 2,
        )
        for k in range(3)
    ]

    def lin(coeffs):
        return _lin_to_t(*coeffs)

    def diff(u, v, scale=1.0):
        return tuple(scale * (ui - vi) for ui, vi in zip(u, v))

    M = [[lin(diff(ex[k], ex[0], 2.0)), lin(diff(ey[k], ey[0], 2.0))] for k in (1, 2)]
    r = [lin(diff(h[0], h[k])) for k in (1, 2)]
    D = _pmul(M[0][0], M[1][1]) - _pmul(M[0][1], M[1][0])
    Nx = _pmul(r[0], M[1][1]) - _pmul(M[0][1], r[1])
    Ny = _pmul(M[0][0], r[1]) - _pmul(r[0], M[1][0])
    Ex, Ey, H = lin(ex[0]), lin(ey[0]), lin(h[0])
    W = np.array([1.0, 0.0, 1.0])
    p10 = (
        _pmul(_pmul(Nx, Nx) + _pmul(Ny, Ny), W)
        + 2.0 * _pmul(_pmul(Nx, Ex) + _pmul(Ny, Ey), D)
        + _pmul(H, _pmul(D, D))
    )
    p8, rem1 = _divide_by_w(p10)
    p6, rem2 = _divide_by_w(p8)
    scale = np.max(np.abs(p10), axis=-1)
    if return_scale:
        return p6, scale
    return p6, (rem1 + rem2) / np.where(scale > 0, scale, 1.0)


def _polish(geom, lengths, poses, iterations=8):
    """Newton polish of candidate poses (..., 3) on the three loop equations."""
    with np.errstate(all="ignore"):
        return forward_nr(geom, lengths, poses, iterations=iterations, tol_mm=1e-12)[0]


def forward_all_batch(geom, lengths, *, residual_limit_mm: float = 1e-7):
    """All real assembly modes for each row of ``lengths`` (N, 3).

    Returns ``poses`` (N, 6, 3) (NaN-padded, mm/mm/rad, sorted by gamma),
    ``residual_mm`` (N, 6) (max leg length error, NaN where padded) and ``count`` (N,),
    which is −1 where the lengths admit infinitely many modes (degenerate sextic).
    Roots of the sextic are found as eigenvalues of its companion matrices, mapped to
    poses, Newton-polished on the original equations and kept if their residual is
    below ``residual_limit_mm``; duplicates (double roots at singularities) are merged.
    """
    lengths = np.atleast_2d(np.asarray(lengths, dtype=float))
    n = lengths.shape[0]
    poses = np.full((n, 6, 3), np.nan)
    residual = np.full((n, 6), np.nan)
    count = np.zeros(n, dtype=np.int64)
    finite = np.all(np.isfinite(lengths), axis=1) & np.all(lengths > 0, axis=1)
    if not finite.any():
        return poses, residual, count
    idx = np.flatnonzero(finite)
    L = lengths[idx]
    p6, p10_scale = sextic(geom, L, return_scale=True)
    scale = np.max(np.abs(p6), axis=1, keepdims=True)
    # An identically vanishing sextic: infinitely many assembly modes (e.g. congruent
    # base and platform with parallel legs). Reported as count −1, never as a pose.
    ok = scale[:, 0] > 1e-12 * p10_scale
    p6 = p6 / np.where(scale > 0, scale, 1.0)
    lead = p6[:, 6]
    # A vanishing leading coefficient means a root at t = ∞ (gamma = pi); keep the
    # companion matrix finite, the huge root it then yields polishes onto gamma = pi.
    tiny = 1e-13
    lead = np.where(np.abs(lead) < tiny, np.where(lead < 0, -tiny, tiny), lead)
    comp = np.zeros((len(idx), 6, 6))
    comp[:, 1:, :-1] = np.eye(5)
    comp[:, :, -1] = -p6[:, :6] / lead[:, None]
    roots = np.linalg.eigvals(comp)
    real = np.abs(roots.imag) <= 1e-4 * (1.0 + np.abs(roots.real))
    t = roots.real
    gam = 2.0 * np.arctan(t)
    c, s = np.cos(gam), np.sin(gam)
    # x, y from the two linear equations (legs 2, 3 minus leg 1) at each root.
    a, b = geom.base_joints_mm, geom.platform_joints_mm
    e = [(c * b[k, 0] - s * b[k, 1] - a[k, 0], s * b[k, 0] + c * b[k, 1] - a[k, 1]) for k in range(3)]
    hk = [b[k] @ b[k] + a[k] @ a[k] - 2 * (c * (a[k] @ b[k]) + s * (a[k, 1] * b[k, 0] - a[k, 0] * b[k, 1])) - L[:, k, None] ** 2 for k in range(3)]
    m00, m01 = 2 * (e[1][0] - e[0][0]), 2 * (e[1][1] - e[0][1])
    m10, m11 = 2 * (e[2][0] - e[0][0]), 2 * (e[2][1] - e[0][1])
    r0, r1 = hk[0] - hk[1], hk[0] - hk[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        det = m00 * m11 - m01 * m10
        x = (r0 * m11 - m01 * r1) / det
        y = (m00 * r1 - r0 * m10) / det
    # Where the linear pair is (nearly) singular at a root, Cramer's x, y are unreliable:
    # such roots are double roots split by rounding (to about sqrt(eps)) at special
    # geometry. So each root also gets two candidates from the pair's better row (a line)
    # intersected with leg 1's circle: 18 candidate slots, every one Newton-polished and
    # kept only if it closes all three loops. If both rows and right-hand sides vanish,
    # every point of leg 1's circle is a mode: degenerate, reported as count −1.
    n0 = np.abs(m00) + np.abs(m01)
    n1 = np.abs(m10) + np.abs(m11)
    geom_scale = np.abs(a).max() + np.abs(b).max() + 1.0
    rank0 = real & (np.maximum(n0, n1) <= 1e-6 * geom_scale)
    rhs_zero = np.maximum(np.abs(r0), np.abs(r1)) <= 1e-6 * geom_scale**2
    ok &= ~(rank0 & rhs_zero).any(axis=1)
    use0 = n0 >= n1
    lx, ly, lr = np.where(use0, m00, m10), np.where(use0, m01, m11), np.where(use0, r0, r1)
    cx, cy = -e[0][0], -e[0][1]  # leg 1's circle: |p + e_1| = rho_1
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ln = np.hypot(lx, ly)
        hdist = (lr - (lx * cx + ly * cy)) / ln
        half = np.sqrt(np.maximum(L[:, 0, None] ** 2 - hdist**2, 0.0))
        px, py = cx + lx / ln * hdist, cy + ly / ln * hdist
        ux, uy = -ly / ln, lx / ln
    cand = np.concatenate(
        [
            np.stack([x, y, gam], -1),
            np.stack([px + half * ux, py + half * uy, gam], -1),
            np.stack([px - half * ux, py - half * uy, gam], -1),
        ],
        axis=1,
    )
    real = np.concatenate([real, real, real], axis=1)
    # Polish only the candidates of real roots (typically a third of the slots).
    L_slots = np.broadcast_to(L[:, None, :], cand.shape)
    res = np.full(real.shape, np.inf)
    if real.any():
        polished = _polish(geom, L_slots[real], cand[real])
        cand[real] = polished
        with np.errstate(invalid="ignore"):
            res[real] = length_errors(geom, polished, L_slots[real])
    keep = real & np.isfinite(res) & (res < residual_limit_mm) & ok[:, None]
    gamma_key = np.where(keep, cand[..., 2], np.inf)
    order = np.argsort(gamma_key, axis=1)
    cand = np.take_along_axis(cand, order[..., None], axis=1)
    res = np.take_along_axis(res, order, axis=1)
    keep = np.take_along_axis(keep, order, axis=1)
    # Merge duplicates: a kept root equal (to 1e-5 mm and 1e-7 rad) to one of the
    # previous three in gamma order (the three candidates of one root sort together).
    # A valid neighbour is either kept or itself a duplicate of a kept one, so chains of
    # any length collapse onto their first member.
    weight = np.array([1.0, 1.0, 100.0])
    valid = keep.copy()
    for j in range(1, cand.shape[1]):
        prev_same = np.zeros(len(idx), dtype=bool)
        for i in range(max(0, j - 3), j):
            with np.errstate(invalid="ignore"):
                close = np.max(np.abs(cand[:, j] - cand[:, i]) * weight, axis=1) < 1e-5
            prev_same |= valid[:, i] & close
        keep[:, j] &= ~prev_same
    order = np.argsort(~keep, axis=1, kind="stable")[:, :6]
    cand = np.take_along_axis(cand, order[..., None], axis=1)
    res = np.take_along_axis(res, order, axis=1)
    keep = np.take_along_axis(keep, order, axis=1)
    cand[~keep] = np.nan
    res[~keep] = np.nan
    poses[idx] = cand
    residual[idx] = res
    count[idx] = np.where(ok, keep.sum(axis=1), -1)
    return poses, residual, count


class KinematicsError(HilError):
    """Direct kinematics without a usable answer (degenerate / singular input)."""


def forward_all(geom, lengths, **kwargs):
    """All real assembly modes for one set of lengths (3,): list of (pose, residual_mm).

    An empty list means no real assembly mode; a degenerate configuration with
    infinitely many modes raises KinematicsError.
    """
    poses, residual, count = forward_all_batch(geom, np.asarray(lengths, dtype=float)[None, :], **kwargs)
    if count[0] < 0:
        raise KinematicsError(
            f"lengths {list(map(float, lengths))} mm: infinitely many assembly modes (singular mechanism configuration)"
        )
    return [(poses[0, j], float(residual[0, j])) for j in range(int(count[0]))]
