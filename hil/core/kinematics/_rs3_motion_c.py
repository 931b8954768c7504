"""The 3-RPS / 3-RRS motion on the constraint and force model's C fast form:
firmware_proto/rs3motion/rs3_motion.c through ctypes.

The references: `hil.devices.emulator.plant_dynamics.coupled_pose_derivatives` and
`affine_forces` (over `_rs3`'s complete_motion, tangent map and length Jacobian, and
`_rs3_dynamics.FastDynamicsRS.actuator_forces_fast`), and `_rs3.ThreeLegRS.leg_motion` with the
platform's rates. The C code takes the same terms in the same order (tested equal,
tests/emulator/test_rs3_motion_fast.py); the kinds' own hooks (`_leg_chain`,
`_actuator_per_length`) are evaluated here in Python and packed for it. The library is built by
`make build` (make -C firmware_proto/rs3motion); `available()` says whether it is, and the
callers take the references when it is not. Private to the 3-RPS / 3-RRS kinds.
"""

from __future__ import annotations

import ctypes
import sys
from pathlib import Path

import numpy as np

from hil.core import host_library
from hil.core.host_library import library_path, open_library

LIBRARY_PATH = library_path("rs3motion", "librs3motion.so")
GEOM_DOUBLES = 37  # rs3_motion.h's RS3M_GEOM_DOUBLES
CHAIN_MAX = 4  # RS3M_CHAIN_MAX
CHAIN_DOUBLES = 2 + CHAIN_MAX * 9 + CHAIN_MAX * (4 + CHAIN_MAX * 10)
UNASSEMBLED = 2  # RS3M_UNASSEMBLED


class RS3MotionLibraryError(RuntimeError):
    """librs3motion.so is missing or does not load (a build problem, not a user's input)."""


_lib = None
_missing = None  # the reason the library is unavailable, once tried


def _declare(lib) -> None:
    vp, i32, dbl = ctypes.c_void_p, ctypes.c_int32, ctypes.c_double
    lib.rs3m_pose_derivatives.restype = i32
    lib.rs3m_pose_derivatives.argtypes = [vp, i32, vp, vp, vp, dbl, vp, vp]
    lib.rs3m_triangle_angles.restype = None
    lib.rs3m_triangle_angles.argtypes = [i32, vp, vp, i32] + [vp] * 6
    lib.rs3m_leg_angles.restype = None
    lib.rs3m_leg_angles.argtypes = [vp, i32, vp, vp, vp]
    lib.rs3m_leg_motion.restype = None
    lib.rs3m_leg_motion.argtypes = [vp, i32, vp, vp, vp] + [vp] * 9
    lib.rs3m_bodies.restype = None
    lib.rs3m_bodies.argtypes = [vp, i32, i32] + [vp] * 10
    lib.rs3m_independent_lengths.restype = i32
    lib.rs3m_independent_lengths.argtypes = [vp, vp, vp]
    lib.rs3m_affine_forces.restype = i32
    lib.rs3m_affine_forces.argtypes = [vp, vp, dbl, vp, vp, vp, vp, dbl, vp, vp]
    lib.rs3m_actuator_forces.restype = i32
    lib.rs3m_actuator_forces.argtypes = [vp, vp, dbl, vp, vp, i32, vp, vp, vp, vp]


def load_library(path: Path | None = None):
    global _lib
    if _lib is None:
        _lib = open_library(LIBRARY_PATH if path is None else path, "3-RPS/3-RRS constrained motion library",
                            RS3MotionLibraryError, _declare)
    return _lib


def available() -> bool:
    """Whether the library is built and loads (the fast forms' callers depend on it)."""
    return host_library.available(sys.modules[__name__], RS3MotionLibraryError)


def pack_geometry(base_joints_mm, platform_joints_mm, axes, radial, char_mm: float) -> np.ndarray:
    """The (37,) geometry block of rs3_motion.h: a_i, p_i, t_i, e_i (row per leg), R1."""
    block = np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in (base_joints_mm, platform_joints_mm, axes,
                                                                           radial)] + [[float(char_mm)]])
    return np.ascontiguousarray(block, dtype=float)


def _rows(values, n: int, width: int) -> np.ndarray:
    """`values` as a C-contiguous float (n, width) array (a copy only where it is not one)."""
    values = np.asarray(values, dtype=float)
    if values.shape != (n, width):
        values = np.broadcast_to(values.reshape(-1, width) if values.size == n * width else values, (n, width))
    return np.ascontiguousarray(values)


