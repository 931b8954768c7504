"""Labelling detected markers as platform joints 1–3 and tracking them across frames.

Per frame, with candidate positions in base-frame millimetres:
1. If the track is alive, predict the pose (constant velocity over the last two fixes),
   predict each joint, and assign candidates to joints by minimum total distance
   (Hungarian) inside a gate that widens with the time since the last fix.
   The assignment must then fit the platform rigidly (residual ≤ tolerance); a third
   point that spoils the fit is dropped as spurious.
2. Otherwise (first frame, lost track, or a failed check) acquire: try every ordered
   triple of candidates against the platform triangle. Distances alone cannot tell
   joints 2 and 3 of an isosceles triangle apart, but the fit allows proper rotations
   only, so the mirrored labelling leaves a large residual. Two candidates alone are
   ambiguous without history; they are accepted only when the prediction, or else
   the rig's workspace, leaves exactly one labelling.
Quality: ``ok`` with 3 labelled joints, ``degraded`` with 2, ``invalid`` with fewer.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from vision.pose import fit_rigid_2d

OK, DEGRADED, INVALID = "ok", "degraded", "invalid"
QUALITY_NAMES = (OK, DEGRADED, INVALID)


@dataclass(frozen=True)
class TrackerConfig:
    residual_tol_mm: float = 1.5  # rigid-fit RMS above which a labelling is rejected
    gate_mm: float = 8.0  # assignment gate right after a fix
    max_speed_mm_s: float = 250.0  # widens the gate while coasting
    max_coast_s: float = 0.5  # after this long without a fix, re-acquire from scratch
    workspace_margin_mm: float = 10.0
    workspace_margin_deg: float = 10.0
    max_acquire_candidates: int = 20


@dataclass(frozen=True)
class Labelling:
    """Result of one frame: which candidate is joint k (−1 if none), pose, quality."""

    candidate_of_joint: np.ndarray  # (3,) int
    pose: np.ndarray  # (3,) x_mm, y_mm, gamma_deg (NaN if invalid)
    residual_mm: float
    quality: str


@dataclass
class JointTracker:
    """Labels and tracks the platform joints; state is the recent fixes only."""

    platform_mm: np.ndarray  # (3, 2) joints in {2}
    config: TrackerConfig = TrackerConfig()
    workspace: dict = field(default_factory=dict)
    _fixes: list = field(default_factory=list)  # [(t_s, pose with gamma in rad)]

    def __post_init__(self):
        self.platform_mm = np.asarray(self.platform_mm, dtype=float).reshape(3, 2)

    # --- prediction ------------------------------------------------------------------

    def predicted_pose(self, t_s: float):
        """Predicted (x_mm, y_mm, gamma_rad) at t_s, or None when the track is lost."""
        if not self._fixes:
            return None
        t1, p1 = self._fixes[-1]
        if t_s - t1 > self.config.max_coast_s:
            return None
        if len(self._fixes) < 2:
            return p1
        t0, p0 = self._fixes[-2]
        if t1 - t0 <= 0 or t1 - t0 > self.config.max_coast_s:
            return p1
        rate = (p1 - p0) / (t1 - t0)
        rate[2] = math.remainder(p1[2] - p0[2], 2 * math.pi) / (t1 - t0)
        return p1 + rate * (t_s - t1)

    def predicted_joints_mm(self, t_s: float):
        pose = self.predicted_pose(t_s)
        return None if pose is None else self._joints(pose)

    def _joints(self, pose):
        c, s = math.cos(pose[2]), math.sin(pose[2])
        R = np.array([[c, -s], [s, c]])
        return self.platform_mm @ R.T + pose[:2]

    def reset(self):
        self._fixes.clear()

    # --- labelling -------------------------------------------------------------------

    def update(self, t_s: float, candidates_mm) -> Labelling:
        """Label one frame's candidates and keep the fix for the next prediction."""
        labelling = self.label(t_s, candidates_mm)
        self.commit(t_s, labelling)
        return labelling

    def label(self, t_s: float, candidates_mm) -> Labelling:
        """Label one frame's candidates without changing the track."""
        cand = np.asarray(candidates_mm, dtype=float).reshape(-1, 2)
        predicted = self.predicted_pose(t_s)
        result = None
        if predicted is not None and len(cand) >= 2:
            result = self._gated(t_s, cand, predicted)
        if result is None and len(cand) >= 2:
            result = self._acquire(cand, predicted)
        if result is None:
            return Labelling(np.full(3, -1), np.full(3, np.nan), math.nan, INVALID)
        assignment, pose, residual = result
        n = int((assignment >= 0).sum())
        quality = OK if n == 3 else DEGRADED
        return Labelling(assignment, np.array([pose[0], pose[1], math.degrees(pose[2])]), float(residual), quality)

    def commit(self, t_s: float, labelling: Labelling) -> None:
        if labelling.quality == INVALID:
            return
        pose = labelling.pose.astype(float).copy()
        pose[2] = math.radians(pose[2])
        self._fixes.append((float(t_s), pose))
        del self._fixes[:-2]

    def _fit(self, cand, assignment):
        used = assignment >= 0
        meas = np.where(used[:, None], cand[np.where(used, assignment, 0)], np.nan)
        pose, residual = fit_rigid_2d(self.platform_mm, meas, used.astype(float))
        return pose, float(residual)

    def _gated(self, t_s, cand, predicted):
        joints = self._joints(predicted)
        since = t_s - self._fixes[-1][0]
        gate = self.config.gate_mm + self.config.max_speed_mm_s * max(since, 0.0)
        dist = np.hypot(cand[:, None, 0] - joints[None, :, 0], cand[:, None, 1] - joints[None, :, 1])
        assignment = np.full(3, -1)
        nearest = dist.argmin(axis=0)
        if len(set(nearest.tolist())) == 3 and np.all(dist.argmin(axis=1)[nearest] == np.arange(3)):
            # Each joint's nearest candidate has that joint as its nearest: the minimum-cost
            # assignment, without the general solver.
            pairs = zip(nearest.tolist(), range(3))
        else:
            from scipy.optimize import linear_sum_assignment  # scipy takes ~1 s to import: only its callers pay, not `hil --help`

            pairs = zip(*linear_sum_assignment(np.where(dist <= gate, dist, 1e6)))
        for r, c in pairs:
            if dist[r, c] <= gate:
                assignment[c] = r
        if (assignment >= 0).sum() < 2:
            return None
        pose, residual = self._fit(cand, assignment)
        if residual <= self.config.residual_tol_mm:
            return assignment, pose, residual
        if (assignment >= 0).sum() == 3:
            best = None
            for drop in range(3):
                trial = assignment.copy()
                trial[drop] = -1
                p, r = self._fit(cand, trial)
                if r <= self.config.residual_tol_mm and (best is None or r < best[2]):
                    best = (trial, p, r)
            return best
        return None

    def _acquire(self, cand, predicted):
        cfg = self.config
        if len(cand) > cfg.max_acquire_candidates:
            if predicted is None:
                cand_idx = np.arange(cfg.max_acquire_candidates)
            else:
                centre = self._joints(predicted).mean(axis=0)
                cand_idx = np.argsort(np.hypot(*(cand - centre).T))[: cfg.max_acquire_candidates]
        else:
            cand_idx = np.arange(len(cand))
        if len(cand_idx) >= 3:
            triples = np.array(list(itertools.permutations(cand_idx, 3)))
            poses, residuals = fit_rigid_2d(self.platform_mm, cand[triples])
            ok = residuals <= cfg.residual_tol_mm
            if ok.any():
                if predicted is not None:
                    score = residuals + np.hypot(*(poses[:, :2] - predicted[:2]).T)
                else:
                    score = residuals
                k = int(np.argmin(np.where(ok, score, np.inf)))
                return triples[k].copy(), poses[k], float(residuals[k])
        # Pairs: every ordered pair of candidates as every pair of joints.
        hyps = []
        for i, j in itertools.permutations(cand_idx, 2):
            for a, b in itertools.combinations(range(3), 2):
                hyps.append((a, b, i, j))
        if not hyps:
            return None
        hyps = np.array(hyps)
        model = self.platform_mm[hyps[:, :2]]
        meas = cand[hyps[:, 2:]]
        poses, residuals = fit_rigid_2d(model, meas)
        ok = residuals <= cfg.residual_tol_mm
        if predicted is not None:
            dpos = np.hypot(*(poses[:, :2] - predicted[:2]).T)
            dang = np.abs(np.remainder(poses[:, 2] - predicted[2] + math.pi, 2 * math.pi) - math.pi)
            ok &= (dpos <= cfg.gate_mm * 2) & (dang <= math.radians(10.0))
        elif self.workspace:
            ok &= self._in_workspace(poses)
        else:
            return None
        if not ok.any():
            return None
        chosen = np.flatnonzero(ok)
        # The same physical labelling can appear once per candidate order; keep distinct poses.
        distinct = []
        for k in chosen:
            if not any(np.hypot(*(poses[k, :2] - poses[d, :2])) < 2 * cfg.residual_tol_mm for d in distinct):
                distinct.append(k)
        if len(distinct) != 1:
            return None
        k = distinct[0]
        assignment = np.full(3, -1)
        assignment[hyps[k, 0]] = hyps[k, 2]
        assignment[hyps[k, 1]] = hyps[k, 3]
        return assignment, poses[k], float(residuals[k])

    def _in_workspace(self, poses):
        cfg = self.config
        ok = np.ones(len(poses), bool)
        for col, name, margin, scale in (
            (0, "x_mm", cfg.workspace_margin_mm, 1.0),
            (1, "y_mm", cfg.workspace_margin_mm, 1.0),
            (2, "gamma_deg", cfg.workspace_margin_deg, 180.0 / math.pi),
        ):
            if name in self.workspace:
                lo, hi = self.workspace[name]
                v = poses[:, col] * scale
                ok &= (v >= lo - margin) & (v <= hi + margin)
        return ok
