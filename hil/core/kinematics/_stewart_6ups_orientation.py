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
    _FloatOps,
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


# --- the streaming fast form ------------------------------------------------------------------
#
# `_orientation_terms` with `_FloatOps` is the plain-float reference of one leg set. The live
# chain solves several leg sets of one sample (the bench: legs 1, 3, 5 and all six), whose
# per-leg terms are the same: each leg's line, its projector P, q_k = Ry·Rx p_k and its
# contributions to the normal equations depend on the sample only, not on the set. This form
# computes them once per sample and sums them per set, in the reference's order of operations
# (so the sums, and everything after them, are the same floats; tested equal), with the
# secular Newton steps stopped at their fixed point (every later step would return the same
# float) and the branch reachability checked only where a second branch exists (without one
# the reference's reachability results are unused).

_cos, _sin, _sqrt, _atan2, _copysign = math.cos, math.sin, math.sqrt, math.atan2, math.copysign
_TWO_PI, _PI = 2.0 * math.pi, math.pi


def _leg_terms_float(geom_floats, cols, Q, legs):
    """Per leg k in `legs`: (r, qv, b, P, PA, PB, Ph, h) of `_orientation_terms` as floats, and
    whether the leg's angles are NaN."""
    base, plat, frames = geom_floats
    q0, q1, q2, q3, q4, q5, q6, q7, q8 = Q
    out = {}
    for k in legs:
        u1, u2 = cols[2 * k], cols[2 * k + 1]
        c2 = _cos(u2)
        l0, l1, l2 = _cos(u1) * c2, _sin(u1) * c2, -_sin(u2)
        f = frames[k]
        r0 = f[0] * l0 + f[1] * l1 + f[2] * l2
        r1 = f[3] * l0 + f[4] * l1 + f[5] * l2
        r2 = f[6] * l0 + f[7] * l1 + f[8] * l2
        P0, P1, P2, P3, P4, P5 = 1 - r0 * r0, -r0 * r1, -r0 * r2, 1 - r1 * r1, -r1 * r2, 1 - r2 * r2
        px, py, pz = plat[k]
        a0 = q0 * px + q1 * py + q2 * pz
        a1 = q3 * px + q4 * py + q5 * pz
        a2 = q6 * px + q7 * py + q8 * pz
        b = base[k]
        h0, h1, h2 = b[0], b[1], b[2] - a2
        # `_sym_mul` with the zero third components of A = (qx, qy, 0) and B = (−qy, qx, 0)
        # (x + P·0.0 is x for every finite x)
        PA = (P0 * a0 + P1 * a1, P1 * a0 + P3 * a1, P2 * a0 + P4 * a1)
        PB = (P0 * -a1 + P1 * a0, P1 * -a1 + P3 * a0, P2 * -a1 + P4 * a0)
        Ph = (P0 * h0 + P1 * h1 + P2 * h2, P1 * h0 + P3 * h1 + P4 * h2, P2 * h0 + P4 * h1 + P5 * h2)
        out[k] = ((r0, r1, r2), (a0, a1, a2), b, (P0, P1, P2, P3, P4, P5), PA, PB, Ph, (h0, h1, h2),
                  u1 != u1 or u2 != u2)
    return out


def orientation_sets_float(geom_floats, cols, leg_sets, yaw_guesses, inconsistent_mm, ambiguity_mm, limits):
    """`_orientation_terms(..., _FloatOps)` for each leg set of one sample: a list of
    (pose tuple, residual_mm, status), from the per-leg terms computed once."""
    roll, pitch = cols[12], cols[13]
    cr, sr, cp, sp = _cos(roll), _sin(roll), _cos(pitch), _sin(pitch)
    # `_rpy_terms(roll, pitch, 0)`: cos 0 = 1, sin 0 = 0 give the same floats
    Q = (1.0 * cp, 1.0 * sp * sr - 0.0 * cr, 1.0 * sp * cr + 0.0 * sr,
         0.0 * cp, 0.0 * sp * sr + 1.0 * cr, 0.0 * sp * cr - 1.0 * sr,
         -sp, cp * sr, cp * cr)
    used = sorted({k for legs in leg_sets for k in legs} | (set(range(N_LEGS)) if limits is not None else set()))
    terms = _leg_terms_float(geom_floats, cols, Q, used)
    angles_bad = roll != roll or pitch != pitch
    wrapped = None
    out = []
    for legs, yaw_guess in zip(leg_sets, yaw_guesses):
        if angles_bad or any(terms[k][8] for k in legs):
            out.append(((math.nan,) * 6, math.nan, DK_INVALID_INPUT))
            continue
        if wrapped is None:
            wrapped = ((roll + _PI) % _TWO_PI - _PI, (pitch + _PI) % _TWO_PI - _PI)
        out.append(_solve_set_float(geom_floats, terms, legs, yaw_guess, inconsistent_mm, ambiguity_mm, limits,
                                    wrapped))
    return out


