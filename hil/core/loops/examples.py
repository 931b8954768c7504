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
                   length_scale_mm: float = 100.0, leg_link: str = "lower") -> str:
    """A loop description as a loop file's [mechanism] table text (rigs/README.md, "Loop files"),
    `kind` the loop kind's registered name, with lower1..lower{legs} as the leg bodies and the
    joints A_i / B_i as the legs' ends (`leg_link`: the leg bodies' links are leg_link1..3)."""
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
        out += ["[[mechanism.bodies]]", f'name = "leg{k + 1}"', f'link = "{leg_link}{k + 1}"', ""]
    return "\n".join(out)


def tripod_geometry(l_mm: float, l7_mm: float, s1_mm: float, offset_deg: float) -> dict:
    """The tripod gimbal (tripod-manipulator-kinematics, Fig. 1, eqs. 14-15) in our reading
    (rigs/tripod_gimbal.toml's comment block): per leg a vertical cylindrical pair C_i at the
    base (slide s1, turn θ), a prismatic leg P_i (its joint-to-joint length ρ = 2l + s2, at a
    fixed elevation ε = atan(1/4) in the turning link) and a spherical pair S_i at the platform,
    whose joints are the vertices of an equilateral triangle of side l7. At the home assembly the
    platform is level at height s1 + l/2 with its centroid over the base origin, and each leg
    spans 2l horizontally and l/2 vertically, so ρ = √(4l² + l²/4) (s2 = ρ − 2l, eq. 14), its
    horizontal line turned `offset_deg` from the line through the platform centre.
    Returns the base joints A_i (on the axes, z = 0), the platform joints (platform frame),
    the legs' horizontal directions φ_i at home, ε, ρ and the home height."""
    r_p = l7_mm / np.sqrt(3.0)
    # the paper's vertices (0, 0), (l7, 0), (l7/2, l7√3/2) seen from their centroid
    psi = np.radians([210.0, 330.0, 90.0])
    platform = np.column_stack([r_p * np.cos(psi), r_p * np.sin(psi), np.zeros(3)])
    phi = psi + np.pi + np.radians(offset_deg)
    eps = float(np.arctan2(0.5, 2.0))
    rho = float(np.hypot(2.0 * l_mm, 0.5 * l_mm))
    height = s1_mm + 0.5 * l_mm
    base = platform + np.array([0.0, 0.0, height]) - np.column_stack(
        [2.0 * l_mm * np.cos(phi), 2.0 * l_mm * np.sin(phi), np.full(3, s1_mm + 0.5 * l_mm)])
    return {"base": base, "platform": platform, "phi": phi, "eps": eps, "rho": rho, "height": height, "s1": s1_mm}


def tripod_description(geometry: dict) -> dict:
    """`tripod_geometry` as links, pairs and circuits: links base, cyl_i (turns and slides on the
    vertical axis), rod_i (the leg), platform; pairs C_i (cylindrical), P_i (prismatic), S_i
    (spherical, Cardan angles zero at home); circuits leg 1 out and legs 2, 3 back (the paper's
    1-2-3-6-5-4 and 1-2-3-9-8-7); actuated: every C_i slide and P_i length."""
    g = geometry
    links = {"base": {}, "platform": {}}
    pairs = []
    incline = QUARTER - g["eps"]
    for i in range(3):
        leg = i + 1
        links["base"][f"A{leg}"] = frame_slots(g["base"][i], elementary("gamma", g["phi"][i])[:3, :3])
        links["platform"][f"B{leg}"] = {"a": float(g["platform"][i][0]), "b": float(g["platform"][i][1])}
        links[f"cyl{leg}"] = {"C": {}, "P": {"beta": incline}}
        rod_home = elementary("gamma", g["phi"][i])[:3, :3] @ elementary("beta", incline)[:3, :3]
        links[f"rod{leg}"] = {"P": {}, "S": frame_slots(np.zeros(3), rod_home.T)}
        pairs += [
            {"name": f"C{leg}", "type": "cylindrical", "between": [f"base.A{leg}", f"cyl{leg}.C"],
             "initial": {"c": float(g["s1"])}},
            {"name": f"P{leg}", "type": "prismatic", "between": [f"cyl{leg}.P", f"rod{leg}.P"],
             "initial": {"c": float(g["rho"])}},
            {"name": f"S{leg}", "type": "spherical", "between": [f"rod{leg}.S", f"platform.B{leg}"]},
        ]
    circuits = [["C1", "P1", "S1", "S2", "P2", "C2"], ["C1", "P1", "S1", "S3", "P3", "C3"]]
    actuated = [f"C{k}.c" for k in (1, 2, 3)] + [f"P{k}" for k in (1, 2, 3)]
    return {"links": links, "pairs": pairs, "circuits": circuits, "actuated": actuated,
            "base": "base", "platform": "platform"}


def tripod_inverse(geometry: dict, platform_joints_base_mm) -> np.ndarray:
    """Closed-form inverse kinematics of `tripod_geometry`, independent of the loop solver:
    from the platform joints in the base frame (..., 3, 3), the slides s1_i and lengths ρ_i
    (..., 6): ρ cos ε is the joint's horizontal distance from its axis, s1 + ρ sin ε its height."""
    b = np.asarray(platform_joints_base_mm, dtype=float)
    d = b - geometry["base"]
    rho = np.hypot(d[..., 0], d[..., 1]) / np.cos(geometry["eps"])
    s1 = d[..., 2] - rho * np.sin(geometry["eps"])
    return np.concatenate([s1, rho], axis=-1)
