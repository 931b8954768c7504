"""Where Newton-Raphson was lost (issue 15, item 8): per sample, whether NR converged and
whether its pose is in the assembly mode of the ground truth, and the time ranges of each.

A sample is `NR_NOT_CONVERGED` when the estimator's NR did not reach its tolerance (its own
flag), `NR_WRONG_MODE` when NR converged to another real solution of the same lengths than the
one the ground truth is in: the kind's `forward_all` (every real assembly mode of the lengths)
is solved, the mode nearest the truth is the true one, and NR is in the mode nearest its pose.

`forward_all` costs milliseconds (the 3-RPR's sextic: about 5 ms), so it is not solved at every
sample. A warm-started NR changes mode only by a jump, or by passing near a singularity: the
judged samples (converged, with truth) are checked where NR's pose jumps from the previous
judged one by more than a mode's tolerance (the first one included), and every
`CHECK_INTERVAL_S` of device time besides; each check's verdict holds until the next check. A
mode change without a jump is therefore dated to the next check, at most CHECK_INTERVAL_S late.
At most `MAX_CHECKS_PER_WINDOW` solves are spent per `WINDOW_S` of device time (a track that
jumps at every sample stays as fast): a jump past that budget is `NR_UNCHECKED` until the next
check.

The scan runs over a recording in one call or block by block (`nr_status_step` with the state
the previous block left, `NrStatusCounts` for metrics.json's section): every decision looks
only backwards, so blocks give the codes and the section of one pass exactly. Pure functions
over arrays in the core's units (mm, rad, s) and the kind's interface, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hil.errors import HilError

NR_OK = 0
NR_NOT_CONVERGED = 1
NR_WRONG_MODE = 2
NR_NO_TRUTH = 3  # converged, but no ground truth to tell its mode by
NR_UNCHECKED = 4  # converged, with truth, after a jump the check budget left unchecked
NR_STATUS_NAMES = {NR_OK: "ok", NR_NOT_CONVERGED: "not_converged", NR_WRONG_MODE: "wrong_mode",
                   NR_NO_TRUTH: "no_truth", NR_UNCHECKED: "unchecked"}
# A jump of NR's pose between consecutive judged samples larger than this may be a change of
# mode (issue 11's same-mode tolerance); the emulated bench moves < 1 mm and < 0.5° per sample.
JUMP_MM = 10.0
JUMP_RAD = math.radians(3.0)
# Device time between two checks of one track (~5 ms of forward_all each on the 3-RPR: a 14 s
# session gets ~7 beside its jumps, an hour at any rate 1800, about 9 s of a 200 s replay).
CHECK_INTERVAL_S = 2.0
WINDOW_S = 10.0
MAX_CHECKS_PER_WINDOW = 16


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


@dataclass(frozen=True)
class NrCheckState:
    """What the scan carries from one block to the next: the last judged NR pose, the verdict in
    force, the device time of the last check, and the budget window's index and checks spent."""

    last_pose: np.ndarray | None = None
    verdict: int = NR_OK
    last_check_s: float = -math.inf
    window: int = -1
    spent: int = 0


def _jumps(mech, poses, previous) -> np.ndarray:
    """(M,) bool: each judged pose (M, n_pose) moved by more than a mode's tolerance from the
    one before it (`previous` before the first; None: the first is a jump)."""
    if poses.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    ang = _angular(mech)
    before = np.concatenate([poses[:1] if previous is None else previous[None, :], poses[:-1]])
    step = np.abs(poses - before)
    step[:, ang] = np.abs((step[:, ang] + math.pi) % (2 * math.pi) - math.pi)
    jump = np.any(step[:, ~ang] > JUMP_MM, axis=1) | np.any(step[:, ang] > JUMP_RAD, axis=1)
    if previous is None:
        jump[0] = True
    return jump


