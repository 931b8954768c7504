"""The loop-closure solver's fast form: firmware_proto/loops/loop_solver.c through ctypes.

The reference is `hil.core.loops.closure.solve`; this runs the same iteration in C99 (the code
the firmware builds), tested equal to it. The one difference is the linear algebra of eq. (12):
the normal equations by Cholesky here, an SVD there, which give the same step at full rank; at
a rank-deficient step this one stops and flags SINGULAR where the reference takes the
minimum-norm step and flags it at the end.

`FastLoops(model)` packs a `LoopModel`'s chains once; `direct` and `inverse` then cost one C
call each. The library is built by `make build` (make -C firmware_proto/loops).
"""

from __future__ import annotations

import ctypes
import threading
from pathlib import Path

import numpy as np

from hil.core.host_library import library_path, open_library
from hil.core.loops.closure import SLOTS, Constraint, SolveResult
from hil.core.loops.model import LoopModel

LIBRARY_PATH = library_path("loops", "libloops.so")

# the C header's sizes (loop_solver.h), which fix the layout of ls_system
MAX_FACTORS, MAX_CONSTRAINTS, MAX_VARS, MAX_UNKNOWNS = 192, 8, 32, 24
STATUS_BAD_SYSTEM = 16


class LoopLibraryError(RuntimeError):
    """libloops.so is missing or does not load (a build problem, not a user's input)."""


class _Factor(ctypes.Structure):
    _fields_ = [("variable", ctypes.c_uint8), ("slot", ctypes.c_uint8), ("var", ctypes.c_int16),
                ("sign", ctypes.c_double), ("m", ctypes.c_double * 12)]


class _System(ctypes.Structure):
    _fields_ = [("n_factors", ctypes.c_uint16), ("n_constraints", ctypes.c_uint8), ("n_vars", ctypes.c_uint8),
                ("first", ctypes.c_uint16 * (MAX_CONSTRAINTS + 1)),
                ("target", (ctypes.c_double * 12) * MAX_CONSTRAINTS),
                ("factors", _Factor * MAX_FACTORS)]


class _Result(ctypes.Structure):
    _fields_ = [("residual", ctypes.c_double), ("iterations", ctypes.c_int32), ("status", ctypes.c_uint32),
                ("rank", ctypes.c_int32), ("pivot_ratio", ctypes.c_double)]


_lib = None


def _declare(lib) -> None:
    dp = ctypes.POINTER(ctypes.c_double)
    lib.ls_solve.restype = None
    lib.ls_solve.argtypes = [ctypes.POINTER(_System), dp, ctypes.POINTER(ctypes.c_uint8), ctypes.c_double,
                             ctypes.c_double, ctypes.c_int32, ctypes.c_double, ctypes.POINTER(_Result)]
    lib.ls_chain_product.restype = None
    lib.ls_chain_product.argtypes = [ctypes.POINTER(_System), ctypes.c_uint8, dp, dp]


def load_library(path: Path | None = None):
    global _lib
    if _lib is None:
        _lib = open_library(LIBRARY_PATH if path is None else path, "loop solver library", LoopLibraryError, _declare)
    return _lib


def _pack(constraints: tuple[Constraint, ...], n_vars: int) -> _System:
    factors = [f for c in constraints for f in c.factors]
    if len(constraints) > MAX_CONSTRAINTS or len(factors) > MAX_FACTORS or n_vars > MAX_VARS:
        raise ValueError(f"loop system too large for the C solver: {len(constraints)} constraints (max "
                         f"{MAX_CONSTRAINTS}), {len(factors)} factors (max {MAX_FACTORS}), {n_vars} variables "
                         f"(max {MAX_VARS})")
    system = _System()
    system.n_constraints, system.n_vars, system.n_factors = len(constraints), n_vars, len(factors)
    at = 0
    for k, con in enumerate(constraints):
        system.first[k] = at
        system.target[k][:] = np.asarray(con.target, dtype=float)[:3].ravel().tolist()
        for f in con.factors:
            cf = system.factors[at]
            if f.constant is None:
                cf.variable, cf.slot, cf.var, cf.sign = 1, SLOTS.index(f.slot), f.variable, f.sign
            else:
                cf.variable = 0
                cf.m[:] = np.asarray(f.constant, dtype=float)[:3].ravel().tolist()
            at += 1
    system.first[len(constraints)] = at
    return system


