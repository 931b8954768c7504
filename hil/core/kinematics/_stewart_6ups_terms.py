"""6-UPS kinematics: the constants and the term functions its modules share, written once for
plain floats (`_FloatOps`, the streaming forms) and numpy arrays (`_ArrayOps`, the batch forms).
Private to the 6ups kind (hil/core/kinematics/stewart_6ups.py, which documents the conventions)."""

from __future__ import annotations

import math

import numpy as np

N_LEGS = 6
DEFAULT_TOL_MM = 1e-6
_BLOCK = 4096  # samples per block: the component temporaries stay in cache
_IK_BLOCK = 1024  # samples per block of `inverse`: its (legs, samples) temporaries stay in L2
_SMALL_BLOCK = 64  # up to this many samples (the emulator's blocks) numpy's per-call set-up dominates
_PIVOT_LIMIT = 1e-10  # smallest / largest pivot of the length-scaled Newton system
_RANK_LIMIT = 1e-10  # normalised determinant of the leg-line system (orientation DK)
_SECULAR_STEPS = 12


class _FloatOps:
    cos, sin, sqrt, atan2, copysign = math.cos, math.sin, math.sqrt, math.atan2, math.copysign

    @staticmethod
    def where(c, a, b):
        return a if c else b

    @staticmethod
    def maximum(a, b):
        return a if a > b else b

    @staticmethod
    def minimum(a, b):
        return a if a < b else b


class _ArrayOps:
    cos, sin, sqrt, atan2, copysign = np.cos, np.sin, np.sqrt, np.arctan2, np.copysign
    where, maximum, minimum = np.where, np.maximum, np.minimum


def _rpy_terms(roll, pitch, yaw, ops):
    """R = Rz(yaw)·Ry(pitch)·Rx(roll) as nine components (row-major), floats or arrays;
    tested equal to `interface.rotation_rpy`, the convention's reference."""
    cr, sr, cp, sp, cy, sy = ops.cos(roll), ops.sin(roll), ops.cos(pitch), ops.sin(pitch), ops.cos(yaw), ops.sin(yaw)
    return (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
            sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
            -sp, cp * sr, cp * cr)


def _cross3(a, b):
    """a × b on 3-tuples of components (floats or broadcastable arrays)."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


# a vector's components as the rows of a 5-row stack; an index array for `take` (a list as a
# fancy index costs numpy several times more on the emulator's small blocks)
_ROWS5 = np.array([0, 1, 2, 0, 1], dtype=np.intp)


def _rows5(v3):
    """A (3, ...) stack of components as a (5, ...) stack x y z x y."""
    return v3.take(_ROWS5, axis=0)


def _cross5(a, b):
    """a × b (3, ...) from 5-row stacks: the components of `_cross3` in the same products."""
    out = a[1:4] * b[2:5]
    out -= a[2:5] * b[1:4]
    return out


def _dot3(a, b):
    """a · b over the first three rows, summed x + y + z in that order (as `_cross3`'s callers)."""
    p = a[:3] * b[:3]
    out = p[0] + p[1]
    out += p[2]
    return out


def _sym_mul(m, v):
    """Symmetric 3×3 (00 01 02 11 12 22) times a 3-vector."""
    return (m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[1] * v[0] + m[3] * v[1] + m[4] * v[2],
            m[2] * v[0] + m[4] * v[1] + m[5] * v[2])
