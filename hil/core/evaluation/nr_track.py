"""Where Newton-Raphson was lost (issue 15, item 8): per sample, whether NR converged and
whether its pose is in the assembly mode of the ground truth, and the time ranges of each.

A sample is `NR_NOT_CONVERGED` when the estimator's NR did not reach its tolerance (its own
flag), `NR_WRONG_MODE` when NR converged to another real solution of the same lengths than the
one the ground truth is in: the kind's `forward_all` (every real assembly mode of the lengths)
is solved, the mode nearest the truth is the true one, and NR is in the mode nearest its pose.

`forward_all` costs milliseconds (the 3-RPR's sextic: about 7 ms), so it is not solved at every
sample. A warm-started NR changes mode only by a jump: the track is cut into segments where
consecutive NR poses move by more than a mode's tolerance (or NR did not converge), the first
sample of every segment is checked and then every `every`-th sample, and a segment takes the
verdict of its checks (wrong when any check is). Pure functions over arrays in the core's
units (mm, rad) and the kind's interface, no I/O.
"""

from __future__ import annotations

import math

import numpy as np

from hil.errors import HilError

NR_OK = 0
NR_NOT_CONVERGED = 1
NR_WRONG_MODE = 2
NR_NO_TRUTH = 3  # converged, but no ground truth to tell its mode by
NR_STATUS_NAMES = {NR_OK: "ok", NR_NOT_CONVERGED: "not_converged", NR_WRONG_MODE: "wrong_mode",
                   NR_NO_TRUTH: "no_truth"}
# A jump of NR's pose between consecutive samples larger than this may be a change of mode
# (issue 11's same-mode tolerance); the emulated bench moves < 1 mm and < 0.5° per sample.
JUMP_MM = 10.0
JUMP_RAD = math.radians(3.0)
MAX_CHECKS = 24  # forward_all solves per session besides the segment starts (~5 ms each on the 3-RPR)


def _angular(mech) -> np.ndarray:
    return np.array([c.angular for c in mech.pose_coordinates])


def _distance(mech, modes, pose, length_scale_mm: float) -> np.ndarray:
    """Distance of each mode (m, n_pose) from `pose` (n_pose,): mm, angles as arc length at the
    legs' length (so a degree weighs as much as the legs' swing it causes)."""
    ang = _angular(mech)
    d = modes - pose
    d[:, ang] = (d[:, ang] + math.pi) % (2 * math.pi) - math.pi
    d[:, ang] *= length_scale_mm
    return np.sqrt(np.sum(d * d, axis=1))


def mode_is_wrong(mech, lengths_mm, nr_pose, truth_pose) -> bool | None:
    """Whether `nr_pose` is in another real mode of `lengths_mm` than `truth_pose` (None when
    the lengths have no real mode, e.g. a potentiometer reading no leg set can close)."""
    try:
        modes = mech.forward_all(np.asarray(lengths_mm, dtype=float)).pose
    except (HilError, ValueError):  # lengths the kind's solver refuses: no verdict
        return None
    if modes.shape[0] == 0:
        return None
    scale = float(np.mean(lengths_mm))
    return int(np.argmin(_distance(mech, modes, truth_pose, scale))) != int(
        np.argmin(_distance(mech, modes, nr_pose, scale)))


def _segments(mech, nr_pose, usable) -> list[tuple[int, int]]:
    """[start, stop) runs of usable samples without a jump between neighbours."""
    ang = _angular(mech)
    step = np.abs(np.diff(nr_pose, axis=0))
    step[:, ang] = np.abs((step[:, ang] + math.pi) % (2 * math.pi) - math.pi)
    jump = np.any(step[:, ~ang] > JUMP_MM, axis=1) | np.any(step[:, ang] > JUMP_RAD, axis=1)
    cut = np.concatenate([[True], jump | ~usable[1:] | ~usable[:-1]])
    out, start = [], None
    for i in range(len(usable)):
        if cut[i] and start is not None:
            out.append((start, i))
            start = None
        if usable[i] and start is None:
            start = i
    if start is not None:
        out.append((start, len(usable)))
    return out