def pose_derivatives(geom, pose, ldot, lddot, step_s: float):
    """(pose_dot, pose_ddot) (n, 6) of assembled poses (n, 6) from the lengths' rates and
    accelerations (n, 3), or None where a sample's system is singular (the caller then takes
    the reference, which says so as it always has)."""
    lib = load_library()
    pose = np.ascontiguousarray(pose, dtype=float).reshape(-1, 6)
    n = len(pose)
    ld, ldd = _rows(ldot, n, 3), _rows(lddot, n, 3)
    pd, pdd = np.empty((n, 6)), np.empty((n, 6))
    bad = lib.rs3m_pose_derivatives(geom.ctypes.data, n, pose.ctypes.data, ld.ctypes.data, ldd.ctypes.data,
                                    float(step_s), pd.ctypes.data, pdd.ctypes.data)
    return None if bad else (pd, pdd)


def leg_motion(geom, pose, pose_dot, pose_ddot):
    """((θ, θ', θ''), (L, L', L''), R, ω, α) of poses and their derivatives (..., 6): each leg
    value (..., 3), R (..., 3, 3), ω and α (..., 3) in the base frame."""
    lib = load_library()
    shape = np.shape(pose)[:-1]
    pose = np.ascontiguousarray(pose, dtype=float).reshape(-1, 6)
    n = len(pose)
    pd, pdd = _rows(pose_dot, n, 6), _rows(pose_ddot, n, 6)
    # one buffer: the six leg quantities (n, 3) each, R (n, 9), ω and α (n, 3)
    out = np.empty((6 * 3 + 9 + 3 + 3) * n)
    base, step = out.ctypes.data, 3 * n * 8
    lib.rs3m_leg_motion(geom.ctypes.data, n, pose.ctypes.data, pd.ctypes.data, pdd.ctypes.data,
                        base, base + step, base + 2 * step, base + 3 * step, base + 4 * step, base + 5 * step,
                        base + 6 * step, base + 9 * step, base + 10 * step)
    legs = out[:18 * n].reshape((6,) + shape + (3,))
    return ((legs[0], legs[1], legs[2]), (legs[3], legs[4], legs[5]), out[18 * n:27 * n].reshape(shape + (3, 3)),
            out[27 * n:30 * n].reshape(shape + (3,)), out[30 * n:].reshape(shape + (3,)))


def leg_angles(geom, pose):
    """(θ, L) (..., 3) of poses (..., 6): the legs' angles (rad) and equivalent lengths (mm)."""
    lib = load_library()
    shape = np.shape(pose)[:-1]
    pose = np.ascontiguousarray(pose, dtype=float).reshape(-1, 6)
    n = len(pose)
    out = np.empty((2,) + shape + (3,))
    lib.rs3m_leg_angles(geom.ctypes.data, n, pose.ctypes.data, out.ctypes.data, out.ctypes.data + 3 * n * 8)
    return out[0], out[1]


def bodies(geom, body_legs: np.ndarray, angle, rate, accel, rot, omega, alpha):
    """(rotations (..., n_bodies + 1, 3, 3), ω, α (..., n_bodies + 1, 3)): the leg bodies of
    legs `body_legs` (int32) at their angles, rates and accelerations about the legs' axes
    (..., n_bodies), then the platform's (R (..., 3, 3), ω, α (..., 3))."""
    lib = load_library()
    angle = np.ascontiguousarray(angle, dtype=float)
    shape, nb = angle.shape[:-1], angle.shape[-1]
    n = angle.size // nb
    rate, accel = _rows(rate, n, nb), _rows(accel, n, nb)
    rot, omega, alpha = np.ascontiguousarray(rot, dtype=float), np.ascontiguousarray(omega, dtype=float), \
        np.ascontiguousarray(alpha, dtype=float)
    out_r, out_w, out_a = np.empty(shape + (nb + 1, 3, 3)), np.empty(shape + (nb + 1, 3)), np.empty(shape + (nb + 1, 3))
    lib.rs3m_bodies(geom.ctypes.data, n, nb, body_legs.ctypes.data, angle.ctypes.data, rate.ctypes.data,
                    accel.ctypes.data, rot.ctypes.data, omega.ctypes.data, alpha.ctypes.data, out_r.ctypes.data,
                    out_w.ctypes.data, out_a.ctypes.data)
    return out_r, out_w, out_a


