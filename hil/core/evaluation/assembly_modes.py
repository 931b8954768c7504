"""Assembly modes along a trajectory, and what a warm-started solver does when it starts in
the wrong one (issue 11, item 3): pure functions over a kind's interface (`forward_all`,
`forward_nr`, `forward_orientation`), the lengths and the true poses, no clocks, no I/O.

- `modes_along`: the number of real assembly modes of the lengths at sampled instants, and
  whether the true pose is among them (a check of the enumeration on real data).
- `wrong_mode_starts`: at sampled instants, every real mode other than the true one is a wrong
  warm start. NR on the lengths (`iterations` per sample, warm-started from its own last pose,
  as the streaming estimator runs it) follows the samples from there for `horizon` samples;
  each start ends "stays" (converged, elsewhere than a run started at the true pose over the
  same samples ends: with exact data the truth), "recovers" (where that run ends) or "lost"
  (diverged or not converged). The orientation-based direct kinematics
  from the true body angles, its yaw warm start (the only state it carries) set to the wrong
  mode's yaw, is scored the same way: its pose comes from the current sample alone, so it
  returns to the true pose at the first sample.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass

import numpy as np

# A pose within this of the truth (mm for positions, rad for angles) is the true mode.
SAME_MODE_MM = 1e-3
SAME_MODE_RAD = 1e-5


@dataclass
class ModesAlong:
    """Per sampled instant: `index` (n,) into the trajectory, `count` (n,) real modes,
    `truth_found` (n,) bool, `warnings` (n,) the solver's warnings (0 when every path was
    accounted for)."""

    index: np.ndarray
    count: np.ndarray
    truth_found: np.ndarray
    warnings: np.ndarray


@dataclass
class WrongStarts:
    """Outcome counts of warm starts from wrong modes, per method ("nr", "orientation"):
    dicts with `starts`, `stays`, `recovers`, `lost`, and `stays_fraction`; `end` (m,) the
    last sample of each start, `nr_pose` and `orientation_pose` (m, n_pose) where they ended."""

    horizon: int
    iterations: int
    nr: dict
    orientation: dict
    end: np.ndarray
    nr_pose: np.ndarray
    orientation_pose: np.ndarray


def _near(mech, a, b, tol_mm=SAME_MODE_MM, tol_rad=SAME_MODE_RAD) -> np.ndarray:
    """Whether poses a and b (..., n_pose) are the same mode."""
    ang = np.array([c.angular for c in mech.pose_coordinates])
    d = np.abs(a - b)
    d[..., ang] = np.abs((d[..., ang] + np.pi) % (2 * np.pi) - np.pi)
    return np.all(d[..., ~ang] <= tol_mm, axis=-1) & np.all(d[..., ang] <= tol_rad, axis=-1)


def sample_indices(n: int, count: int, horizon: int = 0) -> np.ndarray:
    """`count` evenly spread instants of an n-sample trajectory that leave `horizon` samples after them."""
    last = n - 1 - horizon
    if last < 0:
        return np.zeros(0, dtype=int)
    return np.unique(np.linspace(0, last, min(count, last + 1)).round().astype(int))


def modes_along(mech, lengths_mm, truth, index, same_mode_mm: float = SAME_MODE_MM,
                same_mode_rad: float = SAME_MODE_RAD) -> ModesAlong:
    """Real modes of `lengths_mm` (N, n_act) at the instants `index`, against `truth` (N, n_pose)."""
    counts, found, warns = [], [], []
    for i in index:
        res = mech.forward_all(np.asarray(lengths_mm[i], dtype=float))
        counts.append(len(res.pose))
        found.append(bool(len(res.pose)) and bool(_near(mech, res.pose, truth[i], same_mode_mm, same_mode_rad).any()))
        warns.append(len(getattr(res, "warnings", ())))
    return ModesAlong(np.asarray(index, dtype=int), np.array(counts, dtype=int), np.array(found, dtype=bool),
                      np.array(warns, dtype=int))


def _score(mech, final, converged, truth_end, tol) -> dict:
    good = converged & np.all(np.isfinite(final), axis=-1)
    at_truth = good & _near(mech, final, truth_end, *tol)
    starts = int(len(final))
    stays = int((good & ~at_truth).sum())
    return {"starts": starts, "stays": stays, "recovers": int(at_truth.sum()), "lost": int((~good).sum()),
            "stays_fraction": stays / starts if starts else float("nan")}


def _yaw_column(mech):
    """The pose column of the yaw warm start the kind's orientation-based method takes, or None."""
    names = [c.name for c in mech.pose_coordinates]
    takes = "yaw_guess" in inspect.signature(mech.forward_orientation).parameters
    return names.index("yaw") if takes and "yaw" in names else None