def nr_status_step(mech, t_s, lengths_mm, nr_pose, truth_pose, converged, state: NrCheckState | None = None,
                   check_interval_s: float = CHECK_INTERVAL_S):
    """(status (N,) int8 codes NR_*, checked (N,) bool: where forward_all was solved, the state
    for the next block) of N consecutive samples.

    `t_s` (N,) device time (s, the recording's one origin in every block), `lengths_mm` (N,
    n_act) the potentiometer lengths NR solved, `nr_pose` and `truth_pose` (N, n_pose) in the
    core's units, `converged` (N,) NR's own flag."""
    t_s, lengths_mm, nr_pose, truth_pose = (np.asarray(a, dtype=float) for a in (t_s, lengths_mm, nr_pose, truth_pose))
    converged = np.asarray(converged, dtype=bool)
    st = state or NrCheckState()
    n = len(converged)
    status = np.full(n, NR_OK, dtype=np.int8)
    status[~converged] = NR_NOT_CONVERGED
    finite = np.all(np.isfinite(nr_pose), axis=1) & np.all(np.isfinite(lengths_mm), axis=1)
    has_truth = np.all(np.isfinite(truth_pose), axis=1)
    status[converged & ~finite] = NR_NOT_CONVERGED
    usable = converged & finite
    status[usable & ~has_truth] = NR_NO_TRUTH
    checked = np.zeros(n, dtype=bool)
    idx = np.flatnonzero(usable & has_truth)
    if idx.size == 0:
        return status, checked, st
    tj = t_s[idx]
    jump_at = np.flatnonzero(_jumps(mech, nr_pose[idx], st.last_pose))
    verdict, last_check, window, spent = st.verdict, st.last_check_s, st.window, st.spent
    resume = -math.inf  # the budget of the current window is spent until then
    pos, j = 0, 0
    while True:
        # max(.., pos): every pass moves on, even over device time that steps back (a reboot)
        periodic = max(int(np.searchsorted(tj, max(last_check + check_interval_s, resume), side="left")), pos)
        while j < jump_at.size and jump_at[j] < pos:
            j += 1
        nxt = jump_at[j] if j < jump_at.size else idx.size
        e = min(periodic, int(nxt))
        if e >= idx.size:
            break
        status[idx[pos:e]] = verdict
        is_jump = j < jump_at.size and e == jump_at[j]
        i = int(idx[e])
        w = math.floor(t_s[i] / WINDOW_S)
        if w != window:
            window, spent = w, 0
        if spent < MAX_CHECKS_PER_WINDOW:
            wrong = mode_is_wrong(mech, lengths_mm[i], nr_pose[i], truth_pose[i])
            spent += 1
            checked[i] = True
            last_check = float(t_s[i])
            if wrong is not None:
                verdict = NR_WRONG_MODE if wrong else NR_OK
            elif is_jump:
                verdict = NR_UNCHECKED
        else:
            resume = (w + 1) * WINDOW_S
            if is_jump:
                verdict = NR_UNCHECKED
        status[i] = verdict
        pos = e + 1
        if is_jump:
            j += 1
    status[idx[pos:]] = verdict
    return status, checked, NrCheckState(nr_pose[idx[-1]].copy(), verdict, last_check, window, spent)


def nr_status(mech, t_s, lengths_mm, nr_pose, truth_pose, converged, check_interval_s: float = CHECK_INTERVAL_S):
    """`nr_status_step` over a whole recording: (status (N,) int8 codes NR_*, checked (N,) bool)."""
    status, checked, _ = nr_status_step(mech, t_s, lengths_mm, nr_pose, truth_pose, converged, None,
                                        check_interval_s)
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
    for code in _COUNTED:
        name = NR_STATUS_NAMES[code]
        out[name] = {"samples": int(np.sum(status == code)), "ranges_s": time_ranges(t_s, status == code)}
    return out


_COUNTED = (NR_NOT_CONVERGED, NR_WRONG_MODE, NR_NO_TRUTH, NR_UNCHECKED)


class NrStatusCounts:
    """`nr_status_metrics` summed over consecutive blocks: `add` each block's (t_s, status,
    checked); a run of one code across a cut is one range, as in one pass."""

    def __init__(self):
        self.samples = self.checked = 0
        self.counts = {code: 0 for code in _COUNTED}
        self.ranges: dict[int, list] = {code: [] for code in _COUNTED}
        self._last = None  # the previous block's last code

    def add(self, t_s, status, checked) -> None:
        status = np.asarray(status)
        if status.size == 0:
            return
        self.samples += int(status.size)
        self.checked += int(np.sum(checked))
        for code in _COUNTED:
            flagged = status == code
            self.counts[code] += int(np.sum(flagged))
            runs = time_ranges(t_s, flagged)
            if runs and self._last == code and flagged[0]:
                self.ranges[code][-1][1] = runs.pop(0)[1]
            self.ranges[code] += runs
        self._last = int(status[-1])

    def section(self) -> dict:
        out = {"samples": self.samples, "checked_against_all_modes": self.checked,
               "codes": {name: code for code, name in NR_STATUS_NAMES.items()}}
        for code in _COUNTED:
            out[NR_STATUS_NAMES[code]] = {"samples": self.counts[code], "ranges_s": [list(r) for r in self.ranges[code]]}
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
    unchecked = section.get("unchecked", {}).get("samples", 0)
    return (f"NR over {section['samples']} samples: {parts[0]}; {parts[1]} (its mode checked against every real "
            f"assembly mode of the lengths at {section['checked_against_all_modes']} samples"
            + (f"; {unchecked} after a jump left unchecked by the check budget" if unchecked else "") + ")")
