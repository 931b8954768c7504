"""The 6-UPS homotopy's system and path tracker: the leg quadrics in Study's kinematic image
along a parameter segment (`_Segment`, `_system`), the predictor-corrector with its end game
(`_track`, `_newton_at_end`) and the polish at t = 1 (`_polish`). stewart_6ups_modes.py states
the formulation and the failure modes and turns endpoints into poses.

Two forms: the numpy reference here steps all paths together; the fast form (`_track_fast`,
`_polish_fast`) runs the same iteration in C, each path on its own step (stewart_6ups_modes_fast,
firmware_proto/homotopy), tested equal to it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from hil.core.kinematics import stewart_6ups_modes_fast as _fast

MAX_STEP = 0.2  # largest step in t (the path parameter, 0 → 1)
MIN_STEP = 1e-12
_END_ZONE = 1e-4  # a path stalled this close to t = 1 is finished by Newton at t = 1
_TRACK_TOL = 1e-4  # the predictor's largest relative error (the correction) on an accepted step


# --- quaternion matrices and the system's coefficients ---------------------------------------


# The twelve non-zero entries (row-major index into the 4 x 4) of N(a) and M(b), which
# component of a or b each one is, and its sign: one indexed assignment per matrix.
_ENTRIES = np.array([1, 2, 3, 4, 6, 7, 8, 9, 11, 12, 13, 14])
_COMPONENT = np.array([0, 1, 2, 0, 2, 1, 1, 2, 0, 2, 1, 0])
_SIGN_LEFT = np.array([-1, -1, -1, 1, -1, 1, 1, 1, -1, 1, -1, 1])
_SIGN_RIGHT = np.array([-1, -1, -1, 1, 1, -1, 1, -1, 1, 1, 1, -1])


def _quaternion_matrix(a, sign):
    a = np.asarray(a)
    out = np.zeros(a.shape[:-1] + (16,), dtype=a.dtype)
    out[..., _ENTRIES] = a[..., _COMPONENT] * sign
    return out.reshape(a.shape[:-1] + (4, 4))


def _left(a):
    """N(a): a v = N(a) v for pure quaternions a (..., 3) (complex or real), (..., 4, 4):
    rows (0, −a1, −a2, −a3), (a1, 0, −a3, a2), (a2, a3, 0, −a1), (a3, −a2, a1, 0)."""
    return _quaternion_matrix(a, _SIGN_LEFT)


def _right(b):
    """M(b): v b = M(b) v for pure quaternions b (..., 3), (..., 4, 4): rows (0, −b1, −b2, −b3),
    (b1, 0, b3, −b2), (b2, −b3, 0, b1), (b3, b2, −b1, 0)."""
    return _quaternion_matrix(b, _SIGN_RIGHT)


def _coefficients(base, plat, lsq):
    """(A, S, c): A_k (6, 4, 4), the symmetric part S_k = N(b)ᵀM(p) + M(p)ᵀN(b) and
    c_k = p·p + b·b − L², so B_k = c_k I − S_k."""
    M, N = _right(plat), _left(base)
    NtM = np.swapaxes(N, -1, -2) @ M
    return M - N, NtM + np.swapaxes(NtM, -1, -2), np.sum(plat * plat, -1) + np.sum(base * base, -1) - lsq


@dataclass(frozen=True)
class _Segment:
    """Coefficients along the parameter segment P(t) = (1 − t) P0 + t P1: A(t) = A0 + t dA,
    B(t) = B0 + t B1 + t² B2 (B is quadratic in the joints), stacked for one matrix product
    per evaluation: `on_e` (120, 4) = rows of A0, dA, B0, B1, B2; `on_g` (48, 4) = rows of
    A0ᵀ, dAᵀ."""

    on_e: np.ndarray
    on_g: np.ndarray
    chart: np.ndarray

    @functools.cached_property
    def packed(self) -> np.ndarray:
        """The C tracker's copy of the coefficients (ht_segment)."""
        return _fast.pack_segment(self.on_e, self.on_g, self.chart)

    @classmethod
    def from_matrices(cls, A0, dA, B0, B1, B2, chart):
        on_e = np.concatenate([m.reshape(24, 4) for m in (A0, dA, B0, B1, B2)]).astype(complex)
        on_g = np.concatenate([np.swapaxes(m, -1, -2).reshape(24, 4) for m in (A0, dA)]).astype(complex)
        return cls(on_e, on_g, np.asarray(chart, dtype=complex))

    @classmethod
    def between(cls, p0, p1, chart):
        (b0, q0, l0), (b1, q1, l1) = p0, p1
        db, dq = b1 - b0, q1 - q0
        A0, S0, c0 = _coefficients(b0, q0, l0)
        N0, M0, dN, dM = _left(b0), _right(q0), _left(db), _right(dq)
        cross = np.swapaxes(dN, -1, -2) @ M0 + np.swapaxes(N0, -1, -2) @ dM
        S1 = cross + np.swapaxes(cross, -1, -2)
        quad = np.swapaxes(dN, -1, -2) @ dM
        S2 = quad + np.swapaxes(quad, -1, -2)
        c1 = 2 * np.sum(q0 * dq, -1) + 2 * np.sum(b0 * db, -1) - (l1 - l0)
        c2 = np.sum(dq * dq, -1) + np.sum(db * db, -1)
        eye = np.eye(4)
        return cls.from_matrices(A0, dM - dN, c0[:, None, None] * eye - S0, c1[:, None, None] * eye - S1,
                                 c2[:, None, None] * eye - S2, chart)


