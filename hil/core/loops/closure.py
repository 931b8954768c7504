"""Loop-closure kinematics of any multi-loop mechanism, by the iterative scheme of
tripod-manipulator-kinematics.txt (eqs. 3-12): Sheth–Uicker link and pair matrices, the
differentiating operators Q, and a least-squares update of the unknown pair variables.

Conventions (the paper's parameter vectors are garbled in places; this is our reading, stated
once): every link and every pair is a 4×4 homogeneous matrix of the six generalised
parameters (a, α, b, β, c, γ),

    S(a, α, b, β, c, γ) = Tx(a) · Rx(α) · Ty(b) · Ry(β) · Tz(c) · Rz(γ)

(translations in mm, rotations in rad). A pair's z axis is its joint axis. Each pair type has
its variables among those six slots (`PAIR_VARIABLES`): a revolute turns γ, a prismatic slides c,
a cylindrical has (c, γ), a spherical (α, β, γ) as Cardan angles (singular at β = ±90°; keep the
pair's frame so that the working range avoids it), a universal (β, γ), a planar pair (a, b, γ).
The other slots of a pair are constants of the loop file.

A circuit is a closed walk: an ordered list of links and pairs whose product is the identity E
(eq. 3). Walking an item backwards uses its inverse: S⁻¹ = Rz(−γ)·Tz(−c)·Ry(−β)·Ty(−b)·Rx(−α)·Tx(−a).

The iteration (eqs. 4-12): with the current estimate r̄ of the unknown variables, D = Π M̄ is each
circuit's product (eq. 9) and C = E − D (eq. 10). The derivative of D by a variable q that enters
factor i is P_i · Q · S_i (eq. 8), P_i the product before the factor, S_i the product from it on, and
Q the generator of that elementary motion (eq. 6: ∂M/∂q = Q·M). Stacking the 12 informative
entries of every circuit (the top three rows) gives B·dr = C (eq. 11), solved in the least-squares
sense (eq. 12; here by SVD, which is eq. 12 when BᵀB is invertible and also reveals when it is
not). The translation rows are divided by a length scale so that mm and radians weigh alike;
both vanish at closure, so the solution does not depend on it.

Status: converged when every closure entry is below `tol` (mm; rotation entries times the
length scale); SINGULAR when B has lower column rank than the number of unknowns (a singular
configuration, or a loop file whose unknowns the circuits do not determine): then the step is
the minimum-norm one and the result is flagged, never silently returned as a solution.
Pure functions over numpy arrays: no clocks, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SLOTS = ("a", "alpha", "b", "beta", "c", "gamma")
# the elementary motion of each slot: axis index and whether it is a rotation
_SLOT_MOTION = {"a": (0, False), "alpha": (0, True), "b": (1, False), "beta": (1, True),
                "c": (2, False), "gamma": (2, True)}
PAIR_VARIABLES = {
    "revolute": ("gamma",),
    "prismatic": ("c",),
    "cylindrical": ("c", "gamma"),
    "spherical": ("alpha", "beta", "gamma"),
    "universal": ("beta", "gamma"),
    "planar": ("a", "b", "gamma"),
    "rigid": (),
}

STATUS_CONVERGED = 1
STATUS_SINGULAR = 2
STATUS_MAX_ITER = 4
STATUS_NOT_FINITE = 8


def generator(slot: str) -> np.ndarray:
    """The operator Q of eq. (6) for one slot: ∂/∂q exp(q·Q) = Q·exp(q·Q)."""
    axis, rotation = _SLOT_MOTION[slot]
    q = np.zeros((4, 4))
    if rotation:
        i, j = (axis + 1) % 3, (axis + 2) % 3
        q[i, j], q[j, i] = -1.0, 1.0
    else:
        q[axis, 3] = 1.0
    return q


_GENERATORS = {s: generator(s) for s in SLOTS}


def elementary(slot: str, value: float) -> np.ndarray:
    """exp(value·Q_slot): a translation along or a rotation about one axis."""
    axis, rotation = _SLOT_MOTION[slot]
    m = np.eye(4)
    if rotation:
        i, j = (axis + 1) % 3, (axis + 2) % 3
        c, s = np.cos(value), np.sin(value)
        m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    else:
        m[axis, 3] = value
    return m


def sheth_uicker(a=0.0, alpha=0.0, b=0.0, beta=0.0, c=0.0, gamma=0.0) -> np.ndarray:
    """S(a, α, b, β, c, γ) = Tx(a)·Rx(α)·Ty(b)·Ry(β)·Tz(c)·Rz(γ)."""
    m = np.eye(4)
    for slot, value in zip(SLOTS, (a, alpha, b, beta, c, gamma)):
        m = m @ elementary(slot, value)
    return m


@dataclass(frozen=True)
class Factor:
    """One elementary factor of a compiled circuit: a constant matrix, or the motion of one
    variable (index into the solver's variable vector) with a sign (−1 when walked backwards)."""

    constant: np.ndarray | None
    variable: int = -1
    slot: str = ""
    sign: float = 1.0


def compile_item(slot_values: dict[str, float], variables: dict[str, int], inverse: bool) -> list[Factor]:
    """The factors of one link or pair: `slot_values` its constant slots, `variables` the slots
    that are variables (slot -> index). Constants between variables are folded into one matrix."""
    order = list(SLOTS)
    sign = -1.0 if inverse else 1.0
    if inverse:
        order.reverse()
    factors: list[Factor] = []
    pending = np.eye(4)
    for slot in order:
        if slot in variables:
            if not np.array_equal(pending, np.eye(4)):
                factors.append(Factor(pending))
                pending = np.eye(4)
            factors.append(Factor(None, variables[slot], slot, sign))
        else:
            value = float(slot_values.get(slot, 0.0))
            if value != 0.0:
                pending = pending @ elementary(slot, sign * value)
    if not np.array_equal(pending, np.eye(4)):
        factors.append(Factor(pending))
    return factors


def fold(factors: list[Factor]) -> list[Factor]:
    """Merge neighbouring constant factors."""
    out: list[Factor] = []
    for f in factors:
        if f.constant is not None and out and out[-1].constant is not None:
            out[-1] = Factor(out[-1].constant @ f.constant)
        else:
            out.append(f)
    return out


def chain_matrices(factors: list[Factor], q: np.ndarray) -> list[np.ndarray]:
    return [f.constant if f.constant is not None else elementary(f.slot, f.sign * q[f.variable]) for f in factors]


def chain_product(factors: list[Factor], q: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    for f in chain_matrices(factors, q):
        m = m @ f
    return m


def chain_and_derivatives(factors: list[Factor], q: np.ndarray, columns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The product D of a chain and ∂D/∂q_j for the variables `columns` maps to (−1: fixed):
    returns D (4, 4) and dD (n_unknown, 4, 4), by eq. (8) with prefix and suffix products."""
    mats = chain_matrices(factors, q)
    n = len(mats)
    suffix = [np.eye(4)] * (n + 1)
    for i in range(n - 1, -1, -1):
        suffix[i] = mats[i] @ suffix[i + 1]
    n_unknown = int(columns.max()) + 1 if columns.size and columns.max() >= 0 else 0
    d = np.zeros((n_unknown, 4, 4))
    prefix = np.eye(4)
    for i, f in enumerate(factors):
        if f.constant is None and columns[f.variable] >= 0:
            d[columns[f.variable]] += f.sign * (prefix @ _GENERATORS[f.slot] @ suffix[i])
        prefix = prefix @ mats[i]
    return suffix[0], d


@dataclass(frozen=True)
class Constraint:
    """A chain whose product must equal `target` (E for a circuit; the platform pose for IK)."""

    factors: tuple[Factor, ...]
    target: np.ndarray


@dataclass(frozen=True)
class SolveResult:
    q: np.ndarray           # every variable after the solve
    residual: float         # largest closure entry (mm; rotations times the length scale)
    iterations: int
    status: int
    rank: int
    condition: float        # largest over smallest singular value of B (inf when singular)

    @property
    def converged(self) -> bool:
        return bool(self.status & STATUS_CONVERGED) and not self.status & STATUS_SINGULAR


def closure_system(constraints: tuple[Constraint, ...], q: np.ndarray, columns: np.ndarray,
                   length_scale: float) -> tuple[np.ndarray, np.ndarray]:
    """B and C of eq. (11), stacked over the constraints (12 rows each)."""
    rows_b, rows_c = [], []
    weight = np.array([1.0, 1.0, 1.0, 1.0 / length_scale])
    n_unknown = int(columns.max()) + 1 if columns.size and columns.max() >= 0 else 0
    for con in constraints:
        d, dd = chain_and_derivatives(list(con.factors), q, columns)
        rows_c.append(((con.target - d)[:3] * weight).ravel())
        if n_unknown:
            rows_b.append((dd[:, :3, :] * weight).reshape(n_unknown, 12).T)
    b = np.vstack(rows_b) if rows_b else np.zeros((12 * len(constraints), 0))
    return b, np.concatenate(rows_c)


def solve(constraints: tuple[Constraint, ...], q0: np.ndarray, unknown: np.ndarray, *,
          length_scale: float = 100.0, tol: float = 1e-10, max_iterations: int = 50,
          rank_tol: float = 1e-9) -> SolveResult:
    """Eqs. (4)-(12) iterated from q0: the variables where `unknown` is True are solved, the
    others held. `tol` is in mm (a rotation entry counts times `length_scale`)."""
    q = np.array(q0, dtype=float)
    unknown = np.asarray(unknown, dtype=bool)
    columns = np.full(q.size, -1)
    columns[unknown] = np.arange(int(unknown.sum()))
    n_unknown = int(unknown.sum())
    if not np.all(np.isfinite(q)):
        return SolveResult(q, float("nan"), 0, STATUS_NOT_FINITE, 0, float("inf"))
    rank, cond, it = n_unknown, 1.0, 0
    for it in range(max_iterations + 1):
        b, c = closure_system(constraints, q, columns, length_scale)
        residual = float(np.max(np.abs(c))) * length_scale if c.size else 0.0
        if n_unknown:
            u, s, vt = np.linalg.svd(b, full_matrices=False)
            keep = s > rank_tol * max(s[0], 1e-300)
            rank = int(keep.sum())
            cond = float(s[0] / s[rank - 1]) if rank == n_unknown else float("inf")
        if not np.isfinite(residual):
            return SolveResult(q, residual, it, STATUS_NOT_FINITE, rank, cond)
        if residual <= tol or it == max_iterations or n_unknown == 0:
            break
        dr = vt[keep].T @ ((u[:, keep].T @ c) / s[keep])
        q[unknown] += dr
    status = STATUS_CONVERGED if residual <= tol else STATUS_MAX_ITER
    if rank < n_unknown:
        status |= STATUS_SINGULAR
    return SolveResult(q, residual, it, status, rank, cond)