def _solve_set_float(geom_floats, terms, legs, yaw_guess, inconsistent_mm, ambiguity_mm, limits, wrapped):
    S0 = S1 = S2 = S3 = S4 = S5 = 0.0
    K0 = K1 = K2 = K3 = K4 = K5 = 0.0
    H0 = H1 = H2 = y0 = y1 = y2 = w0 = w1 = kk = 0.0
    for k in legs:
        _, (a0, a1, _), _, P, PA, PB, Ph, h, _ = terms[k]
        S0, S1, S2, S3, S4, S5 = S0 + P[0], S1 + P[1], S2 + P[2], S3 + P[3], S4 + P[4], S5 + P[5]
        K0, K1, K2, K3, K4, K5 = K0 + PA[0], K1 + PB[0], K2 + PA[1], K3 + PB[1], K4 + PA[2], K5 + PB[2]
        H0 = H0 + a0 * PA[0] + a1 * PA[1]
        H1 = H1 - a1 * PA[0] + a0 * PA[1]
        H2 = H2 - a1 * PB[0] + a0 * PB[1]
        y0, y1, y2 = y0 + Ph[0], y1 + Ph[1], y2 + Ph[2]
        w0 = w0 + a0 * Ph[0] + a1 * Ph[1]
        w1 = w1 - a1 * Ph[0] + a0 * Ph[1]
        kk = kk + h[0] * Ph[0] + h[1] * Ph[1] + h[2] * Ph[2]
    c00, c01, c02 = S3 * S5 - S4 * S4, S2 * S4 - S1 * S5, S1 * S4 - S2 * S3
    c11, c12, c22 = S0 * S5 - S2 * S2, S1 * S2 - S0 * S4, S0 * S3 - S1 * S1
    det = S0 * c00 + S1 * c01 + S2 * c02
    tr3 = (S0 + S3 + S5) / 3
    singular = not det > _RANK_LIMIT * tr3 ** 3
    if singular:
        det = 1.0
    # det · S⁻¹ K (two columns) and det · S⁻¹ yt, `_sym_mul` by the adjugate
    X00, X01, X02 = c00 * K0 + c01 * K2 + c02 * K4, c01 * K0 + c11 * K2 + c12 * K4, c02 * K0 + c12 * K2 + c22 * K4
    X10, X11, X12 = c00 * K1 + c01 * K3 + c02 * K5, c01 * K1 + c11 * K3 + c12 * K5, c02 * K1 + c12 * K3 + c22 * K5
    z0, z1, z2 = c00 * y0 + c01 * y1 + c02 * y2, c01 * y0 + c11 * y1 + c12 * y2, c02 * y0 + c12 * y1 + c22 * y2
    # the reference's sum() starts from the integer 0: 0 + x is x
    h00 = H0 - (K0 * X00 + K2 * X01 + K4 * X02) / det
    h01 = H1 - (K0 * X10 + K2 * X11 + K4 * X12) / det
    h11 = H2 - (K1 * X10 + K3 * X11 + K5 * X12) / det
    g0 = w0 - (K0 * z0 + K2 * z1 + K4 * z2) / det
    g1 = w1 - (K1 * z0 + K3 * z1 + K5 * z2) / det
    const = kk - (y0 * z0 + y1 * z1 + y2 * z2) / det
    mean, half = (h00 + h11) / 2, (h00 - h11) / 2
    rad = _sqrt(half * half + h01 * h01)
    hscale = H0 + H2
    m_r = mean - rad
    no_yaw = not 2 * rad + (0.0 if 0.0 > m_r else m_r) > 1e-9 * hscale  # builtin max(m_r, 0.0), as the reference
    beta = 0.5 * _atan2(2 * h01, 2 * half)
    cb, sb = _cos(beta), _sin(beta)
    ga, gb = -sb * g0 + cb * g1, cb * g0 + sb * g1
    delta = 2 * rad
    mu_lo = abs(gb) - delta
    mu_lo = abs(ga) if abs(ga) > mu_lo else mu_lo
    mu_lo = mu_lo if mu_lo > 1e-300 else 1e-300
    mu = mu_lo
    for _ in range(_SECULAR_STEPS):
        t1, t2 = ga / mu, gb / (mu + delta)
        qn = t1 * t1 + t2 * t2
        dq = 2 * (t1 * t1 / mu + t2 * t2 / (mu + delta))
        nxt = mu + 2 * qn * (_sqrt(qn) - 1) / (dq if dq > 1e-300 else 1e-300)
        nxt = nxt if nxt > mu_lo else mu_lo
        if nxt == mu:
            break  # a fixed point: every later step returns this float
        mu = nxt
    w2 = gb / (mu + delta)
    w2 = w2 if w2 < 1.0 else 1.0
    w2 = w2 if w2 > -1.0 else -1.0
    v = 1 - w2 * w2
    wa = _copysign(_sqrt(v if v > 0.0 else 0.0), ga)
    c, s = -sb * wa + cb * w2, cb * wa + sb * w2
    ambiguous, take = False, False
    second, v1, v2 = _second_minimum_float(ga, gb, delta)
    if second:
        f1 = h00 * c * c + 2 * h01 * c * s + h11 * s * s - 2 * (g0 * c + g1 * s) + const
        cm, sm = -sb * v1 + cb * v2, cb * v1 + sb * v2
        f2 = h00 * cm * cm + 2 * h01 * cm * sm + h11 * sm * sm - 2 * (g0 * cm + g1 * sm) + const
        if limits is None:
            considered, only2 = True, False
        else:
            ok1 = _reachable_float(terms, limits, (z0 - X00 * c - X10 * s) / det, (z1 - X01 * c - X11 * s) / det,
                                   (z2 - X02 * c - X12 * s) / det, c, s)
            ok2 = _reachable_float(terms, limits, (z0 - X00 * cm - X10 * sm) / det,
                                   (z1 - X01 * cm - X11 * sm) / det, (z2 - X02 * cm - X12 * sm) / det, cm, sm)
            only2 = ok2 and not ok1
            considered = ok1 == ok2
        cg, sg = _cos(yaw_guess), _sin(yaw_guess)
        ambiguous = considered and f2 - f1 <= len(legs) * ambiguity_mm * ambiguity_mm
        take = only2 or (ambiguous and cm * cg + sm * sg > c * cg + s * sg)
        if take:
            c, s = cm, sm
    t0, t1, t2 = (z0 - X00 * c - X10 * s) / det, (z1 - X01 * c - X11 * s) / det, (z2 - X02 * c - X12 * s) / det
    resid, behind = 0.0, False
    for k in legs:
        (r0, r1, r2), (a0, a1, a2), b = terms[k][:3]
        e0 = t0 + c * a0 - s * a1 - b[0]
        e1 = t1 + s * a0 + c * a1 - b[1]
        e2 = t2 + a2 - b[2]
        along = r0 * e0 + r1 * e1 + r2 * e2
        o0, o1, o2 = e0 - along * r0, e1 - along * r1, e2 - along * r2
        dist = _sqrt(o0 * o0 + o1 * o1 + o2 * o2)
        resid = resid if resid > dist else dist
        behind = behind or not along > 0
    if singular or no_yaw:
        return (math.nan,) * 6, resid, DK_SINGULAR
    status = (DK_INCONSISTENT if behind or not resid <= inconsistent_mm else 0) | (DK_AMBIGUOUS if ambiguous else 0)
    return (t0, t1, t2, wrapped[0], wrapped[1], _atan2(s, c)), resid, status