def _system(seg: _Segment, x, t, jacobian=True):
    """F (n, 8), and with `jacobian` J = dF/dx (n, 8, 8) and dF/dt (n, 8), at points x (n, 8)
    and parameters t (n,). Works on (leg, component, path) arrays: two matrix products give
    every A e, B e and Aᵀ g term."""
    e, g = x[:, :4].T, x[:, 4:].T  # (4, n)
    pe = (seg.on_e @ e).reshape(5, 6, 4, -1)
    pg = (seg.on_g @ g).reshape(2, 6, 4, -1)
    Ae = pe[0] + t * pe[1]
    Be = pe[2] + t * (pe[3] + t * pe[4])
    n = x.shape[0]
    F = np.empty((n, 8), dtype=complex)
    F[:, :6] = (4 * np.sum(g * g, 0) + np.einsum("in,kin->kn", 4 * g, Ae) + np.einsum("in,kin->kn", e, Be)).T
    F[:, 6] = np.sum(e * g, 0)
    F[:, 7] = x @ seg.chart - 1
    if not jacobian:
        return F
    J = np.empty((n, 8, 8), dtype=complex)
    J[:, :6, :4] = (4 * (pg[0] + t * pg[1]) + 2 * Be).transpose(2, 0, 1)
    J[:, :6, 4:] = (8 * g[None] + 4 * Ae).transpose(2, 0, 1)
    J[:, 6, :4], J[:, 6, 4:] = x[:, 4:], x[:, :4]
    J[:, 7] = seg.chart
    Ft = np.zeros((n, 8), dtype=complex)
    Ft[:, :6] = (np.einsum("in,kin->kn", 4 * g, pe[1]) + np.einsum("in,kin->kn", e, pe[3] + 2 * t * pe[4])).T
    return F, J, Ft


# --- the path tracker --------------------------------------------------------------------------


@dataclass
class _Tracked:
    x: np.ndarray  # (n, 8) endpoints at t = 1 (or the last point reached)
    done: np.ndarray  # (n,) reached t = 1
    steps: np.ndarray  # (n,) accepted steps
    t: np.ndarray  # (n,) the last t reached


def _track(seg: _Segment, x0, max_step=MAX_STEP, tol=_TRACK_TOL, max_iterations=1500, detour=0.0) -> _Tracked:
    """Tracks paths x(t) from t = 0 to 1 with H(x(t), t) = 0, all paths together. The route
    is t(s) = s + i·detour·s(1 − s), s from 0 to 1 (below, "t" is s): the straight segment,
    or an arc through complex parameters that passes a near-singular point the segment
    grazes on the other side (the polynomials hold for complex t).

    Each step: a cubic Hermite predictor through the last two points and their tangents
    dx/dt = −J⁻¹ ∂F/∂t (Euler on the first step), then one Newton correction at the predicted
    point; the same factorisation gives the tangent there (one batched solve with two
    right-hand sides per step). The correction's size is the predictor's error: a step is
    accepted when it is below `tol` of |x| (relative), which keeps a path far closer to itself
    than to any other, and the next step is scaled by (tol / error)^(1/4) (the predictor's
    order), between ½ and 2×, up to `max_step`; a rejected step shrinks the same way, at least
    to a quarter. A path leaves the active set at t = 1 or when its step falls below
    `MIN_STEP` (a failure the caller re-tracks)."""
    x = np.array(x0, dtype=complex)
    n = len(x)
    t = np.zeros(n)
    h = np.full(n, max_step / 2)
    steps = np.zeros(n, dtype=int)
    done = np.zeros(n, dtype=bool)
    def route(s):
        return s + 1j * detour * s * (1 - s), 1 + 1j * detour * (1 - 2 * s)

    with np.errstate(all="ignore"):
        tc, dtds = route(t)
        _, J, Ft = _system(seg, x, tc)
        v = _solve(J, -Ft * dtds[:, None])
        xo, vo, to = x.copy(), v.copy(), t.copy()  # the previous point (none yet: Euler)
        active = np.isfinite(v).all(1)
        for _ in range(max_iterations):
            idx = np.flatnonzero(active)
            if len(idx) == 0:
                break
            xa, va, ta = x[idx], v[idx], t[idx]
            ha = np.minimum(h[idx], 1.0 - ta)
            t1 = ta + ha
            dt = ta - to[idx]
            first = dt <= 0
            u = np.where(first, 1.0, 1.0 + ha / np.where(first, 1.0, dt))
            h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2
            herm = (h00[:, None] * xo[idx] + (h10 * dt)[:, None] * vo[idx] + h01[:, None] * xa
                    + (h11 * dt)[:, None] * va)
            xp = np.where(first[:, None], xa + ha[:, None] * va, herm)
            tc, dtds = route(t1)
            F, J, Ft = _system(seg, xp, tc)
            sol = _solve(J, -np.stack([F, Ft * dtds[:, None]], -1))
            d, vn = sol[..., 0], sol[..., 1]
            err = np.linalg.norm(d, axis=1) / np.maximum(np.linalg.norm(xa, axis=1), 1.0)
            good = np.isfinite(err) & (err <= tol) & np.isfinite(vn).all(1)
            ratio = np.clip(0.8 * (tol / np.maximum(err, 1e-300)) ** 0.25, 0.25, 2.0)
            ratio = np.where(np.isfinite(ratio), ratio, 0.25)
            acc, rej = idx[good], idx[~good]
            xo[acc], vo[acc], to[acc] = xa[good], va[good], ta[good]
            x[acc], v[acc], t[acc] = xp[good] + d[good], vn[good], t1[good]
            steps[acc] += 1
            h[acc] = np.minimum(ha[good] * np.maximum(ratio[good], 1.0), max_step)
            h[rej] = ha[~good] * np.minimum(ratio[~good], 0.5)
            finished = acc[t[acc] >= 1.0]
            done[finished] = True
            active[finished] = False
            stalled = rej[h[rej] < MIN_STEP]
            active[stalled] = False
            # End game: a path that stalls within _END_ZONE of t = 1 (two modes of the target
            # close together slow it down) is finished by Newton at t = 1; it counts as done
            # only if Newton converges there (the caller's duplicate check then tells whether
            # it joined another path).
            near = stalled[t[stalled] >= 1.0 - _END_ZONE]
            if len(near):
                xn, conv = _newton_at_end(seg, x[near])
                x[near] = np.where(conv[:, None], xn, x[near])
                done[near[conv]] = True
    return _Tracked(x, done, steps, t)


