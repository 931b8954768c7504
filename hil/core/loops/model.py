"""A multi-loop mechanism described by links, kinematic pairs and circuits, compiled for the
loop-closure solver (`hil.core.loops.closure`).

The description (a loop file's tables, already parsed; lengths mm, angles rad here):

- links: each has a reference frame and named element frames, one per pair it takes part in,
  each given by its Sheth–Uicker parameters (a, α, b, β, c, γ) in the link's frame. The link
  matrix of eq. (3) between two of its elements is F_in⁻¹·F_out.
- pairs: `type` (revolute, prismatic, cylindrical, spherical, universal, planar, rigid),
  `between = ["link.element", "link.element"]`, the constant slots of its matrix, and the
  initial values of its variables (the assembly the solver starts from).
- circuits: each a list of pair names, walked in order; two consecutive pairs (and the last and
  the first) must share a link, which is what makes the circuit closed.
- actuated: the driven variables, "pair" (a pair with one variable) or "pair.slot".
- base and platform: the fixed link and the link whose pose is the mechanism's pose.

Walking from link X through pair p to link Y multiplies F_X,e · P_p(q) · F_Y,e'⁻¹ (P_p⁻¹ when p
is walked from its second link to its first), so a circuit's product is E when it closes and the
platform's pose is the product along a path of pairs from the base to it.

`LoopError` names the item at fault: an unclosed circuit, a pair or element referenced but not
defined, actuated variables that do not match the mobility.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from hil.core.loops.closure import (PAIR_VARIABLES, SLOTS, Constraint, Factor, SolveResult, chain_product,
                                    closure_system, compile_item, fold, sheth_uicker, solve)


class LoopError(ValueError):
    """A loop description that cannot be compiled; the message names the item."""


@dataclass(frozen=True)
class Pair:
    name: str
    type: str
    first: tuple[str, str]   # (link, element)
    second: tuple[str, str]
    constants: dict
    variables: tuple[str, ...]


@dataclass(frozen=True)
class LoopModel:
    """The compiled mechanism: variables, circuits as factor chains, the platform path."""

    variable_names: tuple[str, ...]      # "pair.slot", in declaration order
    initial: np.ndarray                  # the starting assembly, rad and mm
    actuated: np.ndarray                 # indices into the variables
    circuits: tuple[Constraint, ...]
    platform_path: tuple[Factor, ...]    # base frame -> platform frame
    length_scale: float
    # base frame -> every link's frame (links the pairs connect to the base), by the same
    # breadth-first walk as the platform's; at closure every path gives the same transform
    link_paths: dict = None
    elements: dict = None                # link -> element -> its frame (4×4) in the link's frame

    def link_transform(self, link: str, q: np.ndarray) -> np.ndarray:
        return chain_product(list(self.link_paths[link]), q)

    @property
    def passive(self) -> np.ndarray:
        mask = np.ones(len(self.variable_names), dtype=bool)
        mask[self.actuated] = False
        return mask

    def platform_transform(self, q: np.ndarray) -> np.ndarray:
        return chain_product(list(self.platform_path), q)

    def mobility(self, q: np.ndarray, rank_tol: float = 1e-9) -> int:
        """Degrees of freedom at configuration q: variables minus the rank of the closure
        Jacobian over all of them (numerical, so overconstrained and planar loops count right)."""
        n = len(self.variable_names)
        b, _ = closure_system(self.circuits, q, np.arange(n), self.length_scale)
        s = np.linalg.svd(b, compute_uv=False)
        return n - int(np.sum(s > rank_tol * max(s[0], 1e-300))) if s.size else n

    def direct(self, actuated: np.ndarray, guess_q: np.ndarray, **options) -> SolveResult:
        """Every passive variable from the actuated ones, warm-started at guess_q."""
        q = np.array(guess_q, dtype=float)
        q[self.actuated] = actuated
        return solve(self.circuits, q, self.passive, length_scale=self.length_scale, **options)

    def inverse(self, platform: np.ndarray, guess_q: np.ndarray, **options) -> SolveResult:
        """Every variable, the actuated ones included, from the platform's pose (4×4)."""
        target = Constraint(self.platform_path, np.asarray(platform, dtype=float))
        unknown = np.ones(len(self.variable_names), dtype=bool)
        return solve(self.circuits + (target,), guess_q, unknown, length_scale=self.length_scale, **options)