def nr_status(mech, lengths_mm, nr_pose, truth_pose, converged, every: int | None = None):
    """(status (N,) int8 codes NR_*, checked (N,) bool: where forward_all was solved).

    `lengths_mm` (N, n_act) the potentiometer lengths NR solved, `nr_pose` and `truth_pose`
    (N, n_pose) in the core's units, `converged` (N,) NR's own flag. `every`: the check
    interval within a segment (default: N / MAX_CHECKS)."""
    lengths_mm, nr_pose, truth_pose = (np.asarray(a, dtype=float) for a in (lengths_mm, nr_pose, truth_pose))
    converged = np.asarray(converged, dtype=bool)
    n = len(converged)
    every = max(1, math.ceil(n / MAX_CHECKS)) if every is None else int(every)
    status = np.full(n, NR_OK, dtype=np.int8)
    status[~converged] = NR_NOT_CONVERGED
    finite = np.all(np.isfinite(nr_pose), axis=1) & np.all(np.isfinite(lengths_mm), axis=1)
    has_truth = np.all(np.isfinite(truth_pose), axis=1)
    status[converged & ~finite] = NR_NOT_CONVERGED
    usable = converged & finite
    status[usable & ~has_truth] = NR_NO_TRUTH
    checked = np.zeros(n, dtype=bool)
    for start, stop in _segments(mech, nr_pose, usable & has_truth):
        rows = np.arange(start, stop)
        picks = np.unique(np.concatenate([[start], rows[(rows - start) % every == 0]]))
        verdicts = [mode_is_wrong(mech, lengths_mm[i], nr_pose[i], truth_pose[i]) for i in picks.tolist()]
        checked[picks] = True
        if any(v for v in verdicts if v is not None):
            status[start:stop] = NR_WRONG_MODE
    return status, checked


def time_ranges(t_s, flagged) -> list[list[float]]:
    """[[first, last], ...] device times (s) of each run of flagged samples."""
    flagged = np.asarray(flagged, dtype=bool)
    if not flagged.any():
        return []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], flagged.astype(np.int8), [0]])))
    t = np.asarray(t_s, dtype=float)
    return [[float(t[a]), float(t[b - 1])] for a, b in zip(edges[::2], edges[1::2])]


def nr_status_metrics(t_s, status, checked) -> dict:
    """metrics.json's `nr_status`: counts and time ranges per status, and how many samples were
    checked against the all-modes solution."""
    status = np.asarray(status)
    out = {"samples": int(status.size), "checked_against_all_modes": int(np.sum(checked)),
           "codes": {name: code for code, name in NR_STATUS_NAMES.items()}}
    for code in (NR_NOT_CONVERGED, NR_WRONG_MODE, NR_NO_TRUTH):
        name = NR_STATUS_NAMES[code]
        out[name] = {"samples": int(np.sum(status == code)), "ranges_s": time_ranges(t_s, status == code)}
    return out


def _ranges_text(ranges, limit: int = 6) -> str:
    text = ", ".join(f"{a:.2f}–{b:.2f} s" if b > a else f"{a:.2f} s" for a, b in ranges[:limit])
    return text + (f" and {len(ranges) - limit} more" if len(ranges) > limit else "")


def nr_status_note(section: dict) -> str:
    """One line for the report: how many samples NR spent unconverged or in a wrong mode, and where."""
    parts = []
    for name, what in (("not_converged", "did not converge"), ("wrong_mode", "in a wrong assembly mode")):
        s = section[name]
        parts.append(f"{what} in {s['samples']}" + (f" ({_ranges_text(s['ranges_s'])})" if s["samples"] else ""))
    return (f"NR over {section['samples']} samples: {parts[0]}; {parts[1]} (its mode checked against every real "
            f"assembly mode of the lengths at {section['checked_against_all_modes']} samples)")