def triangle_angles(a, b, L, L_d, L_dd):
    """(angle, rate, accel) (n_pairs, ...) of eq. (1)'s triangle for the side pairs `a`, `b`
    (n_pairs,) mm at the equivalent legs' lengths, rates and accelerations L, L', L'' (...)."""
    lib = load_library()
    a, b = np.ascontiguousarray(a, dtype=float), np.ascontiguousarray(b, dtype=float)
    L = np.ascontiguousarray(L, dtype=float)
    n = L.size
    L_d, L_dd = (np.ascontiguousarray(v if np.shape(v) == L.shape else np.broadcast_to(v, L.shape), dtype=float)
                 for v in (L_d, L_dd))
    out = np.empty((3, len(a)) + L.shape)
    base, step = out.ctypes.data, len(a) * n * 8
    lib.rs3m_triangle_angles(len(a), a.ctypes.data, b.ctypes.data, n, L.ctypes.data, L_d.ctypes.data,
                             L_dd.ctypes.data, base, base + step, base + 2 * step)
    return out[0], out[1], out[2]


def independent_lengths(geom, s):
    """The equivalent leg lengths (3,) m of the pose completed from (z mm, roll, pitch rad), or
    None where it does not assemble."""
    lib = load_library()
    s = np.ascontiguousarray(s, dtype=float)
    out = np.empty(3)
    status = lib.rs3m_independent_lengths(geom.ctypes.data, s.ctypes.data, out.ctypes.data)
    return None if status else out


def pack_chain(chain) -> np.ndarray:
    """rs3_motion.h's chain block from a kind's `_leg_chain` at one set of lengths: (angle
    terms [(β, β', β'')], bodies [(mass, inertia, k_body, [(k, r, r', r'')])]), each per-leg
    value a scalar or (3,)."""
    angles, bodies = chain
    if len(angles) > CHAIN_MAX or len(bodies) > CHAIN_MAX or any(len(b[3]) > CHAIN_MAX for b in bodies):
        raise ValueError(f"rs3 C form: a leg chain of more than {CHAIN_MAX} angle terms, bodies or terms per body")

    def legs(v):
        return list(np.broadcast_to(np.asarray(v, dtype=float), (3,)))
    out = [float(len(angles))]
    for beta, b1, b2 in angles:
        out += legs(beta) + legs(b1) + legs(b2)
    out.append(float(len(bodies)))
    for mass, inertia, k_body, terms in bodies:
        out += [float(mass), float(inertia), float(k_body), float(len(terms))]
        for k, r, r1, r2 in terms:
            out += [float(k)] + legs(r) + legs(r1) + legs(r2)
    block = np.zeros(CHAIN_DOUBLES)
    block[:len(out)] = out
    return block


def affine_forces(geom, chain, mass_kg: float, per_m, gravity, pose, pose_dot, step_s: float):
    """(A (3, 3), b (3,)) with F = A L̈ + b at one assembled pose (6,) and its rate, or None
    where it does not assemble or a system is singular."""
    lib = load_library()
    per_m = np.ascontiguousarray(per_m, dtype=float)
    g = np.ascontiguousarray(gravity, dtype=float)
    pose = np.ascontiguousarray(pose, dtype=float)
    pd = np.ascontiguousarray(pose_dot, dtype=float)
    A, b = np.empty((3, 3)), np.empty(3)
    status = lib.rs3m_affine_forces(geom.ctypes.data, chain.ctypes.data, float(mass_kg), per_m.ctypes.data,
                                    g.ctypes.data, pose.ctypes.data, pd.ctypes.data, float(step_s), A.ctypes.data,
                                    b.ctypes.data)
    return None if status else (A, b)


def actuator_forces(geom, chain, mass_kg: float, per_m, gravity, s, s_dot, s_ddot) -> np.ndarray:
    """Forces / torques (n, 3) of rows (n, 3) sharing one chain (NaN where unassembled)."""
    lib = load_library()
    s = np.ascontiguousarray(s, dtype=float).reshape(-1, 3)
    n = len(s)
    sd, sdd = _rows(np.reshape(s_dot, (-1, 3)), n, 3), _rows(np.reshape(s_ddot, (-1, 3)), n, 3)
    per_m = np.ascontiguousarray(per_m, dtype=float)
    g = np.ascontiguousarray(gravity, dtype=float)
    out = np.empty((n, 3))
    lib.rs3m_actuator_forces(geom.ctypes.data, chain.ctypes.data, float(mass_kg), per_m.ctypes.data, g.ctypes.data,
                             n, s.ctypes.data, sd.ctypes.data, sdd.ctypes.data, out.ctypes.data)
    return out
