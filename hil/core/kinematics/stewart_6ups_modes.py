"""Every real assembly mode of a 6-UPS (the general Stewart–Gough 6-6 platform) from its six
leg lengths: a parameter homotopy in Study's kinematic image space.

Formulation. A pose is the real point x = (e, g) of P⁷: e the rotation quaternion (R v = e v e*
/ εe, εe = e·e) and g = t e / 2 its dual part (t = 2 (g e*)_vec / εe), on Study's quadric e·g = 0.
With the quaternion products written as matrices (e p = M(p) e, b e = N(b) e, p and b pure),
leg k's sphere condition |t + R p_k − b_k|² = L_k², multiplied by εe, is the homogeneous
quadric (Husty 1996)

    4 g·g + 4 gᵀ A_k e + eᵀ B_k e = 0,   A_k = M(p_k) − N(b_k),
                                         B_k = (p_k·p_k + b_k·b_k − L_k²) I − (N(b_k)ᵀ M(p_k) + M(p_k)ᵀ N(b_k)),

where "·" is the bilinear (unconjugated) product, so the same polynomials hold over C. With
Study's quadric and one random complex affine chart aᵀx = 1 this is 8 equations in 8 unknowns
with 40 isolated solutions for generic (complex) b, p, L² (Raghavan; Wampler 1996), besides the
parameter-free "exceptional" set e = 0, g·g = 0, which is no pose.

Method. A generic complex start system (random b, p, L²) and its 40 solutions were computed
once (`monodromy_start_system`, by monodromy loops until 40 solutions stayed 40) and ship as
data (stewart_6ups_start_systems.json, two independent ones; tests cross-check them). For a
target (real b, p, L²) the parameters move along the straight segment from the start's to the
target's; the segment misses the complex discriminant (real codimension 2) with probability 1,
so the 40 paths are smooth for t < 1 and end on every isolated solution of the target
(coefficient-parameter homotopy, Morgan & Sommese 1989). The 40 paths are tracked
(stewart_6ups_homotopy `_track`: a cubic Hermite predictor, one Newton correction whose size is
the step's error estimate, a per-path adaptive step); at t = 1 Newton polishes every endpoint
and its conditioning decides: a regular endpoint is a complex solution; a real one (up to the
chart's complex scale) becomes a pose, polished again by real Newton on the normalised (e, g),
and carries the residual of its six lengths, computed independently (|t + R p_k − b_k| − L_k, mm).

Two forms, one name: `forward_all(..., form=)`. "reference" tracks and polishes in numpy, all
paths together (each numpy call covers every path still going, so all pay the slowest one's
count); "fast" runs the same tracker, end game and Newton steps in C99, each path on its own step
(stewart_6ups_modes_fast, firmware_proto/homotopy, built by `make build`), and is the default
when its library is built. Everything after the Newton steps (conditioning, realness,
duplicates, the failure handling below) is this module's, shared by both; the result says which
form ran (`ModesResult.tracker`, and "tracker" in `paths`).

Failure modes, and what happens:
- a step fails to correct (the path passes near a singular point): the step shrinks; a path
  whose step falls below `MIN_STEP` within `_END_ZONE` of t = 1 is finished by Newton at t = 1
  (accepted only if Newton converges); any other unfinished path is re-tracked from the start
  on a detour through complex parameters (t(s) = s + i·d·s(1 − s), d in `RETRACK_DETOURS`,
  which passes a near-singular point the segment grazes on the other side) with a tenth of the
  step tolerance; a path still unfinished is reported (`ModesResult.failed_paths` and a
  warning: modes may be missing), never silently dropped;
- path jumping (two paths end on one regular solution, so a solution was skipped): both are
  re-tracked on the detours; if the duplicate persists it is reported the same way;
- near-singular targets (two modes about to meet, or met: a singular pose): the endpoint is
  ill-conditioned and only accurate to about √(precision · cond), so its realness is judged
  against that; the real polish converges slowly; merged copies are kept once; the mode is
  flagged DK_SINGULAR with its residual, and a warning says so;
- special geometry (e.g. planar plates, semi-regular hexagons) with fewer than 40 finite
  solutions: the surplus paths head for the exceptional set e = 0 and stall near t = 1; they
  are counted in `at_infinity` (not an error, not re-tracked);
- lengths no pose can assemble: every endpoint is complex or exceptional; the result is an
  empty list (no error), which `hil kin fk --method all` prints with exit code 1.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, field
from importlib import resources

import numpy as np

from hil.core.kinematics import stewart_6ups_modes_fast as _fast
from hil.core.kinematics.interface import (
    DK_SINGULAR,
    ForwardResult,
    quaternion_wxyz,
    rpy_of_rotation,
    rotation_rpy,
)
from hil.core.kinematics.stewart_6ups_homotopy import (  # noqa: F401 (the tests reach the tracker here)
    MAX_STEP,
    _TRACK_TOL,
    _coefficients,
    _polish,
    _polish_fast,
    _right,
    _Segment,
    _solve,
    _system,
    _track,
    _track_fast,
)

N_LEGS = 6
N_PATHS = 40
START_SYSTEMS_FILE = "stewart_6ups_start_systems.json"
RETRACK_DETOURS = (0.5, -0.5)  # routes t(s) = s + i·d·s(1 − s) for paths that failed the segment
_REAL_TOL = 1e-7  # largest imaginary part (relative) of a real solution
_DUPLICATE_TOL = 1e-6  # relative distance of two regular endpoints taken as one solution
_DOUBLE_TOL = 1e-3  # the same for ill-conditioned ones (Newton converges slowly at a double root)
_INFINITY_ZONE = 1e-2
_EXCEPTIONAL_TOL = 1e-3  # |e| / |x| below this near t = 1: the path goes to the exceptional set
_COND_LIMIT = 1e7  # condition number of the polished mode's Jacobian above which it is flagged singular
_ILL_COND = 1e4  # an endpoint this ill-conditioned is judged real with _NEAR_REAL_TOL
_NEAR_REAL_TOL = 1e-4
_FIT_MM = 1e-6  # a real mode fits its lengths to this (mm per 100 mm of the longest leg)


# --- start systems ---------------------------------------------------------------------------


@dataclass(frozen=True)
class StartSystem:
    """A generic complex 6-6 system: base (6, 3), platform (6, 3), squared lengths (6,), the
    affine chart (8,), all complex, and its solutions (m, 8) in the chart."""

    base: np.ndarray
    plat: np.ndarray
    lsq: np.ndarray
    chart: np.ndarray
    solutions: np.ndarray

    @property
    def params(self):
        return self.base, self.plat, self.lsq

    def to_json(self) -> dict:
        def c(a):
            a = np.asarray(a)
            return {"re": a.real.tolist(), "im": a.imag.tolist()}
        return {"base": c(self.base), "plat": c(self.plat), "lsq": c(self.lsq), "chart": c(self.chart),
                "solutions": c(self.solutions)}

    @classmethod
    def from_json(cls, d: dict) -> "StartSystem":
        def c(v):
            return np.array(v["re"], dtype=float) + 1j * np.array(v["im"], dtype=float)
        return cls(c(d["base"]), c(d["plat"]), c(d["lsq"]), c(d["chart"]), c(d["solutions"]))


def _random_params(rng):
    def cplx(*shape):
        return rng.normal(size=shape) + 1j * rng.normal(size=shape)
    return cplx(6, 3), cplx(6, 3), cplx(6)


def _dedupe(points, tol=_DUPLICATE_TOL):
    out = []
    for p in points:
        if all(np.linalg.norm(p - q) > tol * max(np.linalg.norm(q), 1.0) for q in out):
            out.append(p)
    return out


def monodromy_start_system(seed: int, loops_without_new: int = 6, max_loops: int = 200) -> StartSystem:
    """A generic complex start system and its 40 solutions by monodromy: a random complex point
    x0 on Study's quadric, random joints, L² chosen so that x0 solves the system; then loops
    P → P' → P'' → P with random P', P'' carry the known solutions around and collect the new
    ones, until `loops_without_new` loops add none (and 40 are known). Run once, offline (the
    solutions ship as data); deterministic for a seed."""
    rng = np.random.default_rng(seed)
    base, plat, _ = _random_params(rng)
    chart = rng.normal(size=8) + 1j * rng.normal(size=8)
    e = rng.normal(size=4) + 1j * rng.normal(size=4)
    g = rng.normal(size=4) + 1j * rng.normal(size=4)
    g -= (e @ g) / (e @ e) * e  # on Study's quadric
    x0 = np.concatenate([e, g])
    x0 /= x0 @ chart
    e, g = x0[:4], x0[4:]
    A, S, c0 = _coefficients(base, plat, np.zeros(6))
    # 4 g·g + 4 gᵀA e + (c0 − L²) e·e − eᵀ S e = 0, solved for L²
    lsq = (4 * (g @ g) + 4 * np.einsum("i,kij,j->k", g, A, e) + c0 * (e @ e) - np.einsum("i,kij,j->k", e, S, e)) \
        / (e @ e)
    params = (base, plat, lsq)
    known = [x0]
    quiet = 0
    for _ in range(max_loops):
        p1, p2 = _random_params(rng), _random_params(rng)
        pts = np.array(known)
        for a, b in ((params, p1), (p1, p2), (p2, params)):
            tr = _track(_Segment.between(a, b, chart), pts, max_step=0.02)
            pts = tr.x[tr.done]
        new = len(_dedupe(list(known) + list(pts))) - len(known)
        known = _dedupe(list(known) + list(pts))
        quiet = 0 if new else quiet + 1
        if quiet >= loops_without_new and len(known) >= N_PATHS:
            break
    return StartSystem(base, plat, lsq, chart, np.array(known))


@functools.lru_cache(maxsize=1)
def shipped_start_systems() -> tuple[StartSystem, ...]:
    """The start systems shipped beside this module (constant data, read once)."""
    text = resources.files(__package__).joinpath(START_SYSTEMS_FILE).read_text(encoding="utf-8")
    return tuple(StartSystem.from_json(d) for d in json.loads(text)["systems"])


# --- from endpoints to poses -------------------------------------------------------------------


def study_of_pose(pose):
    """(e, g) (..., 8) of poses (..., 6), mm and rad: e the unit quaternion (w ≥ 0), g = t e / 2."""
    pose = np.asarray(pose, dtype=float)
    e = quaternion_wxyz(rotation_rpy(pose[..., 3], pose[..., 4], pose[..., 5]))
    tq = np.concatenate([np.zeros(pose.shape[:-1] + (1,)), pose[..., :3]], -1)
    g = 0.5 * (_right_full(e) @ tq[..., None])[..., 0]
    return np.concatenate([e, g], -1)


def _right_full(q):
    """v q = Mfull(q) v for full quaternions q (..., 4)."""
    w = q[..., 0]
    M = _right(q[..., 1:])
    return M + w[..., None, None] * np.eye(4)


def pose_of_study(x):
    """Poses (..., 6) mm, rad of real Study points (..., 8) (any scale)."""
    x = np.asarray(x, dtype=float)
    e, g = x[..., :4], x[..., 4:]
    ee = np.sum(e * e, -1)
    w, v = e[..., 0], e[..., 1:]
    # R = (1/εe)[(w² − v·v) I + 2 v vᵀ + 2 w [v]×]
    vx = np.zeros(e.shape[:-1] + (3, 3))
    vx[..., 0, 1], vx[..., 0, 2], vx[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    vx -= np.swapaxes(vx, -1, -2)
    R = ((w * w - np.sum(v * v, -1))[..., None, None] * np.eye(3) + 2 * v[..., :, None] * v[..., None, :]
         + 2 * w[..., None, None] * vx) / ee[..., None, None]
    econj = e * np.array([1.0, -1.0, -1.0, -1.0])
    ge = (_right_full(econj) @ g[..., None])[..., 0]  # g e*
    t = 2 * ge[..., 1:] / ee[..., None]
    return np.concatenate([t, rpy_of_rotation(R)], -1)


def _real_newton(base, plat, lsq, x, iterations=4, fast=False):
    """Newton on the real system (the six quadrics, Study's quadric, e·e = 1) from x (m, 8);
    returns the refined points and the condition number of the last Jacobian. `fast`: the same
    steps in C (stewart_6ups_modes_fast.newton)."""
    A, S, c = _coefficients(base, plat, lsq)
    B = c[:, None, None] * np.eye(4) - S
    seg = _Segment.from_matrices(A, np.zeros_like(A), B, np.zeros_like(B), np.zeros_like(B), np.zeros(8))
    x = np.array(x, dtype=float)
    if fast:
        # real coefficients and points: the complex arithmetic keeps every imaginary part 0
        xc, J = _fast.newton(seg.packed, x, iterations, t=0.0, unit_e=True)
        with np.errstate(all="ignore"):
            return xc.real, np.linalg.cond(J.real)
    cond = np.full(len(x), np.inf)
    for it in range(iterations):
        F, J, _ = _system(seg, x.astype(complex), np.zeros(len(x)))
        F, J = F.real, J.real
        F[:, 7] = np.sum(x[:, :4] ** 2, -1) - 1
        J[:, 7, :4], J[:, 7, 4:] = 2 * x[:, :4], 0.0
        with np.errstate(all="ignore"):
            if it == iterations - 1:  # only the last one is returned (an SVD per point)
                cond = np.linalg.cond(J)
            d = _solve(J.astype(complex), -F.astype(complex)).real
        x = np.where(np.isfinite(d).all(1)[:, None], x + d, x)
    return x, cond


# --- the solver ------------------------------------------------------------------------------


@dataclass
class ModesResult(ForwardResult):
    """`ForwardResult` over the real modes (n_modes, ...), plus what the tracker saw:
    `n_complex` regular non-real solutions, `at_infinity` paths that ended on the exceptional
    set (special geometry), `failed_paths` paths that did not reach t = 1 even when re-tracked,
    and `warnings` (sentences for the user; empty when all 40 paths are accounted for)."""

    n_complex: int = 0
    at_infinity: int = 0
    failed_paths: int = 0
    retracked: int = 0
    warnings: tuple = field(default_factory=tuple)
    tracker: str = "reference"  # which form tracked the paths: "reference" (numpy) or "fast" (C)

    @property
    def paths(self) -> dict:
        """Where the homotopy's paths ended (what `hil kin fk --method all` prints)."""
        return {"tracked": N_PATHS, "real": int(len(self.pose)), "complex": self.n_complex,
                "at_infinity": self.at_infinity, "failed": self.failed_paths, "retracked": self.retracked,
                "tracker": self.tracker}


def forward_all(geom, lengths, start: StartSystem | None = None, form: str | None = None) -> ModesResult:
    """Every real assembly mode of the 6-UPS `geom` (its `base_joints_mm`, `platform_joints_mm`,
    `lengths`) for leg lengths (6,) mm: poses (n, 6) mm + rad, residual (n,) the largest length
    error in mm, status (n,) 0 or DK_SINGULAR (a near-singular mode: polish ill-conditioned),
    iterations (n,) the path's accepted steps. `start` defaults to the first shipped system;
    `form` picks the tracker, "fast" (C, the default when its library is built) or "reference"."""
    L = np.asarray(lengths, dtype=float)
    if L.shape != (N_LEGS,):
        raise ValueError(f"forward_all of a 6-6 platform takes one set of 6 lengths, got shape {L.shape}")
    start = shipped_start_systems()[0] if start is None else start
    form = ("fast" if _fast.available() else "reference") if form is None else form
    if form not in ("fast", "reference"):
        raise ValueError(f"forward_all: form {form!r} is not 'fast' or 'reference'")
    track, polish = (_track_fast, _polish_fast) if form == "fast" else (_track, _polish)
    b = np.asarray(geom.base_joints_mm, dtype=float)
    p = np.asarray(geom.platform_joints_mm, dtype=float)
    if not (np.all(np.isfinite(L)) and np.all(L > 0)):
        return _empty(("lengths must be finite and positive",))
    # Unit length: the joints' RMS radius, so e (unit) and g (half the translation) are comparable.
    unit = float(np.sqrt(np.mean(np.sum(b * b, 1)) + np.mean(np.sum(p * p, 1))) / math.sqrt(2))
    target = (b / unit + 0j, p / unit + 0j, (L / unit) ** 2 + 0j)
    seg = _Segment.between(start.params, target, start.chart)
    tr = track(seg, start.solutions)
    (x, cond), done, steps = polish(seg, tr.x), tr.done, tr.steps
    infinite = ~done & _exceptional(tr.x, tr.t)
    retracked = 0
    dup = _duplicated(x, done & (cond < _COND_LIMIT))
    for detour in RETRACK_DETOURS:
        # failures and duplicated regular endpoints (path jumping): re-track on a detour through
        # complex parameters with a tenth of the tolerance
        redo = (~done & ~infinite) | dup
        if not redo.any():
            break
        retracked += int(redo.sum())
        tr2 = track(seg, start.solutions[redo], max_step=MAX_STEP / 2, tol=_TRACK_TOL / 10,
                     max_iterations=5000, detour=detour)
        (x[redo], cond[redo]), done[redo], steps[redo] = polish(seg, tr2.x), tr2.done, tr2.steps
        infinite[redo] = ~tr2.done & _exceptional(tr2.x, tr2.t)
        dup = _duplicated(x, done & (cond < _COND_LIMIT))
    warnings = []
    failed = int((~done & ~infinite).sum())
    if failed:
        warnings.append(f"{failed} of {len(done)} homotopy paths did not reach the target, even re-tracked on "
                        f"{len(RETRACK_DETOURS)} detours: modes may be missing (a near-singular target?)")
    # Two paths on one regular solution: one jumped, and a solution may be missed. On an
    # ill-conditioned one they may both belong (a double root): one copy is kept.
    if dup.any():
        warnings.append(f"{int(dup.sum())} paths end on a solution another path found (path crossing): modes may be "
                        f"missing")
    keep = done & ~dup & ~_duplicated(x, done & (cond >= _COND_LIMIT), _DOUBLE_TOL)
    xe, se, ce = x[keep], steps[keep], cond[keep]
    exceptional = _exceptional(xe, np.ones(len(xe)))
    xe, se, ce = xe[~exceptional], se[~exceptional], ce[~exceptional]
    # Real up to the chart's complex scale: divide by e's largest component. An ill-conditioned
    # endpoint (two modes about to meet, or met: a singular pose) is only accurate to about
    # √(machine precision · cond), so its imaginary part is judged against that.
    k = np.argmax(np.abs(xe[:, :4]), axis=1)
    xn = xe / xe[np.arange(len(xe)), k][:, None]
    imag = np.max(np.abs(xn.imag), axis=1) / np.max(np.abs(xn), axis=1)
    real = (imag <= _REAL_TOL) | ((ce >= _ILL_COND) & (imag <= _NEAR_REAL_TOL))
    xr = xn[real].real
    xr /= np.linalg.norm(xr[:, :4], axis=1)[:, None]
    xr, rcond = _real_newton(*(np.real(v) for v in target), xr, fast=form == "fast")
    poses = pose_of_study(xr)
    poses[:, :3] *= unit
    residual = np.max(np.abs(geom.lengths(poses) - L), axis=1) if len(poses) else np.zeros(0)
    fits = residual <= _FIT_MM * max(1.0, float(L.max()) / 100.0)
    # a near-real endpoint whose real polish does not fit the lengths is a complex pair after all
    near_real_miss = int((~fits & (imag[real] > _REAL_TOL)).sum())
    poses, residual, rcond, srr = poses[fits], residual[fits], rcond[fits], se[real][fits]
    singular = rcond > _COND_LIMIT
    # modes that met (a double root) were reached by both their paths: keep one, flag it
    merged = _duplicated(study_of_pose(poses / np.r_[[unit] * 3, [1.0] * 3]), np.ones(len(poses), bool),
                         _DOUBLE_TOL) if len(poses) else np.zeros(0, bool)
    if len(poses):
        for i in np.flatnonzero(merged):
            singular[np.argmin(np.max(np.abs(poses[:i] - poses[i]), axis=1))] = True
    keep_real = ~merged
    poses, residual, srr, singular = poses[keep_real], residual[keep_real], srr[keep_real], singular[keep_real]
    n_complex = int((~real).sum()) + near_real_miss
    status = np.where(singular, DK_SINGULAR, 0).astype(np.int64)
    if status.any():
        warnings.append(f"{int(singular.sum())} mode(s) at or near a singular pose (two modes meet there): flagged "
                        f"singular, kept with their residual")
    order = np.lexsort((poses[:, 5], poses[:, 2]))
    return ModesResult(poses[order], residual[order], status[order], srr[order].astype(np.int64),
                       n_complex=n_complex, at_infinity=int(exceptional.sum() + infinite.sum()), failed_paths=failed,
                       retracked=retracked, warnings=tuple(warnings), tracker=form)


def _exceptional(x, t):
    """Points heading for the exceptional set e = 0 (no pose): |e| below _EXCEPTIONAL_TOL of
    |x| within _INFINITY_ZONE of t = 1 (such paths slow down as they go: e → 0 is a singular
    endpoint, and they stall a little before t = 1). A real pose has |e|/|x| = 1/√(1 + |t|²/4) with t in units of
    the joint radius, so only a platform thousands of radii away could look like one."""
    return (t >= 1.0 - _INFINITY_ZONE) & (np.linalg.norm(x[:, :4], axis=1) < _EXCEPTIONAL_TOL * np.linalg.norm(x, axis=1))


def _duplicated(x, done, tol=_DUPLICATE_TOL):
    """Paths whose regular endpoint another path also reached (the later ones flagged)."""
    out = np.zeros(len(x), dtype=bool)
    idx = np.flatnonzero(done)
    if len(idx) < 2:
        return out
    xs = x[idx]
    # compare in the chart (the same scale for every path)
    dist = np.linalg.norm(xs[:, None, :] - xs[None, :, :], axis=-1)
    scale = np.maximum(np.linalg.norm(xs, axis=1), 1.0)
    close = dist <= tol * scale[:, None]
    # exceptional endpoints are not solutions; several paths may end near one of them
    regular = np.linalg.norm(xs[:, :4], axis=1) >= _EXCEPTIONAL_TOL * scale
    close &= regular[:, None] & regular[None, :]
    out[idx] = np.triu(close, 1).any(axis=0)
    return out


def _empty(warnings=()) -> ModesResult:
    return ModesResult(np.zeros((0, 6)), np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64),
                       warnings=tuple(warnings))