def _track_fast(seg: _Segment, x0, max_step=MAX_STEP, tol=_TRACK_TOL, max_iterations=1500, detour=0.0) -> _Tracked:
    """`_track`'s fast form (stewart_6ups_modes_fast: the same tracker in C, each path on its own
    step, a few side by side in vector lanes)."""
    return _Tracked(*_fast.track(seg.packed, x0, max_step=max_step, tol=tol, max_iterations=max_iterations,
                                 detour=detour))


def _newton_at_end(seg, x, iterations=6):
    """Newton at t = 1 from x (m, 8): the points and whether the last update was below
    1e-10 of |x|."""
    t = np.ones(len(x))
    nd = np.full(len(x), np.inf)
    with np.errstate(all="ignore"):
        for _ in range(iterations):
            F, J, _ = _system(seg, x, t)
            d = _solve(J, -F)
            fin = np.isfinite(d).all(1)
            x = np.where(fin[:, None], x + d, x)
            nd = np.where(fin, np.linalg.norm(d, axis=1), np.inf)
    return x, nd <= 1e-10 * np.maximum(np.linalg.norm(x, axis=1), 1.0)


def _solve(J, b):
    """Batched solve of J (n, 8, 8) against b (n, 8) or (n, 8, k); a singular matrix gives NaN
    for its row instead of an exception."""
    vec = b.ndim == 2
    rhs = b[..., None] if vec else b
    try:
        out = np.linalg.solve(J, rhs)
    except np.linalg.LinAlgError:
        out = np.full(rhs.shape, np.nan, dtype=complex)
        for i in range(len(b)):
            try:
                out[i] = np.linalg.solve(J[i], rhs[i])
            except np.linalg.LinAlgError:
                pass
    return out[..., 0] if vec else out


def _polish(seg, x, iterations=2):
    """Newton at t = 1 with the exact Jacobian; returns the points and the condition number
    of the last Jacobian (inf where it is not finite)."""
    t = np.ones(len(x))
    cond = np.full(len(x), np.inf)
    with np.errstate(all="ignore"):
        for _ in range(iterations):
            F, J, _ = _system(seg, x, t)
            d = _solve(J, -F)
            x = np.where(np.isfinite(d).all(1)[:, None], x + d, x)
        fin = np.isfinite(J).all(axis=(1, 2))
        cond[fin] = np.linalg.cond(J[fin])
    return x, cond


def _polish_fast(seg, x, iterations=2):
    """`_polish`'s fast form: the Newton steps in C, the condition numbers here."""
    x, J = _fast.newton(seg.packed, x, iterations)
    cond = np.full(len(x), np.inf)
    fin = np.isfinite(J).all(axis=(1, 2))
    with np.errstate(all="ignore"):
        cond[fin] = np.linalg.cond(J[fin])
    return x, cond

