"""6-UPS orientation-based direct kinematics (the legs' U-joint angles and the platform's roll
and pitch to the pose; `Stewart6UPS.forward_orientation` documents the method), written once
for floats and arrays. Private to the 6ups kind (hil/core/kinematics/stewart_6ups.py)."""

from __future__ import annotations

import math

import numpy as np

from hil.core.kinematics._stewart_6ups_terms import (
    N_LEGS,
    _RANK_LIMIT,
    _SECULAR_STEPS,
    _ArrayOps,
    _rpy_terms,
    _sym_mul,
)
from hil.core.kinematics.interface import DK_AMBIGUOUS, DK_INCONSISTENT, DK_INVALID_INPUT, DK_SINGULAR, wrap_angle


def _orientation_terms(geom_floats, cols, legs, yaw_guess, inconsistent_mm, ambiguity_mm, limits, ops):
    """Pose components, residual (mm) and status from the 14 angle columns (see
    `Stewart6UPS.forward_orientation`)."""
    base, plat, frames = geom_floats
    roll, pitch = cols[12], cols[13]
    bad = roll != roll
    bad = bad | (pitch != pitch)
    Q = _rpy_terms(roll, pitch, 0.0, ops)
    # Sums of the normal equations in (t, w): S = Σ P, K = Σ P [A B], Hw = Σ [A B]ᵀ P [A B],
    # yt = Σ P h, yw = Σ [A B]ᵀ P h, kk = Σ hᵀ P h; A = (qx, qy, 0), B = (−qy, qx, 0),
    # h = b − (0, 0, qz).
    S = [0.0] * 6  # 00 01 02 11 12 22
    K = [0.0] * 6  # (row 0..2) × (A, B)
    Hw, yt, yw, kk = [0.0] * 3, [0.0] * 3, [0.0] * 2, 0.0
    per_leg = []
    for k in legs:
        u1, u2 = cols[2 * k], cols[2 * k + 1]
        bad = bad | (u1 != u1) | (u2 != u2)
        c2 = ops.cos(u2)
        l0, l1, l2 = ops.cos(u1) * c2, ops.sin(u1) * c2, -ops.sin(u2)
        f = frames[k]
        r = [f[3 * i] * l0 + f[3 * i + 1] * l1 + f[3 * i + 2] * l2 for i in range(3)]
        P = (1 - r[0] * r[0], -r[0] * r[1], -r[0] * r[2], 1 - r[1] * r[1], -r[1] * r[2], 1 - r[2] * r[2])
        px, py, pz = plat[k]
        qv = [Q[3 * i] * px + Q[3 * i + 1] * py + Q[3 * i + 2] * pz for i in range(3)]
        h = (base[k][0], base[k][1], base[k][2] - qv[2])
        PA = _sym_mul(P, (qv[0], qv[1], 0.0))
        PB = _sym_mul(P, (-qv[1], qv[0], 0.0))
        Ph = _sym_mul(P, h)
        S = [S[i] + P[i] for i in range(6)]
        K = [K[2 * i] + PA[i] if j == 0 else K[2 * i + 1] + PB[i] for i in range(3) for j in range(2)]
        Hw = [Hw[0] + qv[0] * PA[0] + qv[1] * PA[1], Hw[1] - qv[1] * PA[0] + qv[0] * PA[1],
              Hw[2] - qv[1] * PB[0] + qv[0] * PB[1]]
        yt = [yt[i] + Ph[i] for i in range(3)]
        yw = [yw[0] + qv[0] * Ph[0] + qv[1] * Ph[1], yw[1] - qv[1] * Ph[0] + qv[0] * Ph[1]]
        kk = kk + h[0] * Ph[0] + h[1] * Ph[1] + h[2] * Ph[2]
        per_leg.append((r, qv, base[k]))
    # S⁻¹ by its adjugate; det(S)/(tr S/3)³ → 0 when every leg line is parallel.
    s00, s01, s02, s11, s12, s22 = S
    c00, c01, c02 = s11 * s22 - s12 * s12, s02 * s12 - s01 * s22, s01 * s12 - s02 * s11
    c11, c12, c22 = s00 * s22 - s02 * s02, s01 * s02 - s00 * s12, s00 * s11 - s01 * s01
    det = s00 * c00 + s01 * c01 + s02 * c02
    tr3 = (s00 + s11 + s22) / 3
    singular = ~(det > _RANK_LIMIT * tr3 * tr3 * tr3) if ops is _ArrayOps else not det > _RANK_LIMIT * tr3 ** 3
    det = ops.where(singular, 1.0, det)
    adj = (c00, c01, c02, c11, c12, c22)
    X = [_sym_mul(adj, (K[0], K[2], K[4])), _sym_mul(adj, (K[1], K[3], K[5]))]  # det · S⁻¹ K, columns
    z = _sym_mul(adj, yt)
    KtX = [sum(K[2 * i] * X[0][i] for i in range(3)), sum(K[2 * i] * X[1][i] for i in range(3)),
           sum(K[2 * i + 1] * X[1][i] for i in range(3))]
    h00, h01, h11 = Hw[0] - KtX[0] / det, Hw[1] - KtX[1] / det, Hw[2] - KtX[2] / det
    g0 = yw[0] - sum(K[2 * i] * z[i] for i in range(3)) / det
    g1 = yw[1] - sum(K[2 * i + 1] * z[i] for i in range(3)) / det
    const = kk - (yt[0] * z[0] + yt[1] * z[1] + yt[2] * z[2]) / det
    # f(w) = wᵀ H w − 2 gᵀ w + const on |w| = 1: in H's eigenbasis (e1 smallest), the
    # minimum has w_i = g_i / (h_i − λ) with λ ≤ h1, i.e. μ = h1 − λ ≥ 0 the root of
    # 1/|w(μ)| = 1, a concave increasing function: Newton from μ0 ≤ μ* climbs monotonically.
    mean, half = (h00 + h11) / 2, (h00 - h11) / 2
    rad = ops.sqrt(half * half + h01 * h01)
    hscale = Hw[0] + Hw[2]
    no_yaw = ~(2 * rad + ops.maximum(mean - rad, 0.0) > 1e-9 * hscale) if ops is _ArrayOps else \
        not 2 * rad + max(mean - rad, 0.0) > 1e-9 * hscale
    beta = 0.5 * ops.atan2(2 * h01, 2 * half)  # e2 = (cos β, sin β), the largest eigenvalue's
    cb, sb = ops.cos(beta), ops.sin(beta)
    ga, gb = -sb * g0 + cb * g1, cb * g0 + sb * g1  # g in (e1, e2)
    delta = 2 * rad
    # μ* ≥ max(|g1|, |g2| − δ); it is 0 in the "hard case" g1 = 0, |g2| < δ, where the two
    # circle points w = (±√(1 − w2²), w2) fit equally (two legs, exact data).
    mu_lo = ops.maximum(ops.maximum(abs(ga), abs(gb) - delta), 1e-300)
    mu = mu_lo
    for _ in range(_SECULAR_STEPS):
        t1, t2 = ga / mu, gb / (mu + delta)
        qn = t1 * t1 + t2 * t2
        dq = 2 * (t1 * t1 / mu + t2 * t2 / (mu + delta))
        mu = ops.maximum(mu + 2 * qn * (ops.sqrt(qn) - 1) / ops.maximum(dq, 1e-300), mu_lo)
    w2 = ops.maximum(ops.minimum(gb / (mu + delta), 1.0), -1.0)
    w1 = ops.copysign(ops.sqrt(ops.maximum(1 - w2 * w2, 0.0)), ga)
    c, s = -sb * w1 + cb * w2, cb * w1 + sb * w2
    f1 = h00 * c * c + 2 * h01 * c * s + h11 * s * s - 2 * (g0 * c + g1 * s) + const
    second, v1, v2 = _second_minimum(ga, gb, delta, ops)
    cm, sm = -sb * v1 + cb * v2, cb * v1 + sb * v2
    f2 = h00 * cm * cm + 2 * h01 * cm * sm + h11 * sm * sm - 2 * (g0 * cm + g1 * sm) + const
    if limits is None:
        only2, considered = False, second
    else:
        # A branch the actuators cannot reach is no fit: if only the second is reachable it
        # is the pose (noise made the unreachable one fit best); if both or neither are,
        # the fits decide.
        ok1 = _reachable(geom_floats, Q, [(z[i] - X[0][i] * c - X[1][i] * s) / det for i in range(3)], c, s,
                         limits, ops)
        ok2 = _reachable(geom_floats, Q, [(z[i] - X[0][i] * cm - X[1][i] * sm) / det for i in range(3)], cm, sm,
                         limits, ops)
        ok2 = second & ok2
        only2 = ok2 & ~ok1 if ops is _ArrayOps else ok2 and not ok1
        considered = second & (ok1 == ok2)
    cg, sg = ops.cos(yaw_guess), ops.sin(yaw_guess)
    # Both branches fit (sums of squared distances within ambiguity_mm² per leg): the data
    # cannot tell them apart, so the yaw nearest the guess is taken and the sample flagged.
    ambiguous = considered & (f2 - f1 <= len(legs) * ambiguity_mm * ambiguity_mm)
    take = only2 | (ambiguous & (cm * cg + sm * sg > c * cg + s * sg))
    c, s = ops.where(take, cm, c), ops.where(take, sm, s)
    t = [(z[i] - X[0][i] * c - X[1][i] * s) / det for i in range(3)]
    resid, behind = 0.0, False
    for r, qv, b in per_leg:
        e = [t[0] + c * qv[0] - s * qv[1] - b[0], t[1] + s * qv[0] + c * qv[1] - b[1], t[2] + qv[2] - b[2]]
        along = r[0] * e[0] + r[1] * e[1] + r[2] * e[2]
        o0, o1, o2 = e[0] - along * r[0], e[1] - along * r[1], e[2] - along * r[2]
        dist = ops.sqrt(o0 * o0 + o1 * o1 + o2 * o2)
        resid = ops.maximum(resid, dist)
        behind = behind | ~(along > 0) if ops is _ArrayOps else behind or not along > 0
    yaw = ops.atan2(s, c)
    if ops is _ArrayOps:
        singular = singular | no_yaw
        lost = bad | singular
        status = np.where(bad, DK_INVALID_INPUT, np.where(singular, DK_SINGULAR, np.where(
            behind | ~(resid <= inconsistent_mm), DK_INCONSISTENT, 0) | np.where(ambiguous, DK_AMBIGUOUS, 0)))
        pose = [np.where(lost, np.nan, v) for v in (t[0], t[1], t[2], roll, pitch, yaw)]
        pose[3], pose[4] = np.where(lost, np.nan, wrap_angle(roll)), np.where(lost, np.nan, wrap_angle(pitch))
        return pose, np.where(bad, np.nan, resid), status
    if bad:
        return [math.nan] * 6, math.nan, DK_INVALID_INPUT
    if singular or no_yaw:
        return [math.nan] * 6, resid, DK_SINGULAR
    status = (DK_INCONSISTENT if behind or not resid <= inconsistent_mm else 0) | (DK_AMBIGUOUS if ambiguous else 0)
    return [t[0], t[1], t[2], float(wrap_angle(roll)), float(wrap_angle(pitch)), yaw], resid, status


