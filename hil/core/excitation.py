"""An excitation track for kinematic calibration: straight moves between random poses over
everything the strokes reach, each move off singularities from end to end.

Why not the random trajectory: its poses stay inside the rig's `[workspace]` box, and in the
paper's box the legs turn by only some ±10°, too little to tell a potentiometer's zero from its
leg's joints moved along the leg (BENCHMARKS.md, issue 15, "Kinematic calibration"). The
information about that difference grows with the square of how far each leg turns, so the
track goes wherever the mechanism can safely go. Straight moves, each checked along its whole
length, are what keep it safe: a move whose every point is assemblable, inside the strokes and
below the sensitivity limit never crosses a singularity, so the track stays in the start's
assembly mode, which is what the bench (and NR following it) can follow; a box sampled
pose by pose would mix regions the legs cannot travel between.

Pure and kind-agnostic: the mechanism comes in as functions over pose arrays (`safe`, `lengths`).
Each move starts and ends at rest (a quintic blend), so every rod reverses at its waypoints and
shows its play from both sides.
"""

from __future__ import annotations

import numpy as np

# Points checked along each candidate move; with moves of at most a stroke's length (100 mm on
# the L16) that is one check every 2.5 mm of leg travel. The finished track's reach, strokes and
# speeds are checked again on its whole time grid (`make_trajectory`); its sensitivity only at
# these points (tests/calibration/test_excitation.py measures it on the grid: within 1 %).
_CHECKS_PER_MOVE = 40
_CANDIDATES = 48
# min-jerk blend s(τ) = 10τ³ − 15τ⁴ + 6τ⁵: its peak rate is 15/8 of the mean
_PEAK_RATE = 15.0 / 8.0


def _blend(tau: np.ndarray) -> np.ndarray:
    return tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)


def plan_moves(rng: np.random.Generator, start: np.ndarray, lo: np.ndarray, hi: np.ndarray, *, safe, lengths,
               features, max_speed_mm_s: float, duration_s: float, grid_s: float,
               dwell_s: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """(t (N,), pose (N, n_pose)) on the `grid_s` grid over [0, duration_s]: moves from `start`
    to random poses in the box [lo, hi], timed so that no leg exceeds `max_speed_mm_s`, with
    `dwell_s` at rest at each waypoint. Each waypoint is the best of `_CANDIDATES` draws whose
    straight move is `safe` at every checked point: the one that most raises the least spread
    body's spread of orientations over the waypoints (greedy design: the calibration learns
    from each body turning, and the body that turns least limits it).

    `safe(poses (M, n)) -> (M,) bool`, `lengths(poses (M, n)) -> (M, n_act)` mm and
    `features(poses (M, n)) -> (M, n_bodies, F)` (each body's orientation, e.g. its rotation
    matrix) are the mechanism's. When no candidate move is safe the next draws come from a box
    halved around the current pose (eight times; then the pose is held for a dwell); `start`
    must be safe."""
    start = np.asarray(start, dtype=float)
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    span = np.where(hi > lo, hi - lo, 1.0)
    steps = np.linspace(0.0, 1.0, _CHECKS_PER_MOVE + 1)
    moves = []  # (t0, t1, from, to): the moves and the dwells between them, in time order
    now, here = 0.0, start
    visited = features(start[None])  # (W, n_bodies, F): the waypoints' body orientations so far
    while now < duration_s:
        target, scale = None, 1.0
        for _ in range(8):
            centre = here if scale < 1.0 else 0.5 * (lo + hi)
            half = 0.5 * (hi - lo) * scale
            cand = rng.uniform(np.maximum(lo, centre - half), np.minimum(hi, centre + half), (_CANDIDATES, len(lo)))
            cand = cand[safe(cand)]
            if len(cand):
                # the best first; a move is checked along its length only when it is next in line
                # (a kind whose inverse kinematics solves loops pays for few moves, not all)
                spread = _least_spread(visited, features(cand))
                far = np.linalg.norm((cand - here) / span, axis=1)
                for j in np.lexsort((far, spread))[::-1]:
                    if safe(here + (cand[j] - here) * steps[1:-1, None]).all():
                        target = cand[j]
                        break
            if target is not None:
                break
            scale *= 0.5
        if target is None:  # the start is safe, and every waypoint after it: a short enough move is too
            target = here
        along = here + (target - here) * steps[:, None]
        # peak |dL/ds| over the legs, s the move's straight-line parameter; the 5 % margin covers
        # what a finite difference between check points underestimates
        rate = float(np.abs(np.diff(lengths(along), axis=0)).max()) * _CHECKS_PER_MOVE * 1.05
        move_s = max(_PEAK_RATE * rate / max_speed_mm_s, grid_s)
        visited = np.concatenate([visited, features(target[None])])
        moves.append((now, now + move_s, here, target))
        moves.append((now + move_s, now + move_s + dwell_s, target, target))
        now += move_s + dwell_s
        here = target
    t = np.arange(0.0, duration_s + grid_s / 2, grid_s)
    t0 = np.array([m[0] for m in moves])
    t1 = np.array([m[1] for m in moves])
    a = np.array([m[2] for m in moves])
    b = np.array([m[3] for m in moves])
    k = np.clip(np.searchsorted(t1, t, side="left"), 0, len(moves) - 1)
    tau = np.clip((t - t0[k]) / (t1[k] - t0[k]), 0.0, 1.0)
    return t, a[k] + (b[k] - a[k]) * _blend(tau)[:, None]


def _least_spread(visited: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """(K,) for each candidate, the smallest over bodies of the spread (mean squared distance
    from the mean) of the body's features over the visited waypoints and the candidate."""
    n = len(visited)
    total = visited.sum(axis=0)[None] + candidates  # (K, B, F)
    squares = (visited ** 2).sum(axis=(0, 2))[None] + (candidates ** 2).sum(axis=2)  # (K, B)
    spread = squares / (n + 1) - (total ** 2).sum(axis=2) / (n + 1) ** 2
    return spread.min(axis=1)
