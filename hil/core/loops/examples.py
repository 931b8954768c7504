"""Mechanisms with closed-form kinematics written as loop descriptions: the checks of the loop
solver against the dedicated kinds, and the loop benchmark's workload."""

from __future__ import annotations

import numpy as np

from hil.core.loops.closure import elementary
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


def frame_slots(origin, rotation) -> dict:
    """Sheth–Uicker parameters (a, α, b, β, c, γ; mm, rad) of the frame with this origin (3,)
    and rotation (3, 3): R = Rx(α)·Ry(β)·Rz(γ) (XYZ angles, β in [−90°, 90°]), then the origin
    a·x + b·Rx(α)·y + c·Rx(α)·Ry(β)·z solved for (a, b, c)."""
    r = np.asarray(rotation, dtype=float)
    beta = float(np.arcsin(np.clip(r[0, 2], -1.0, 1.0)))
    alpha = float(np.arctan2(-r[1, 2], r[2, 2]))
    gamma = float(np.arctan2(-r[0, 1], r[0, 0]))
    rx = elementary("alpha", alpha)[:3, :3]
    ry = elementary("beta", beta)[:3, :3]
    basis = np.column_stack([[1.0, 0.0, 0.0], rx[:, 1], (rx @ ry)[:, 2]])
    a, b, c = np.linalg.solve(basis, np.asarray(origin, dtype=float))
    return {"a": float(a), "alpha": alpha, "b": float(b), "beta": beta, "c": float(c), "gamma": gamma}


def rps3_description(base_mm, platform_mm, legs) -> dict:
    """The 3-RPS (dynamics-3rps-3rrs, Fig. 1) as loops: per leg a revolute A_i at the base about
    the tangential axis t_i, a prismatic P_i along the leg and a spherical B_i at the platform.
    Link lower_i's reference frame at A_i has z along t_i and x along the leg at θ = 0 (straight
    up), so the revolute's γ is the leg angle θ_i towards the outward radial e_i = t_i × z; the
    spherical's Cardan angles start at the upper link's frame. `legs`: (θ_i, L_i, (α, β, γ)_i)."""
    links = {"base": {}, "platform": {}}
    pairs = []
    ez = np.array([0.0, 0.0, 1.0])
    for i in range(3):
        leg = i + 1
        a = np.asarray(base_mm[i], dtype=float)
        t = np.array([-a[1], a[0], 0.0]) / np.hypot(a[0], a[1])
        e = np.cross(t, ez)
        # columns: x up (the leg at θ = 0), y = z × x, z = t; γ about t turns x from up towards e
        rot = np.column_stack([ez, np.cross(t, ez), t])
        assert np.allclose(rot[:, 1], e)
        links["base"][f"A{leg}"] = frame_slots(a, rot)
        # the platform joint's frame turned like the base joint's, so the spherical pair's Cardan
        # angles start near zero (β = ±90° is their singularity)
        links["platform"][f"B{leg}"] = frame_slots(platform_mm[i], rot)
        links[f"lower{leg}"] = {"A": {}, "P": {"beta": QUARTER}}
        links[f"upper{leg}"] = {"P": {}, "B": {"beta": -QUARTER}}
        theta, length, sph = legs[i]
        pairs += [
            {"name": f"A{leg}", "type": "revolute", "between": [f"base.A{leg}", f"lower{leg}.A"],
             "initial": {"gamma": float(theta)}},
            {"name": f"P{leg}", "type": "prismatic", "between": [f"lower{leg}.P", f"upper{leg}.P"],
             "initial": {"c": float(length)}},
            {"name": f"B{leg}", "type": "spherical", "between": [f"upper{leg}.B", f"platform.B{leg}"],
             "initial": dict(zip(("alpha", "beta", "gamma"), map(float, sph)))},
        ]
    circuits = [["A1", "P1", "B1", "B2", "P2", "A2"], ["A1", "P1", "B1", "B3", "P3", "A3"]]
    return {"links": links, "pairs": pairs, "circuits": circuits, "actuated": ["P1", "P2", "P3"],
            "base": "base", "platform": "platform"}


_KEYS = {"a": "a_mm", "alpha": "alpha_deg", "b": "b_mm", "beta": "beta_deg", "c": "c_mm", "gamma": "gamma_deg"}


def _number(slot: str, value: float) -> str:
    # 12 decimals: a thousandth of a nanometre, and sums such as 199.99999999999997 print as 200
    v = round(float(np.degrees(value) if slot in ("alpha", "beta", "gamma") else value), 12) + 0.0
    return f"{v:.15g}"


def _inline(slots: dict) -> str:
    items = [f"{_KEYS[k]} = {_number(k, v)}" for k, v in slots.items() if _number(k, v) != "0"]
    return "{ " + ", ".join(items) + " }" if items else "{}"


def mechanism_toml(description: dict, kind: str, pose_form: str, *, legs: int = 3,
                   length_scale_mm: float = 100.0) -> str:
    """A loop description as a loop file's [mechanism] table text (rigs/README.md, "Loop files"),
    `kind` the loop kind's registered name, with lower1..lower{legs} as the leg bodies and the
    joints A_i / B_i as the legs' ends."""
    out = ["[mechanism]", f'kind = "{kind}"', f'pose = "{pose_form}"', f"length_scale_mm = {length_scale_mm:g}",
           "circuits = [" + ", ".join("[" + ", ".join(f'"{p}"' for p in c) + "]" for c in description["circuits"]) + "]",
           "actuated = [" + ", ".join(f'"{a}"' for a in description["actuated"]) + "]",
           "base_joints = [" + ", ".join(f'"base.A{k + 1}"' for k in range(legs)) + "]",
           "platform_joints = [" + ", ".join(f'"platform.B{k + 1}"' for k in range(legs)) + "]", ""]
    for link, elements in description["links"].items():
        out.append(f"[mechanism.links.{link}]")
        out += [f"{el} = {_inline(s)}" for el, s in elements.items()]
        out.append("")
    for p in description["pairs"]:
        out += ["[[mechanism.pairs]]", f'name = "{p["name"]}"', f'type = "{p["type"]}"',
                "between = [" + ", ".join(f'"{b}"' for b in p["between"]) + "]"]
        consts = {k: v for k, v in p.items() if k in _KEYS}
        out += [f"{_KEYS[k]} = {_number(k, v)}" for k, v in consts.items()]
        if p.get("initial"):
            out.append(f"initial = {_inline(p['initial'])}")
        out.append("")
    for k in range(legs):
        out += ["[[mechanism.bodies]]", f'name = "leg{k + 1}"', f'link = "lower{k + 1}"', ""]
    return "\n".join(out)