def _second_minimum_float(ga, gb, delta):
    """`_second_minimum(..., _FloatOps)` with `_FloatOps.maximum`/`minimum` written out and the
    Newton steps stopped at their fixed point."""
    pa, pb = abs(ga) ** (2.0 / 3.0), abs(gb) ** (2.0 / 3.0)
    if not pa + pb < (delta if delta > 0.0 else 0.0) ** (2.0 / 3.0):
        return False, 0.0 * ga, 0.0 * gb
    ab = pa + pb
    nu_m = delta * pa / (ab if ab > 1e-300 else 1e-300)
    aga = abs(ga)
    nu0 = nu = aga if aga < nu_m else nu_m
    for _ in range(_SECULAR_STEPS):
        a, b = (nu if nu > 1e-300 else 1e-300), (delta - nu if delta - nu > 1e-300 else 1e-300)
        t1, t2 = ga / a, gb / b
        qn = t1 * t1 + t2 * t2
        dq = 2 * (t1 * t1 / a - t2 * t2 / b)
        nxt = nu + 2 * qn * (_sqrt(qn) - 1) / (dq if dq > 1e-300 else 1e-300)
        nxt = nxt if nxt < nu_m else nu_m
        nxt = nxt if nxt > nu0 else nu0
        if nxt == nu:
            break  # a fixed point: every later step returns this float
        nu = nxt
    dn = delta - nu
    w2 = gb / (dn if dn > 1e-300 else 1e-300)
    w2 = w2 if w2 < 1.0 else 1.0
    w2 = w2 if w2 > -1.0 else -1.0
    v = 1 - w2 * w2
    return True, -_copysign(_sqrt(v if v > 0.0 else 0.0), ga), w2


def _reachable_float(terms, limits, t0, t1, t2, c, s):
    """`_reachable` from the per-leg q_k of `_leg_terms_float` (all six legs)."""
    for k in range(N_LEGS):
        _, (a0, a1, a2), b = terms[k][:3]
        d0 = t0 + c * a0 - s * a1 - b[0]
        d1 = t1 + s * a0 + c * a1 - b[1]
        d2 = t2 + a2 - b[2]
        dd = d0 * d0 + d1 * d1 + d2 * d2
        lo, hi = limits[k]
        if not lo * lo <= dd <= hi * hi:
            return False
    return True
