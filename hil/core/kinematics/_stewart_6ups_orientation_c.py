"""The 6-UPS multi-set orientation DK's C fast form: firmware_proto/orientation6/orientation6.c
through ctypes.

The reference is `_stewart_6ups_orientation.orientation_sets_float` (itself equal to one
`_orientation_terms` call per leg set); the C code takes the same steps in the same order of
operations, with the same libm, so its floats are the Python form's (tested equal). A
`SetsC(geom_floats)` packs one geometry's constants once (`for_geometry` keeps one per geometry and
thread, outside the kind's frozen, picklable object); each call then costs one C call and
the copies of 14 angles in and 8 numbers per set out. The library is built by `make build`
(make -C firmware_proto/orientation6); `available()` says whether it is, and the kind falls back
to the Python form when it is not. Private to the 6ups kind.
"""

from __future__ import annotations

import ctypes
import sys
import threading
from pathlib import Path

from hil.core import host_library
from hil.core.host_library import library_path, open_library
from hil.core.kinematics.interface import DK_AMBIGUOUS, DK_INCONSISTENT, DK_INVALID_INPUT, DK_SINGULAR

LIBRARY_PATH = library_path("orientation6", "liborientation6.so")
MAX_SETS = 16  # orientation6.h's O6_MAX_SETS


class OrientationLibraryError(RuntimeError):
    """liborientation6.so is missing, does not load or disagrees with the Python constants (a
    build problem, not a user's input)."""


_lib = None
_missing = None  # the reason the library is unavailable, once tried


def _declare(lib) -> None:
    vp = ctypes.c_void_p
    lib.o6_sets.restype = ctypes.c_int32
    lib.o6_sets.argtypes = [vp, vp, ctypes.c_int32, vp, vp, vp, ctypes.c_double, ctypes.c_double, vp, vp, vp, vp]
    lib.o6_status_bits.restype = ctypes.c_int32
    lib.o6_status_bits.argtypes = []


def load_library(path: Path | None = None):
    global _lib
    if _lib is None:
        path = LIBRARY_PATH if path is None else path
        lib = open_library(path, "orientation DK library", OrientationLibraryError, _declare)
        want = DK_SINGULAR | DK_INVALID_INPUT << 8 | DK_INCONSISTENT << 16 | DK_AMBIGUOUS << 24
        if lib.o6_status_bits() != want:
            raise OrientationLibraryError(f"{path}: status bits {lib.o6_status_bits():#x} are not the DK_* "
                                          f"bits {want:#x}; rebuild it (make -C {path.parent})")
        _lib = lib
    return _lib


def available() -> bool:
    """Whether the library is built and loads (the kind's default form depends on it)."""
    return host_library.available(sys.modules[__name__], OrientationLibraryError)


class SetsC:
    """`orientation_sets_float` for one geometry through the C library."""

    def __init__(self, geom_floats):
        self._fn = load_library().o6_sets
        base, plat, frames = geom_floats
        flat = [v for row in base for v in row] + [v for row in plat for v in row] + [v for f in frames for v in f]
        self._geom = (ctypes.c_double * len(flat))(*flat)
        self._cols = (ctypes.c_double * 14)()
        self._yaw = (ctypes.c_double * MAX_SETS)()
        self._pose = (ctypes.c_double * (6 * MAX_SETS))()
        self._res = (ctypes.c_double * MAX_SETS)()
        self._status = (ctypes.c_int32 * MAX_SETS)()
        self._lim = (ctypes.c_double * 12)()
        self._lim_key = None
        self._sets_key, self._sizes, self._legs = None, None, None
        self._addr = [ctypes.addressof(b) for b in (self._geom, self._cols, self._yaw, self._pose, self._res,
                                                     self._status, self._lim)]

    def __call__(self, cols, leg_sets, yaw_guesses, inconsistent_mm, ambiguity_mm, limits):
        n = len(leg_sets)
        if n > MAX_SETS:
            raise ValueError(f"orientation DK, C form: at most {MAX_SETS} leg sets per call, got {n}")
        if leg_sets != self._sets_key:
            self._sizes = (ctypes.c_int32 * max(n, 1))(*[len(s) for s in leg_sets])
            flat = [k for s in leg_sets for k in s]
            self._legs = (ctypes.c_int32 * max(len(flat), 1))(*flat)
            self._sets_key = list(leg_sets)
        lim = None
        if limits is not None:
            if limits != self._lim_key:
                self._lim[:] = [v for pair in limits for v in pair]
                self._lim_key = limits
            lim = self._addr[6]
        self._cols[:] = cols
        self._yaw[:n] = yaw_guesses
        geom, colp, yaw, pose, res, status = self._addr[:6]
        if self._fn(geom, colp, n, ctypes.addressof(self._sizes), ctypes.addressof(self._legs), yaw,
                    inconsistent_mm, ambiguity_mm, lim, pose, res, status) != 0:
            raise ValueError(f"orientation DK, C form: refused the leg sets {leg_sets}")
        p, r, s = self._pose[:6 * n], self._res[:n], self._status[:n]
        return [(tuple(p[6 * i:6 * i + 6]), r[i], s[i]) for i in range(n)]


# One `SetsC` per geometry and thread: its buffers are written before and read after each C
# call, so two threads (a live session and a replay in one process) must not share them.
_per_thread = threading.local()


def for_geometry(geom_floats) -> SetsC:
    """This thread's `SetsC` of a geometry (its `_floats`), built on first use."""
    cache = getattr(_per_thread, "sets", None)
    if cache is None:
        cache = _per_thread.sets = {}
    sets = cache.get(geom_floats)
    if sets is None:
        sets = cache[geom_floats] = SetsC(geom_floats)
    return sets
