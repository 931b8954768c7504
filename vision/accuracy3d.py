"""Errors of a 3-D optical track against the synthetic camera's exact truth (pure numpy).

Position error: the distance between estimated and true body origins (mm). Orientation
error: the angle of R_est·R_trueᵀ (deg), the rotation between the two frames, which does not
depend on the Euler convention. A label swap is a labelled blob nearer another marker's
true image than its own.
"""

from __future__ import annotations

import numpy as np

from vision.errors import VisionError
from vision.markers3d import MarkerLayout


def errors_vs_truth(track, truth: dict, layout: MarkerLayout, source: str = "truth") -> dict:
    n = min(len(track), truth["t_s"].size)
    if n == 0:
        raise VisionError(f"{source}: no frames to compare")
    missing = [k for k in layout.edge_names if k not in truth]
    if missing:
        raise VisionError(f"{source}: missing key {missing[0]!r} (truth of another rig?)")
    true_pose = layout.from_edge(np.column_stack([truth[k][:n] for k in layout.edge_names]))
    est = track.pose[:n]
    ok = np.all(np.isfinite(est), axis=1)
    if not ok.any():
        raise VisionError(f"{source}: no valid pose to compare")
    R_e, o_e = layout.body_transform(est[ok])
    R_t, o_t = layout.body_transform(true_pose[ok])
    pos = np.linalg.norm(o_e - o_t, axis=1)
    rel = np.einsum("nij,nkj->nik", R_e, R_t)
    angle = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1.0, 1.0)))
    coord = est[ok] - true_pose[ok]
    coord[:, layout.angular] = np.degrees(coord[:, layout.angular])
    swaps = 0
    tm = truth["markers_px"][:n]
    if tm.shape[1:] == track.markers_px.shape[1:]:
        lab = track.markers_px[:n]
        d = np.linalg.norm(lab[:, :, None, :] - tm[:, None, :, :], axis=-1)  # (n, labelled, true)
        own = np.diagonal(d, axis1=1, axis2=2)
        other = np.where(np.eye(d.shape[1], dtype=bool), np.inf, d)
        other = np.where(np.isnan(other), np.inf, other).min(axis=2)
        swaps = int(np.sum(np.any(np.isfinite(own) & (other < own), axis=1)))
    return {
        "frames": int(ok.sum()),
        "position_rms_mm": float(np.sqrt(np.mean(pos**2))),
        "position_max_mm": float(pos.max()),
        "orientation_rms_deg": float(np.sqrt(np.mean(angle**2))),
        "orientation_max_deg": float(angle.max()),
        "rms_by_coordinate": {k: float(np.sqrt(np.mean(coord[:, i] ** 2))) for i, k in enumerate(layout.edge_names)},
        "label_swap_frames": swaps,
    }
