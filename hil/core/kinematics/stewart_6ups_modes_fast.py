"""The 6-UPS homotopy's path tracker, fast form: firmware_proto/homotopy/path_tracker.c through
ctypes.

The reference is `_track` (with its end game `_newton_at_end`) and the Newton polishes in
stewart_6ups_homotopy.py and stewart_6ups_modes.py; this runs the same predictor-corrector,
step rule, stall rule, end game and Newton steps in C99, each path on its own adaptive step (the
reference steps all 40 together, so there every path pays the slowest one's iterations in numpy
calls). It takes and returns plain arrays, so those modules offer both forms behind one name
(`forward_all(..., form=)`) and test them equal. The library is built by `make build`
(make -C firmware_proto/homotopy).
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from hil.core.host_library import library_path, open_library

LIBRARY_PATH = library_path("homotopy", "libhomotopy.so")

# path_tracker.h's sizes, which fix the layout of ht_segment
N, ROWS_E, ROWS_G = 8, 120, 48


class HomotopyLibraryError(RuntimeError):
    """libhomotopy.so is missing or does not load (a build problem, not a user's input)."""


class _Options(ctypes.Structure):
    _fields_ = [("max_step", ctypes.c_double), ("tol", ctypes.c_double), ("detour", ctypes.c_double),
                ("max_iterations", ctypes.c_int32)]


_lib = None


def _declare(lib) -> None:
    vp = ctypes.c_void_p
    lib.ht_track.restype = None
    lib.ht_track.argtypes = [vp, ctypes.c_int32, vp, ctypes.POINTER(_Options), vp, vp, vp]
    lib.ht_newton.restype = None
    lib.ht_newton.argtypes = [vp, ctypes.c_int32, vp, ctypes.c_int32, ctypes.c_double, ctypes.c_int32, vp]
    lib.ht_system.restype = None
    lib.ht_system.argtypes = [vp, vp, ctypes.c_double, ctypes.c_double, vp, vp, vp]


def load_library(path: Path | None = None):
    global _lib
    if _lib is None:
        _lib = open_library(LIBRARY_PATH if path is None else path, "homotopy path tracker", HomotopyLibraryError,
                            _declare)
    return _lib


def available() -> bool:
    """Whether the library is built and loads (the callers' default form depends on it)."""
    try:
        load_library()
    except HomotopyLibraryError:
        return False
    return True


def pack_segment(on_e: np.ndarray, on_g: np.ndarray, chart: np.ndarray) -> np.ndarray:
    """ht_segment's bytes: on_e (120, 4) and on_g (48, 4) transposed, chart (8,), complex128
    back to back (C99's double complex is two doubles, the same layout)."""
    if on_e.shape != (ROWS_E, 4) or on_g.shape != (ROWS_G, 4) or np.shape(chart) != (N,):
        raise ValueError(f"homotopy segment of shapes {on_e.shape}, {on_g.shape}, {np.shape(chart)}: the C tracker "
                         f"takes ({ROWS_E}, 4), ({ROWS_G}, 4), ({N},)")
    return np.concatenate([np.ravel(on_e.T), np.ravel(on_g.T), np.ravel(chart)]).astype(np.complex128)


def track(segment: np.ndarray, x0: np.ndarray, *, max_step: float, tol: float, max_iterations: int,
          detour: float = 0.0):
    """Tracks paths from x0 (n, 8) along `segment` (`pack_segment`): the endpoints (n, 8)
    (or the last points reached), done (n,) bool, accepted steps (n,), the last t (n,)."""
    lib = load_library()
    x = np.array(x0, dtype=np.complex128, order="C")
    if x.ndim != 2 or x.shape[1] != N:
        raise ValueError(f"homotopy start points of shape {x.shape}: the C tracker takes (n, {N})")
    n = len(x)
    done = np.zeros(n, dtype=np.uint8)
    steps = np.zeros(n, dtype=np.int32)
    t_end = np.zeros(n)
    opt = _Options(max_step, tol, detour, max_iterations)
    lib.ht_track(segment.ctypes.data, n, x.ctypes.data, ctypes.byref(opt), done.ctypes.data, steps.ctypes.data,
                 t_end.ctypes.data)
    return x, done.astype(bool), steps.astype(np.int64), t_end


def newton(segment: np.ndarray, x: np.ndarray, iterations: int, *, t: float = 1.0, unit_e: bool = False):
    """Newton at parameter t on points x (n, 8), with the chart's equation or (`unit_e`) e·e = 1:
    the points and each one's last Jacobian (n, 8, 8)."""
    lib = load_library()
    x = np.array(x, dtype=np.complex128, order="C")
    J = np.zeros((len(x), N, N), dtype=np.complex128)
    lib.ht_newton(segment.ctypes.data, len(x), x.ctypes.data, iterations, t, int(unit_e), J.ctypes.data)
    return x, J


def system(segment: np.ndarray, x: np.ndarray, t: complex):
    """F (8,), J (8, 8), dF/dt (8,) at one point x (8,) and parameter t: the C evaluation, for
    the tests that hold it equal to the reference's `_system`."""
    lib = load_library()
    x = np.ascontiguousarray(x, dtype=np.complex128)
    F, J, Ft = np.zeros(N, complex), np.zeros((N, N), complex), np.zeros(N, complex)
    lib.ht_system(segment.ctypes.data, x.ctypes.data, float(np.real(t)), float(np.imag(t)), F.ctypes.data,
                  J.ctypes.data, Ft.ctypes.data)
    return F, J, Ft