def wrong_mode_starts(mech, lengths_mm, truth, angles, index, horizon: int = 20, iterations: int = 3,
                      same_mode_mm: float = SAME_MODE_MM, same_mode_rad: float = SAME_MODE_RAD) -> WrongStarts:
    """Warm starts from every wrong real mode at the instants `index` (see the module
    docstring). `angles` (N, n_angles) rad are the body angles the orientation-based method
    reads (the true ones, or an estimator's); a pose within `same_mode_mm` / `same_mode_rad`
    of the truth is the true mode."""
    tol = (same_mode_mm, same_mode_rad)
    lengths_mm = np.asarray(lengths_mm, dtype=float)
    yaw_column = _yaw_column(mech)
    starts, origin = [], []
    for i in index:
        res = mech.forward_all(lengths_mm[i])
        wrong = res.pose[~_near(mech, res.pose, truth[i], *tol)] if len(res.pose) else np.zeros((0, truth.shape[1]))
        starts.append(wrong)
        origin += [int(i)] * len(wrong)
    guess = np.concatenate(starts) if starts else np.zeros((0, truth.shape[1]))
    origin = np.array(origin, dtype=int)
    if len(guess) == 0:
        empty = _score(mech, guess, np.zeros(0, bool), guess, tol)
        return WrongStarts(horizon, iterations, empty, dict(empty), origin, guess, guess)
    # Each start runs beside a reference run from the true pose over the same samples: with
    # exact data it ends on the truth; with measured data, where the correctly started method
    # ends. A start "recovers" if it ends there too.
    n = len(guess)
    both = np.concatenate([guess, truth[origin]])
    rows = np.concatenate([origin, origin])
    pose, converged = _nr_run(mech, lengths_mm, both, rows, horizon, iterations)
    end = origin + horizon
    nr = _score(mech, pose[:n], converged[:n], pose[n:], tol)
    orient_pose, orient_ok = _orientation_run(mech, angles, both, rows, horizon, yaw_column)
    orient = _score(mech, orient_pose[:n], orient_ok[:n], orient_pose[n:], tol)
    return WrongStarts(horizon, iterations, nr, orient, end, pose[:n], orient_pose[:n])


def _nr_run(mech, lengths_mm, guess, origin, horizon, iterations):
    """NR warm-started at `guess` (m, n_pose) from samples `origin` on, `horizon` samples on:
    the last poses and whether the last sample converged."""
    pose = guess.copy()
    converged = np.ones(len(guess), dtype=bool)
    for step in range(horizon + 1):
        r = mech.forward_nr(lengths_mm[origin + step], pose, iterations)
        finite = np.all(np.isfinite(r.pose), axis=-1)
        # a diverged sample keeps the last pose as the next warm start, as the streaming NR does
        pose = np.where(finite[:, None], r.pose, pose)
        converged = r.ok & finite
    return pose, converged


def _orientation_run(mech, angles, guess, origin, horizon, yaw_column):
    """The orientation-based pose over the same samples, its yaw warm start (if the kind takes
    one) starting at `guess`'s yaw and then following its own output."""
    kw = {}
    yaw = guess[:, yaw_column] if yaw_column is not None else None
    for step in range(horizon + 1):
        if yaw is not None:
            kw["yaw_guess"] = yaw
        r = mech.forward_orientation(angles[origin + step], **kw)
        if yaw is not None:
            yaw = np.where(np.isfinite(r.pose[:, yaw_column]), r.pose[:, yaw_column], yaw)
    return r.pose, np.isfinite(r.residual)


def assembly_modes_metrics(mech, lengths_mm, truth, angles, *, instants: int = 5, horizon: int = 20,
                           iterations: int = 3, same_mode_mm: float = 5.0, same_mode_deg: float = 2.0) -> dict:
    """The metrics.json section of a replay (JSON numbers, units in the keys): mode counts at
    `instants` instants spread over the trajectory, and the wrong-mode warm starts of NR and of
    the orientation-based pose from `angles` (an estimator's body angles, rad) over `horizon`
    samples. Estimated angles carry noise, so a pose within `same_mode_mm` / `same_mode_deg` of
    the truth counts as the true mode (distinct modes lie tens of mm or degrees apart). Samples
    without finite truth or lengths are left out."""
    lengths_mm, truth, angles = (np.asarray(a, dtype=float) for a in (lengths_mm, truth, angles))
    ok = np.all(np.isfinite(lengths_mm), axis=1) & np.all(np.isfinite(truth), axis=1)
    rows = np.flatnonzero(ok)
    tol = (same_mode_mm, np.radians(same_mode_deg))
    along = modes_along(mech, lengths_mm[rows], truth[rows], sample_indices(len(rows), instants), *tol)
    starts = wrong_mode_starts(mech, lengths_mm[rows], truth[rows], angles[rows],
                               sample_indices(len(rows), max(instants // 2, 1), horizon), horizon, iterations, *tol)
    return {
        "instants": [int(rows[i]) for i in along.index],
        "real_modes": along.count.tolist(),
        "truth_among_modes": along.truth_found.tolist(),
        "solver_warnings": int(along.warnings.sum()),
        "wrong_mode_starts": {"horizon_samples": horizon, "nr_iterations_per_sample": iterations,
                              "same_mode_mm": same_mode_mm, "same_mode_deg": same_mode_deg,
                              "nr": starts.nr, "orientation": starts.orientation},
    }


def assembly_modes_note(section: dict) -> str:
    """One sentence of `assembly_modes_metrics`' section for the report's session notes."""
    counts = sorted(set(section["real_modes"]))
    ws = section["wrong_mode_starts"]
    nr, orient = ws["nr"], ws["orientation"]
    return (f"assembly modes: {'/'.join(map(str, counts))} real modes at {len(section['real_modes'])} instants "
            f"(the truth among them at {sum(section['truth_among_modes'])}); warm-started from a wrong mode, NR "
            f"({ws['nr_iterations_per_sample']} iterations per sample) stayed there in {nr['stays']} of {nr['starts']} "
            f"starts after {ws['horizon_samples']} samples, the orientation-based pose in {orient['stays']} of "
            f"{orient['starts']}")
