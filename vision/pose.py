"""Rigid 2-D fit of labelled platform joints: pose (x, y, γ) without scale.

With model points a_k (platform frame {2}) and measured points b_k (base frame {1}),
the least-squares rotation has the closed form (2-D Kabsch/Umeyama without scale)
  γ = atan2(Σ w (a × b), Σ w (a · b))   on centred points,
  t = b̄ − R(γ) ā,
and since platform joint 1 is the origin of {2}, (x, y) = t is the pose of the
architecture's convention. A proper rotation only: a mirrored labelling cannot fit,
which is what resolves the two-fold ambiguity of a symmetric (isosceles) triangle.
"""

from __future__ import annotations

import math

import numpy as np


def fit_rigid_2d(model_mm, measured_mm, weights=None):
    """Fit measured ≈ R(γ)·model + t over the last-but-one axis; vectorised over leading axes.

    ``model_mm``, ``measured_mm``: (..., K, 2); ``weights``: (..., K) (0 drops a point).
    Returns ``(pose, residual_rms_mm)``: pose (..., 3) = (x_mm, y_mm, gamma_rad) and the
    weighted RMS distance of the fitted points.
    """
    a = np.asarray(model_mm, dtype=float)
    b = np.asarray(measured_mm, dtype=float)
    if a.ndim == 2 and b.ndim == 2 and len(a) <= 8:
        # One fit of a few points (the per-frame case): plain floats beat numpy's overheads.
        return _fit_one(a, b, None if weights is None else np.asarray(weights, dtype=float))
    a, b = np.broadcast_arrays(a, b)
    if weights is None:
        w = np.ones(a.shape[:-1])
    else:
        w = np.broadcast_to(np.asarray(weights, dtype=float), a.shape[:-1])
    b = np.where(w[..., None] > 0, b, 0.0)  # missing points may be NaN
    ws = w.sum(axis=-1, keepdims=True)
    a_bar = (w[..., None] * a).sum(axis=-2) / ws
    b_bar = (w[..., None] * b).sum(axis=-2) / ws
    ac = a - a_bar[..., None, :]
    bc = b - b_bar[..., None, :]
    cross = (w * (ac[..., 0] * bc[..., 1] - ac[..., 1] * bc[..., 0])).sum(axis=-1)
    dot = (w * (ac[..., 0] * bc[..., 0] + ac[..., 1] * bc[..., 1])).sum(axis=-1)
    gamma = np.arctan2(cross, dot)
    c, s = np.cos(gamma), np.sin(gamma)
    tx = b_bar[..., 0] - (c * a_bar[..., 0] - s * a_bar[..., 1])
    ty = b_bar[..., 1] - (s * a_bar[..., 0] + c * a_bar[..., 1])
    fx = c[..., None] * a[..., 0] - s[..., None] * a[..., 1] + tx[..., None]
    fy = s[..., None] * a[..., 0] + c[..., None] * a[..., 1] + ty[..., None]
    r2 = w * ((fx - b[..., 0]) ** 2 + (fy - b[..., 1]) ** 2)
    residual = np.sqrt(r2.sum(axis=-1) / ws[..., 0])
    return np.stack([tx, ty, gamma], axis=-1), residual


def _fit_one(a, b, w):
    """fit_rigid_2d for one hypothesis, same formulas, Python floats."""
    n = len(a)
    ws = [1.0] * n if w is None else [float(v) for v in w]
    pts = [(float(a[k, 0]), float(a[k, 1]), float(b[k, 0]), float(b[k, 1]), ws[k]) for k in range(n) if ws[k] > 0]
    total = sum(p[4] for p in pts)
    ax = sum(p[4] * p[0] for p in pts) / total
    ay = sum(p[4] * p[1] for p in pts) / total
    bx = sum(p[4] * p[2] for p in pts) / total
    by = sum(p[4] * p[3] for p in pts) / total
    cross = dot = 0.0
    for px, py, qx, qy, wk in pts:
        px, py, qx, qy = px - ax, py - ay, qx - bx, qy - by
        cross += wk * (px * qy - py * qx)
        dot += wk * (px * qx + py * qy)
    gamma = math.atan2(cross, dot)
    c, s = math.cos(gamma), math.sin(gamma)
    tx = bx - (c * ax - s * ay)
    ty = by - (s * ax + c * ay)
    r2 = 0.0
    for px, py, qx, qy, wk in pts:
        r2 += wk * ((c * px - s * py + tx - qx) ** 2 + (s * px + c * py + ty - qy) ** 2)
    return np.array([tx, ty, gamma]), np.float64(math.sqrt(r2 / total))
