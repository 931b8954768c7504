"""Mechanisms with closed-form kinematics written as loop descriptions: the checks of the loop
solver against the dedicated kinds, and the loop benchmark's workload."""

from __future__ import annotations

import numpy as np

from hil.core.loops.model import compile_loops

QUARTER = np.pi / 2


def rpr3_description(base_mm, platform_mm, guess=None) -> dict:
    """Links base, lower_i (cylinder, z along the leg at its P element), upper_i, platform;
    pairs A_i (revolute at the base), P_i (prismatic along the leg), B_i (revolute at the platform).
    `guess`: initial (theta_i, rho_i, phi_i) per leg."""
    links = {"base": {f"A{i + 1}": {"a": float(x), "b": float(y)} for i, (x, y) in enumerate(base_mm)},
             "platform": {f"B{i + 1}": {"a": float(x), "b": float(y)} for i, (x, y) in enumerate(platform_mm)}}
    pairs = []
    for i in range(3):
        leg = i + 1
        links[f"lower{leg}"] = {"A": {}, "P": {"beta": QUARTER}}
        links[f"upper{leg}"] = {"P": {}, "B": {"beta": -QUARTER}}
        theta, rho, phi = guess[i] if guess is not None else (0.0, 200.0, 0.0)
        pairs += [
            {"name": f"A{leg}", "type": "revolute", "between": [f"base.A{leg}", f"lower{leg}.A"],
             "initial": {"gamma": theta}},
            {"name": f"P{leg}", "type": "prismatic", "between": [f"lower{leg}.P", f"upper{leg}.P"],
             "initial": {"c": rho}},
            {"name": f"B{leg}", "type": "revolute", "between": [f"upper{leg}.B", f"platform.B{leg}"],
             "initial": {"gamma": phi}},
        ]
    circuits = [["A1", "P1", "B1", "B2", "P2", "A2"], ["A1", "P1", "B1", "B3", "P3", "A3"]]
    return {"links": links, "pairs": pairs, "circuits": circuits, "actuated": ["P1", "P2", "P3"],
            "base": "base", "platform": "platform"}


def leg_guess(base_mm, platform_mm, pose) -> list[tuple[float, float, float]]:
    """The exact pair variables (theta_i, rho_i, phi_i) of a planar 3-RPR pose (x, y mm, gamma rad),
    by plane geometry, independent of the loop solver."""
    x, y, g = pose
    base = np.asarray(base_mm, dtype=float)
    plat = np.asarray(platform_mm, dtype=float)
    out = []
    for i in range(3):
        c, s = np.cos(g), np.sin(g)
        b = np.array([x + c * plat[i, 0] - s * plat[i, 1], y + s * plat[i, 0] + c * plat[i, 1]])
        d = b - base[i]
        theta = np.arctan2(d[1], d[0])
        out.append((theta, float(np.hypot(*d)), g - theta))
    return out


def rpr3_model(base_mm, platform_mm, pose):
    """The compiled planar 3-RPR loops, assembled at `pose`."""
    return compile_loops(**rpr3_description(base_mm, platform_mm, leg_guess(base_mm, platform_mm, pose)))
