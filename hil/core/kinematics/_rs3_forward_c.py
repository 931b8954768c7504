"""The 3-RPS / 3-RRS all-solutions direct kinematics' C fast form:
firmware_proto/rs3dk/rs3_dk.c through ctypes.

The reference is `_rs3_forward.DirectKinematicsRS.forward_all_reference`; the C code takes the
same scan, the same candidates and the same Newton polish (tested to give the same solution
set, tests/kinematics/test_rs3_forward_all_fast.py), and builds the poses as the reference's
`_pose_of_joints` does (the platform's triangle frame comes packed from the reference's own
`_triangle_frame`). `solve_nr` is the reference's `forward_nr` for a batch, one C loop over
the samples (the warm start's leg angles, Newton, the pose). Where the reference takes each branch's angle at every scan point, this
takes its sine and cosine from the ratio (no atan2, no acos) and the angle only where a
candidate starts: the same scan to rounding. The library
is built by `make build` (make -C firmware_proto/rs3dk); `available()` says whether it is, and
`forward_all` falls back to the reference when it is not. Private to the 3-RPS / 3-RRS kinds.
"""

from __future__ import annotations

import ctypes
import sys
from pathlib import Path

import numpy as np

from hil.core import host_library
from hil.core.host_library import library_path, open_library

LIBRARY_PATH = library_path("rs3dk", "librs3dk.so")
GEOM_DOUBLES = 42  # rs3_dk.h's RS3_GEOM_DOUBLES
# rs3_dk.h's flags of rs3_forward_nr
NR_NOT_CONVERGED, NR_SINGULAR, NR_INVALID = 1, 2, 4
MAX_CONVERGED = 4096  # candidates that may converge before duplicates are dropped (about 16 do)


class RS3LibraryError(RuntimeError):
    """librs3dk.so is missing or does not load (a build problem, not a user's input)."""


_lib = None
_missing = None  # the reason the library is unavailable, once tried


def _declare(lib) -> None:
    vp = ctypes.c_void_p
    lib.rs3_scratch_doubles.restype = ctypes.c_int32
    lib.rs3_scratch_doubles.argtypes = [ctypes.c_int32]
    lib.rs3_forward_all.restype = ctypes.c_int32
    lib.rs3_forward_all.argtypes = [vp, vp, ctypes.c_int32, vp, vp, vp, vp, ctypes.c_int32]
    lib.rs3_forward_nr.restype = ctypes.c_int32
    lib.rs3_forward_nr.argtypes = [vp, ctypes.c_int32, vp, vp, ctypes.c_int32, ctypes.c_double, vp, vp, vp, vp]


def load_library(path: Path | None = None):
    global _lib
    if _lib is None:
        _lib = open_library(LIBRARY_PATH if path is None else path, "3-RPS/3-RRS direct kinematics library",
                            RS3LibraryError, _declare)
    return _lib


def available() -> bool:
    """Whether the library is built and loads (`forward_all`'s default form depends on it)."""
    return host_library.available(sys.modules[__name__], RS3LibraryError)


def pack_geometry(base_joints_mm, radial, d2, platform_frame, platform_joints_mm) -> np.ndarray:
    """The (42,) geometry block of rs3_dk.h: a_i, e_i (row per leg), |p_i − p_j|², the
    platform joints' triangle frame (3, 3), their centroid (3,) and the joints p_i (3, 3)."""
    p = np.asarray(platform_joints_mm, dtype=float)
    return np.ascontiguousarray(np.concatenate([np.ravel(v) for v in (base_joints_mm, radial, d2, platform_frame,
                                                                       p.mean(axis=0), p)]), dtype=float)


def solve(geom: np.ndarray, lengths_mm: np.ndarray, grid: int):
    """(θ (n, 3) rad sorted by θ1, θ2, θ3; residual (n,) mm; pose (n, 6) mm, rad) of every
    real solution, or None when more candidates converged than MAX_CONVERGED (the caller then
    takes the reference). Buffers are allocated per call, so threads never share them."""
    lib = load_library()
    if geom.shape != (GEOM_DOUBLES,):
        raise ValueError(f"rs3 C form: geometry block of {geom.shape} values, expected ({GEOM_DOUBLES},)")
    L = np.ascontiguousarray(lengths_mm, dtype=float)
    scratch = np.empty(lib.rs3_scratch_doubles(grid))
    theta = np.empty((MAX_CONVERGED, 3))
    err = np.empty(MAX_CONVERGED)
    pose = np.empty((MAX_CONVERGED, 6))
    n = lib.rs3_forward_all(geom.ctypes.data, L.ctypes.data, grid, scratch.ctypes.data, theta.ctypes.data,
                            err.ctypes.data, pose.ctypes.data, MAX_CONVERGED)
    if n < 0:
        return None
    return theta[:n].copy(), err[:n].copy(), pose[:n].copy()


def solve_nr(geom: np.ndarray, lengths_mm: np.ndarray, guess: np.ndarray, iterations: int, tol_mm: float):
    """Newton-Raphson for a batch: lengths (n, 3) mm, warm starts (n, 6); (pose (n, 6), residual
    (n,) mm, flags (n,) NR_*, steps (n,)), as the reference's forward_nr computes them."""
    lib = load_library()
    if geom.shape != (GEOM_DOUBLES,):
        raise ValueError(f"rs3 C form: geometry block of {geom.shape} values, expected ({GEOM_DOUBLES},)")
    L = np.ascontiguousarray(lengths_mm, dtype=float).reshape(-1, 3)
    g = np.ascontiguousarray(guess, dtype=float).reshape(-1, 6)
    n = len(L)
    if len(g) != n or n >= 2 ** 31:
        raise ValueError(f"rs3 C form: {n} lengths beside {len(g)} warm starts")
    pose, err = np.empty((n, 6)), np.empty(n)
    flags, steps = np.empty(n, dtype=np.int32), np.empty(n, dtype=np.int32)
    lib.rs3_forward_nr(geom.ctypes.data, n, L.ctypes.data, g.ctypes.data, int(iterations), float(tol_mm),
                       pose.ctypes.data, err.ctypes.data, flags.ctypes.data, steps.ctypes.data)
    return pose, err, flags, steps
