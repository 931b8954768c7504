"""The 6-UPS Newton-Raphson for one sample, C fast form: firmware_proto/newton6/newton6.c
through ctypes.

The reference is the kind's `forward_nr_float` in plain Python floats (`_nr_system_float`,
`_solve6_float`); the C code takes the same terms, pivots and operations in the same order with
the same libm, so its doubles are that form's (tested equal, tests/kinematics/
test_6ups_newton_c.py). The emulator's plant solves one sample at a time with it, where the
Python form's per-sample cost was a fifth of the 6-UPS device's. The library is built by
`make build` (make -C firmware_proto/newton6); `available()` says whether it is, and the kind
falls back to the Python form when it is not. Private to the 6ups kind.
"""

from __future__ import annotations

import ctypes
import sys
from functools import lru_cache
from pathlib import Path

from hil.core import host_library
from hil.core.host_library import library_path, open_library
from hil.core.kinematics.interface import DK_NOT_CONVERGED, DK_SINGULAR

LIBRARY_PATH = library_path("newton6", "libnewton6.so")
_Doubles6 = ctypes.c_double * 6


class NewtonLibraryError(RuntimeError):
    """libnewton6.so is missing, does not load or disagrees with the Python constants (a build
    problem, not a user's input)."""


_lib = None
_missing = None  # the reason the library is unavailable, once tried


def _declare(lib) -> None:
    vp = ctypes.c_void_p
    lib.n6_forward_nr.restype = ctypes.c_int32
    lib.n6_forward_nr.argtypes = [vp, vp, vp, ctypes.c_int32, ctypes.c_double, ctypes.c_double, ctypes.c_double,
                                  ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int32)]
    lib.n6_status_bits.restype = ctypes.c_int32
    lib.n6_status_bits.argtypes = []


def load_library(path: Path | None = None):
    global _lib
    if _lib is None:
        path = LIBRARY_PATH if path is None else path
        lib = open_library(path, "6-UPS Newton library", NewtonLibraryError, _declare)
        want = DK_NOT_CONVERGED | DK_SINGULAR << 8
        if lib.n6_status_bits() != want:
            raise NewtonLibraryError(f"{path}: status bits {lib.n6_status_bits():#x} are not the DK_* bits "
                                     f"{want:#x}; rebuild it (make -C {path.parent})")
        _lib = lib
    return _lib


def available() -> bool:
    """Whether the library is built and loads (the kind's default form depends on it)."""
    return host_library.available(sys.modules[__name__], NewtonLibraryError)


@lru_cache(maxsize=64)
def _geometry(geom_floats) -> ctypes.Array:
    """newton6.h's geometry block of one kind's floats: base joints, then platform joints."""
    base, plat, _ = geom_floats
    return (ctypes.c_double * 36)(*(v for row in base for v in row), *(v for row in plat for v in row))


def forward_nr(geom_floats, rho, q, iterations: int, tol_mm: float, char_mm: float, pivot_limit: float):
    """(q after the last update (6 floats), largest length error, status bits, steps) for finite,
    positive `rho` (6) and a finite guess `q` (6): `forward_nr_float`'s loop before its final
    checks."""
    lib = _lib if _lib is not None else load_library()
    qc = _Doubles6(*q)
    err, steps = ctypes.c_double(), ctypes.c_int32()
    status = lib.n6_forward_nr(_geometry(geom_floats), _Doubles6(*rho), qc, iterations, tol_mm, char_mm,
                               pivot_limit, ctypes.byref(err), ctypes.byref(steps))
    return list(qc), err.value, status, steps.value