def _element(links: dict, ref: str, where: str) -> tuple[str, str]:
    link, _, element = ref.partition(".")
    if link not in links:
        raise LoopError(f"{where}: link {link!r} is not defined (links: {', '.join(sorted(links))})")
    if element not in links[link]:
        raise LoopError(f"{where}: link {link!r} has no element {element!r} "
                        f"(its elements: {', '.join(sorted(links[link])) or 'none'})")
    return link, element


def _slots(table: dict, where: str) -> dict:
    unknown = sorted(set(table) - set(SLOTS))
    if unknown:
        raise LoopError(f"{where}: unknown parameter {unknown[0]!r} (Sheth–Uicker parameters: {', '.join(SLOTS)})")
    out = {}
    for k, v in table.items():
        value = float(v)
        if not np.isfinite(value):
            raise LoopError(f"{where}.{k}: {v} is not a finite number")
        out[k] = value
    return out


def _frame(slots: dict) -> np.ndarray:
    return sheth_uicker(**slots)


def compile_loops(links: dict, pairs: list[dict], circuits: list[list[str]], actuated: list[str], *,
                  base: str, platform: str, length_scale: float = 100.0) -> LoopModel:
    """Compile a loop description (see the module docstring) into a `LoopModel`."""
    frames = {name: {e: _frame(_slots(s, f"links.{name}.{e}")) for e, s in elements.items()}
              for name, elements in links.items()}
    for special, what in ((base, "base"), (platform, "platform")):
        if special not in frames:
            raise LoopError(f"{what}: link {special!r} is not defined (links: {', '.join(sorted(frames))})")
    compiled: dict[str, Pair] = {}
    names: list[str] = []
    initial: list[float] = []
    index: dict[str, int] = {}
    for i, p in enumerate(pairs):
        name = str(p.get("name", ""))
        where = f"pairs[{i}] {name!r}"
        if not name:
            raise LoopError(f"pairs[{i}]: a pair needs a name")
        if name in compiled:
            raise LoopError(f"{where}: pair defined twice")
        kind = p.get("type")
        if kind not in PAIR_VARIABLES:
            raise LoopError(f"{where}: type {kind!r} is not one of {', '.join(PAIR_VARIABLES)}")
        between = p.get("between")
        if not (isinstance(between, list) and len(between) == 2):
            raise LoopError(f"{where}: between must list two link elements, e.g. [\"base.A1\", \"leg1.A\"]")
        first, second = (_element(frames, str(b), f"{where}.between") for b in between)
        variables = PAIR_VARIABLES[kind]
        constants = _slots({k: v for k, v in p.items() if k in SLOTS and k not in variables}, where)
        start = _slots({k: v for k, v in p.get("initial", {}).items()}, f"{where}.initial")
        extra = sorted(set(start) - set(variables))
        if extra:
            raise LoopError(f"{where}.initial: {extra[0]!r} is not a variable of a {kind} pair "
                            f"(its variables: {', '.join(variables) or 'none'})")
        compiled[name] = Pair(name, kind, first, second, constants, variables)
        for slot in variables:
            index[f"{name}.{slot}"] = len(names)
            names.append(f"{name}.{slot}")
            initial.append(start.get(slot, 0.0))

    def step(pair: Pair, frm: str) -> tuple[list[Factor], str]:
        """The factors of walking `pair` out of link `frm`, and the link it leads to."""
        forward = pair.first[0] == frm
        (a_link, a_el), (b_link, b_el) = (pair.first, pair.second) if forward else (pair.second, pair.first)
        variables = {s: index[f"{pair.name}.{s}"] for s in pair.variables}
        factors = [Factor(frames[a_link][a_el])]
        factors += compile_item(pair.constants, variables, inverse=not forward)
        factors.append(Factor(np.linalg.inv(frames[b_link][b_el])))
        return factors, b_link

    constraints: list[Constraint] = []
    for ci, circuit in enumerate(circuits):
        where = f"circuits[{ci}]"
        if len(circuit) < 2:
            raise LoopError(f"{where}: a circuit needs at least two pairs")
        for name in circuit:
            if name not in compiled:
                raise LoopError(f"{where}: pair {name!r} is not defined")
        links_of = [{compiled[n].first[0], compiled[n].second[0]} for n in circuit]
        shared = links_of[0] & links_of[-1]
        if not shared:
            raise LoopError(f"{where}: not closed: the last pair {circuit[-1]!r} and the first {circuit[0]!r} "
                            "share no link")
        # start on the link the first pair shares with the last, so the walk ends where it began
        away = sorted(shared - links_of[1]) or sorted(shared)
        start_link = away[0]
        link, factors = start_link, []
        for k, name in enumerate(circuit):
            pair = compiled[name]
            if link not in (pair.first[0], pair.second[0]):
                raise LoopError(f"{where}: not closed: pair {name!r} does not touch link {link!r}, where "
                                f"{circuit[k - 1]!r} ends")
            f, link = step(pair, link)
            factors += f
        if link != start_link:
            raise LoopError(f"{where}: not closed: the walk ends on link {link!r}, not on {start_link!r}")
        constraints.append(Constraint(tuple(fold(factors)), np.eye(4)))

    # the platform's path: breadth-first over the pairs from the base link
    came: dict[str, tuple[str, Pair] | None] = {base: None}
    queue = deque([base])
    while queue:
        here = queue.popleft()
        for pair in compiled.values():
            for a, b in ((pair.first[0], pair.second[0]), (pair.second[0], pair.first[0])):
                if a == here and b not in came:
                    came[b] = (here, pair)
                    queue.append(b)
    if platform not in came:
        raise LoopError(f"platform: link {platform!r} is not connected to the base {base!r} by any pair")
    def path_to(link: str) -> tuple[Factor, ...]:
        hops: list[tuple[str, Pair]] = []
        at = link
        while came[at] is not None:
            prev, pair = came[at]
            hops.append((prev, pair))
            at = prev
        factors: list[Factor] = []
        for prev, pair in reversed(hops):
            factors += step(pair, prev)[0]
        return tuple(fold(factors))

    path = list(path_to(platform))

    act: list[int] = []
    for a in actuated:
        ref = str(a)
        if ref in compiled and len(compiled[ref].variables) == 1:
            ref = f"{ref}.{compiled[ref].variables[0]}"
        if ref not in index:
            pair_name = ref.partition(".")[0]
            hint = (f"pair {pair_name!r} is not defined" if pair_name not in compiled else
                    f"pair {pair_name!r} ({compiled[pair_name].type}) has variables "
                    f"{', '.join(compiled[pair_name].variables) or 'none'}")
            raise LoopError(f"actuated: {a!r}: {hint}")
        if index[ref] in act:
            raise LoopError(f"actuated: {a!r} is listed twice")
        act.append(index[ref])
    model = LoopModel(tuple(names), np.array(initial), np.array(act, dtype=int), tuple(constraints),
                      tuple(fold(path)), float(length_scale), {link: path_to(link) for link in came}, frames)
    closed = model.direct(model.initial[model.actuated], model.initial)
    q0 = closed.q if closed.converged else model.initial
    mobility = model.mobility(q0)
    if mobility != len(act):
        raise LoopError(f"actuated: {len(act)} actuated variable(s) for a mechanism of mobility {mobility} "
                        f"({len(names)} variables, {len(names) - mobility} independent closure equations)")
    return model