def _second_minimum(ga, gb, delta, ops):
    """(exists, w1, w2): the other local minimum of f on the unit circle, in the eigenbasis of
    `_orientation_terms` (g = (ga, gb), eigenvalue gap delta), where there is one.

    It is the secular root λ = h1 + ν with ν in (0, ν_m), w = (−g1/ν, g2/(δ − ν)), and exists
    iff |g1|^⅔ + |g2|^⅔ < δ^⅔ (inside the astroid); ν_m, the minimum of
    φ(ν) = g1²/ν² + g2²/(δ − ν)², is δ·|g1|^⅔ / (|g1|^⅔ + |g2|^⅔), and the root below it is the
    minimum (the one above, a maximum). It is a second branch of the direct kinematics: a
    three-leg set of alternate legs of a semi-regular hexapod has one over its whole workspace
    (the platform higher up its leg lines and turned 20-60°), two legs always have one.
    1/√φ is concave increasing on (0, ν_m), so Newton from ν = |g1| (where φ ≥ 1) climbs
    monotonically to the root. In the "hard case" g1 = 0 it is the mirrored point."""
    pa, pb = abs(ga) ** (2.0 / 3.0), abs(gb) ** (2.0 / 3.0)
    exists = pa + pb < ops.maximum(delta, 0.0) ** (2.0 / 3.0)
    if not (exists.any() if ops is _ArrayOps else exists):
        return exists, 0.0 * ga, 0.0 * gb
    nu_m = delta * pa / ops.maximum(pa + pb, 1e-300)
    nu0 = nu = ops.minimum(abs(ga), nu_m)
    for _ in range(_SECULAR_STEPS):
        a, b = ops.maximum(nu, 1e-300), ops.maximum(delta - nu, 1e-300)
        t1, t2 = ga / a, gb / b
        qn = t1 * t1 + t2 * t2
        dq = 2 * (t1 * t1 / a - t2 * t2 / b)
        # the bracket [nu0, nu_m] holds the steps where g1 = 0 leaves φ no pole to climb from
        nu = ops.maximum(ops.minimum(nu + 2 * qn * (ops.sqrt(qn) - 1) / ops.maximum(dq, 1e-300), nu_m), nu0)
    w2 = ops.maximum(ops.minimum(gb / ops.maximum(delta - nu, 1e-300), 1.0), -1.0)
    return exists, -ops.copysign(ops.sqrt(ops.maximum(1 - w2 * w2, 0.0)), ga), w2


def _reachable(geom_floats, Q, t, c, s, limits, ops):
    """Whether every leg length of the pose (t, R = Rz(yaw)·Q, cos yaw = c, sin yaw = s) is
    within `limits` ((6, 2) mm, low and high per leg)."""
    base, plat, _ = geom_floats
    ok = True
    for k in range(N_LEGS):
        px, py, pz = plat[k]
        q0, q1, q2 = (Q[3 * i] * px + Q[3 * i + 1] * py + Q[3 * i + 2] * pz for i in range(3))
        d0 = t[0] + c * q0 - s * q1 - base[k][0]
        d1 = t[1] + s * q0 + c * q1 - base[k][1]
        d2 = t[2] + q2 - base[k][2]
        dd = d0 * d0 + d1 * d1 + d2 * d2
        lo, hi = limits[k]
        inside = (dd >= lo * lo) & (dd <= hi * hi) if ops is _ArrayOps else lo * lo <= dd <= hi * hi
        ok = ok & inside
    return ok
