"""A loop file's [mechanism] table: links, kinematic pairs, circuits, the actuated variables, the
platform link and the bodies IMUs may sit on, read through the rig loader's validating reader
(`hil.core.rig_table.TableReader`, which names the file and key in its errors) and compiled into a
`LoopModel` (`hil.core.loops.model`). The keys are documented in rigs/README.md ("Loop files").

Units at this edge: every Sheth–Uicker parameter carries its unit in its key (`a_mm`,
`alpha_deg`, `b_mm`, `beta_deg`, `c_mm`, `gamma_deg`); inside they become the solver's slots
(mm, rad). A `LoopError` of the compiler (an unclosed circuit, a pair referenced but not defined,
actuated variables that do not match the mobility) becomes a one-line error naming the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hil.core.loops.closure import PAIR_VARIABLES, SLOTS
from hil.core.loops.model import LoopError, LoopModel, compile_loops

# the file's key of each solver slot, with its unit
SLOT_KEYS = {"a": "a_mm", "alpha": "alpha_deg", "b": "b_mm", "beta": "beta_deg", "c": "c_mm", "gamma": "gamma_deg"}
ANGULAR_SLOTS = frozenset({"alpha", "beta", "gamma"})
POSE_FORMS = ("planar", "spatial")
BODY_ROLES = ("leg", "link")
LIMIT_MM = 1e5  # a hundred metres: beyond any bench, so larger values are a unit mistake


@dataclass(frozen=True)
class LoopBody:
    name: str
    link: str
    role: str  # "leg", "link" or "platform"


@dataclass(frozen=True)
class LoopFile:
    """What a loop file's [mechanism] table declares besides the compiled model."""

    model: LoopModel
    pose_form: str                    # "planar" (x y gamma) or "spatial" (x y z roll pitch yaw)
    actuated: tuple[str, ...]         # "pair.slot" of each actuated variable, in file order
    bodies: tuple[LoopBody, ...]      # the file's bodies, then the platform
    base_joints: tuple[str, ...]      # "base.element" of each leg's base joint (may be empty)
    platform_joints: tuple[str, ...]  # "platform.element" of each leg's platform joint


def _slots(reader, where: str, allowed=SLOTS) -> dict:
    """The Sheth–Uicker slots a table gives (mm, rad), by their unit-named keys."""
    out = {}
    for slot in allowed:
        key = SLOT_KEYS[slot]
        if reader.has(key):
            value = reader.number(key, lo=-LIMIT_MM, hi=LIMIT_MM) if slot not in ANGULAR_SLOTS else \
                reader.number(key, lo=-720.0, hi=720.0)
            out[slot] = math.radians(value) if slot in ANGULAR_SLOTS else value
    return out


def _names(reader, key: str, *, required: bool = True) -> list[str]:
    value = reader._get(key, [], required)
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        reader.fail(key, f"expected a list of names, got {value!r}"[:120])
    return list(value)


def from_table(reader) -> LoopFile:
    """Parse and compile the [mechanism] table of a loop file (see rigs/README.md)."""
    pose_form = reader.string("pose", choices=POSE_FORMS)
    base = reader.string("base", default="base")
    platform = reader.string("platform", default="platform")
    length_scale = reader.number("length_scale_mm", lo=1e-3, hi=LIMIT_MM, default=100.0)

    links_r = reader.subtable("links")
    links: dict[str, dict[str, dict]] = {}
    for link in links_r.table:
        link_r = links_r.subtable(link)
        links[link] = {}
        for element in link_r.table:
            el_r = link_r.subtable(element)
            links[link][element] = _slots(el_r, f"links.{link}.{element}")
            el_r.finish()
        link_r.finish()
    links_r.finish()

    pairs = []
    for i, p in enumerate(reader.table_list("pairs")):
        kind = p.string("type", choices=tuple(PAIR_VARIABLES))
        variables = PAIR_VARIABLES[kind]
        pair = {"name": p.string("name", max_len=40), "type": kind, "between": _names(p, "between")}
        if len(pair["between"]) != 2:
            p.fail("between", f"expected two link elements such as [\"base.A1\", \"leg1.A\"], got {pair['between']}")
        for slot, value in _slots(p, f"pairs[{i}]", tuple(s for s in SLOTS if s not in variables)).items():
            pair[slot] = value
        for slot in variables:
            if p.has(SLOT_KEYS[slot]):
                p.fail(SLOT_KEYS[slot], f"{slot} is the variable of a {kind} pair: give its start in initial")
        if p.has("initial"):
            init_r = p.subtable("initial")
            pair["initial"] = _slots(init_r, f"pairs[{i}].initial", variables)
            init_r.finish()
        p.finish()
        pairs.append(pair)

    circuits_raw = reader._get("circuits", None, True)
    if not (isinstance(circuits_raw, list) and circuits_raw
            and all(isinstance(c, list) and all(isinstance(n, str) for n in c) for c in circuits_raw)):
        reader.fail("circuits", "expected a list of circuits, each a list of pair names")
    actuated = _names(reader, "actuated")
    base_joints = _names(reader, "base_joints", required=False)
    platform_joints = _names(reader, "platform_joints", required=False)
    if len(base_joints) != len(platform_joints):
        reader.fail("platform_joints", f"one per base joint: {len(base_joints)} base_joints, "
                                       f"{len(platform_joints)} platform_joints")

    bodies = []
    if reader.has("bodies"):
        for b in reader.table_list("bodies"):
            bodies.append(LoopBody(b.string("name", max_len=40), b.string("link"),
                                   b.string("role", default="leg", choices=BODY_ROLES)))
            b.finish()
    bodies.append(LoopBody("platform", platform, "platform"))
    names = [b.name for b in bodies]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        reader.fail("bodies", f"body name {dup[0]!r} used twice (the platform link's body is named \"platform\")")
    for i, b in enumerate(bodies):
        if b.link not in links:
            reader.fail(f"bodies[{i}].link" if b.role != "platform" else "platform",
                        f"link {b.link!r} is not defined (links: {', '.join(sorted(links))})")

    try:
        model = compile_loops(links, pairs, circuits_raw, actuated, base=base, platform=platform,
                              length_scale=length_scale)
    except LoopError as exc:
        where, _, problem = str(exc).partition(": ")
        reader.fail(where, problem)
    for key, refs, link in (("base_joints", base_joints, base), ("platform_joints", platform_joints, platform)):
        for ref in refs:
            owner, _, element = ref.partition(".")
            if owner != link or element not in model.elements[link]:
                reader.fail(key, f"{ref!r} is not an element of the {link!r} link "
                                 f"(its elements: {', '.join(sorted(model.elements[link])) or 'none'})")
    walked = {v for v in model.link_paths}
    for i, b in enumerate(bodies):
        if b.link not in walked:
            reader.fail(f"bodies[{i}].link", f"link {b.link!r} is not connected to the base by any pair")
    refs = tuple(model.variable_names[k] for k in model.actuated)
    return LoopFile(model, pose_form, refs, tuple(bodies), tuple(base_joints), tuple(platform_joints))
