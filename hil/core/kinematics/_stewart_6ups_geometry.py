"""6-UPS geometry: the check that a geometry can be assembled at all, and the per-geometry
constants of the kind's component forms (legs' zero frames, the columns and rows the batch and
plain-float forms read), and the length limits as the plain-float forms take them. Private to the 6ups kind (hil/core/kinematics/stewart_6ups.py), whose
docstring states the conventions."""

from __future__ import annotations

import math

import numpy as np

from hil.core.kinematics._stewart_6ups_terms import N_LEGS, _ROWS5
from hil.core.kinematics.interface import coincident_joints


def geometry_problem(base, platform, axes):
    """(key, problem) for geometry no pose can use, else None."""
    for key, pts in (("base_joints_mm", base), ("platform_joints_mm", platform)):
        if (problem := coincident_joints(pts)) is not None:
            return key, problem
        sv = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
        if sv[1] < 1e-6 * sv[0]:
            return key, "all six joints are collinear (degenerate: the platform could spin about that line)"
    for k in range(N_LEGS):
        if axes is None:
            if math.hypot(base[k, 0], base[k, 1]) < 1e-9 * max(float(np.abs(base).max()), 1e-300):
                return "u_axis", f"leg {k + 1}: the base joint is on the z axis, so it has no tangent; give u_axis"
            continue
        n = float(np.linalg.norm(axes[k]))
        if not n > 0:
            return "u_axis", f"leg {k + 1}: the axis is the zero vector"
        if abs(axes[k, 2]) / n > 1 - 1e-9:
            return "u_axis", f"leg {k + 1}: a vertical first axis leaves the leg's zero direction undefined"
    return None


def geometry_constants(b, p, a) -> dict:
    """The kind's fields from its base joints b, platform joints p (6, 3) and U axes a (6, 3,
    None: tangential): the normalised axes, the legs' zero frames and the constants of the
    component forms, by field name; every array read-only."""
    if a is None:
        a = np.column_stack([-b[:, 1], b[:, 0], np.zeros(N_LEGS)])
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    x0 = np.array([0.0, 0.0, 1.0]) - a[:, 2:3] * a
    x0 /= np.linalg.norm(x0, axis=1, keepdims=True)
    frames = np.stack([x0, np.cross(a, x0), a], axis=-1)  # (6, 3, 3): columns x0, y0, a
    for arr in (b, p, a, frames):
        arr.setflags(write=False)
    floats = (tuple(tuple(map(float, r)) for r in b), tuple(tuple(map(float, r)) for r in p),
              tuple(tuple(map(float, f.ravel())) for f in frames))
    return {
        "base_joints_mm": b, "platform_joints_mm": p, "u_axes": a, "_frames": frames,
        "_ik_columns": tuple(tuple(np.ascontiguousarray(v[:, i, None]) for i in range(3)) for v in (p, b, a)),
        "_base_rows": np.ascontiguousarray(b.T[:, None, :]),
        "_axis_rows": np.ascontiguousarray(a.T[_ROWS5, None, :]),
        "_platform_columns": tuple(np.ascontiguousarray(p[:, i]) for i in range(3)),
        "_base_rows5": np.ascontiguousarray(b.T[_ROWS5, None, :]),
        "_frame_rows": np.ascontiguousarray(frames.transpose(2, 1, 0)[:, :, None, :]),
        "_legs_memo": None,
        # R0_k[i, j] at index 3 j + i: column j of every leg's zero frame, component by component
        "_frame_columns": tuple(np.ascontiguousarray(frames[:, i, j]) for j in range(3) for i in range(3)),
        # The length that makes the Jacobian's angular columns comparable with its
        # translational ones: the platform's RMS joint radius.
        "_char_mm": float(np.sqrt(np.mean(np.sum(p * p, axis=1)))),
        "_floats": floats,
        "_base_platform": tuple(zip(floats[0], floats[1])),
    }


def plain_limits(length_limits_mm):
    """Per-leg (low, high) length limits as plain floats, or None."""
    if length_limits_mm is None:
        return None
    lim = np.broadcast_to(np.asarray(length_limits_mm, dtype=float), (N_LEGS, 2))
    return tuple((float(lo), float(hi)) for lo, hi in lim)