_LIBRARY_LOCK = threading.Lock()


class FastLoops:
    """A `LoopModel`'s direct and inverse kinematics through the C solver."""

    def __init__(self, model: LoopModel):
        self.model = model
        self._lib = load_library()
        n = len(model.variable_names)
        self._direct = _pack(model.circuits, n)
        passive = model.passive
        self._passive = (ctypes.c_uint8 * n)(*passive.astype(np.uint8).tolist())
        self._all = (ctypes.c_uint8 * n)(*([1] * n))
        if int(passive.sum()) > MAX_UNKNOWNS or n > MAX_UNKNOWNS:
            raise ValueError(f"loop system has {n} variables: the C solver takes at most {MAX_UNKNOWNS} unknowns")
        self._inverse = _pack(model.circuits + (Constraint(model.platform_path, np.eye(4)),), n)
        self._target_index = len(model.circuits)
        # the buffers and pointers of every call, made once: a call's ctypes conversions cost
        # more than the C solve of a warm-started step. They (and the inverse's target) are
        # shared by the threads that solve with one model, and the C solver's work arrays are
        # static (loop_solver.c: no malloc), shared by every model: a call holds the library's
        # one lock (an emulated session solves the plant's tripod in the device thread while
        # the host's estimators solve their own copy of it)
        self._lock = _LIBRARY_LOCK
        self._q = np.empty(n)
        self._out = np.empty(12)
        dp = ctypes.POINTER(ctypes.c_double)
        self._q_ptr, self._out_ptr = self._q.ctypes.data_as(dp), self._out.ctypes.data_as(dp)
        self._result = _Result()
        self._refs = {id(s): ctypes.byref(s) for s in (self._direct, self._inverse)}
        self._result_ref = ctypes.byref(self._result)

    def _run(self, system, q: np.ndarray, unknown, tol: float, max_iterations: int, rank_tol: float,
             target=None) -> SolveResult:
        with self._lock:
            if target is not None:
                self._inverse.target[self._target_index][:] = target
            self._q[:] = q
            self._lib.ls_solve(self._refs[id(system)], self._q_ptr, unknown, self.model.length_scale, tol,
                               max_iterations, rank_tol, self._result_ref)
            q = self._q.copy()
            result = _Result.from_buffer_copy(self._result)
        if result.status & STATUS_BAD_SYSTEM:
            raise ValueError("the C loop solver refused the system (sizes beyond loop_solver.h)")
        # the condition from the last Cholesky's pivots (loop_solver.h): an estimate of the
        # reference's SVD condition, within a factor of a few at full rank
        ratio = float(result.pivot_ratio)
        condition = 1.0 / np.sqrt(ratio) if ratio > 0 else float("inf")
        return SolveResult(q, float(result.residual), int(result.iterations), int(result.status), int(result.rank),
                           condition)

    def direct(self, actuated: np.ndarray, guess_q: np.ndarray, *, tol: float = 1e-10, max_iterations: int = 50,
               rank_tol: float = 1e-9) -> SolveResult:
        q = np.array(guess_q, dtype=float)
        q[self.model.actuated] = actuated
        return self._run(self._direct, q, self._passive, tol, max_iterations, rank_tol)

    def inverse(self, platform: np.ndarray, guess_q: np.ndarray, *, tol: float = 1e-10, max_iterations: int = 50,
                rank_tol: float = 1e-9) -> SolveResult:
        target = np.asarray(platform, dtype=float)[:3].ravel().tolist()
        return self._run(self._inverse, guess_q, self._all, tol, max_iterations, rank_tol, target)

    def platform_rows(self, q: np.ndarray) -> np.ndarray:
        """The top three rows (3×4) of the base-to-platform chain's product at q, in C."""
        with self._lock:
            self._q[:] = q
            self._lib.ls_chain_product(self._refs[id(self._inverse)], self._target_index, self._q_ptr, self._out_ptr)
            return self._out.reshape(3, 4).copy()

    def platform_transform(self, q: np.ndarray) -> np.ndarray:
        """The base-to-platform chain's product at q (4×4): `LoopModel.platform_transform` in C."""
        out = np.eye(4)
        out[:3] = self.platform_rows(q)
        return out
