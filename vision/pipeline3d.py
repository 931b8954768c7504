"""The 3-D optical pipeline: frames → detect → label by 3-D layout → PnP → body pose.

``track3d(frames, rig, calibration)`` runs it over a video file or any iterable of
``(t_s, image)`` and returns a :class:`PoseTrack3D`; :class:`FrameTracker3D` is the per-frame
step. Poses are the kind's internal units (mm, rad) in ``pose_coordinates`` order.

Per frame:
1. Predict the pose (constant velocity over the last two fixes) and each marker's pixel;
   look for a blob in a small window around each prediction. Without a prediction (first
   frame, lost track) search the whole frame and predict from the workspace centre.
2. Pair markers with blobs, nearest first, inside a gate (px). On acquisition the pairs may
   hold a distractor: ``cv2.solvePnPRansac`` keeps the consistent ones.
3. PnP (SQPnP, or LM from the predicted pose), refined by LM; a marker reprojecting farther
   than ``outlier_px`` is dropped while more than four remain; then every blob is paired
   again with the fitted projection and the fit repeated.
4. The camera-frame body pose goes to the base frame through the calibration's extrinsics
   and to the kind's pose coordinates by a Gauss-Newton fit of its markers
   (vision.markers3d), and the covariance from the pixel Jacobian (vision.pnp).

Quality: ``ok`` with ≥ 4 markers fitted within ``residual_tol_px``; ``degraded`` with 3,
when the prediction picks the pose (LM from it); ``invalid`` otherwise. The 3-D layout
labels the markers: it is neither coplanar nor symmetric (the rig file's check), so a
wrong labelling, mirrored or turned, leaves a large residual and is rejected.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from vision.camera_calibration import CameraCalibration
from vision.detect import DetectorConfig, blobs_to_array, refine_window, search_frame
from vision.errors import VisionError
from vision.identify import DEGRADED, INVALID, OK
from vision.lazy import lazy_module
from vision.markers3d import MarkerLayout
from vision.pipeline import csv_number, read_pose_csv
from vision.pnp import pose_covariance, rms_px, solve_pnp, solve_pnp_ransac
from vision.video import VideoFrame, iter_frames

cv2 = lazy_module("cv2")  # OpenCV takes ~0.3 s to import: loaded at its first use


@dataclass(frozen=True)
class Tracker3DConfig:
    residual_tol_px: float = 1.5  # RMS reprojection error above which a fit is rejected
    outlier_px: float = 3.0  # a marker reprojecting farther is dropped (while > 4 remain)
    gate_px: float = 10.0  # pairing gate right after a fix
    max_speed_px_s: float = 1500.0  # widens the gate while coasting
    max_coast_s: float = 0.5  # after this long without a fix, acquire from scratch
    ransac_px: float = 4.0  # RANSAC inlier threshold on acquisition


@dataclass(frozen=True)
class FrameResult3D:
    t_s: float
    pose: np.ndarray  # (n_pose,) mm, rad; NaN when invalid
    quality: str
    residual_px: float
    n_markers: int  # markers in the fit
    covariance: np.ndarray  # (n_pose, n_pose) mm, rad; NaN without redundancy
    markers_px: np.ndarray  # (M, 2) labelled blobs, NaN where not found
    full_search: bool


@dataclass
class PoseTrack3D:
    """Per-frame optical poses: arrays over frames (internal units)."""

    edge_names: tuple[str, ...]
    angular: np.ndarray
    t_s: np.ndarray
    pose: np.ndarray  # (N, n_pose)
    quality: np.ndarray
    residual_px: np.ndarray
    n_markers: np.ndarray
    covariance: np.ndarray  # (N, n_pose, n_pose)
    markers_px: np.ndarray  # (N, M, 2)
    unreadable: list = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.t_s.size)

    @property
    def columns(self) -> tuple[str, ...]:
        return ("t_s",) + self.edge_names + ("quality", "residual_px")

    def pose_edge(self) -> np.ndarray:
        out = self.pose.copy()
        out[:, self.angular] = np.degrees(out[:, self.angular])
        return out

    def sigma_edge(self) -> np.ndarray:
        """Standard deviations (N, n_pose) from the covariance, mm and deg."""
        sd = np.sqrt(np.clip(np.diagonal(self.covariance, axis1=1, axis2=2), 0, None))
        sd[:, self.angular] = np.degrees(sd[:, self.angular])
        return sd

    def counts(self) -> dict:
        return {q: int(np.sum(self.quality == q)) for q in (OK, DEGRADED, INVALID)} | {"unreadable": len(self.unreadable)}

    def write_csv(self, path) -> None:
        edge = self.pose_edge()
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(self.columns)
            for i in range(len(self)):
                w.writerow([f"{self.t_s[i]:.6f}"] + [csv_number(v, 5) for v in edge[i]] + [self.quality[i], csv_number(self.residual_px[i], 4)])


def read_pose_csv3d(path, edge_names) -> dict:
    """Read a POSES.csv of :meth:`PoseTrack3D.write_csv` (edge units) into arrays."""
    return read_pose_csv(path, ("t_s",) + tuple(edge_names) + ("quality", "residual_px"))


def _pair(pred_px, cand_px, gate_px):
    """Markers ↔ blobs, nearest pairs first, each at most once, within the gate: (marker
    indices, blob indices). The gate is far below the markers' spacing in the image, so
    this greedy pairing is the optimal assignment."""
    if len(cand_px) == 0:
        return np.empty(0, int), np.empty(0, int)
    d = np.linalg.norm(pred_px[:, None, :] - cand_px[None, :, :], axis=-1)
    d = np.where(np.isfinite(d), d, np.inf)
    order = np.argsort(d, axis=None)
    used_m, used_c, mi, ci = set(), set(), [], []
    for flat in order:
        m, c = divmod(int(flat), d.shape[1])
        if d[m, c] > gate_px:
            break
        if m in used_m or c in used_c:
            continue
        used_m.add(m)
        used_c.add(c)
        mi.append(m)
        ci.append(c)
    idx = np.argsort(mi)
    return np.asarray(mi, int)[idx], np.asarray(ci, int)[idx]


class FrameTracker3D:
    """Detect, label and fit one frame at a time, keeping the track between frames."""

    def __init__(self, rig, calibration: CameraCalibration, detector: DetectorConfig | None = None,
                 config: Tracker3DConfig | None = None):
        if not isinstance(calibration, CameraCalibration):
            raise VisionError(
                f"{getattr(calibration, 'source', 'calibration')}: a spatial rig needs a camera calibration "
                "(hil vision calibrate --views ...), not a planar one"
            )
        self.layout = MarkerLayout.from_rig(rig)
        self.calibration = calibration
        self.config = config or Tracker3DConfig()
        self.camera = calibration.camera_model()
        self.K = np.asarray(calibration.camera_matrix, dtype=float)
        self.dist = np.asarray(calibration.dist_coeffs, dtype=float)
        self.R_cb = self.camera.R_cam_base
        self.t_cb = self.camera.t_cam_base_mm
        self._fixes: list[tuple[float, np.ndarray]] = []
        self._checked_size = False
        centre = self.layout.positions_base(self.layout.workspace_centre)
        z = self.camera.to_camera(centre)[:, 2]
        if np.any(z <= 0):
            raise VisionError(f"{calibration.source}: the rig's markers at the workspace centre are behind the camera")
        self.marker_radius_px = float(np.mean(self.K[0, 0] * self.layout.diameter_mm / 2 / z))
        self.detector = detector or DetectorConfig(marker_radius_px=self.marker_radius_px)
        # Finite-difference steps of the covariance's Jacobian: 1e-4 mm, 1e-6 rad (both move a
        # marker ~1e-4 mm, far above rounding and far below the pose's own uncertainty).
        self._steps = np.where(self.layout.angular, 1e-6, 1e-4)

    # --- prediction ------------------------------------------------------------------------

    def predicted_pose(self, t_s: float):
        if not self._fixes or t_s - self._fixes[-1][0] > self.config.max_coast_s:
            return None
        t1, p1 = self._fixes[-1]
        if len(self._fixes) < 2:
            return p1.copy()
        t0, p0 = self._fixes[-2]
        if t1 - t0 <= 0:
            return p1.copy()
        return p1 + (p1 - p0) * (t_s - t1) / (t1 - t0)

    def project(self, pose) -> np.ndarray:
        return self.camera.project_points(self.layout.positions_base(pose))

    def _rt_from_pose(self, pose):
        R_bp, o = self.layout.body_transform(pose)
        R_cp = self.R_cb @ R_bp
        return cv2.Rodrigues(R_cp)[0].ravel(), self.R_cb @ o + self.t_cb

    def _pose_from_rt(self, rvec, tvec, guess):
        R_cp = cv2.Rodrigues(np.asarray(rvec, float).reshape(3, 1))[0]
        R_bp = self.R_cb.T @ R_cp
        o = self.R_cb.T @ (np.asarray(tvec, float) - self.t_cb)
        return self.layout.pose_from_transform(R_bp, o, guess)

    # --- one frame ---------------------------------------------------------------------------

    def process(self, t_s: float, image: np.ndarray) -> FrameResult3D:
        if not self._checked_size:
            self.calibration.check_image_size((image.shape[1], image.shape[0]), "video")
            self._checked_size = True
        cfg = self.config
        pred = self.predicted_pose(t_s)
        result = None
        if pred is not None:
            pred_px = self.project(pred)
            coast = t_s - self._fixes[-1][0]
            gate = cfg.gate_px + cfg.max_speed_px_s * max(coast - 1 / 30, 0.0)
            half = self.detector.window_half_px + int(math.ceil(gate))
            found = []
            for p in pred_px:
                blob = refine_window(image, p, self.detector, half)
                if blob is not None and all((blob.u_px - b.u_px) ** 2 + (blob.v_px - b.v_px) ** 2 > 1.0 for b in found):
                    found.append(blob)
            cand = blobs_to_array(found)
            result = self._fit(t_s, cand, pred, pred_px, gate, acquire=False)
            if result.quality != OK:
                result = None
        if result is None:
            cand = blobs_to_array(search_frame(image, self.detector))
            ref = pred if pred is not None else self.layout.workspace_centre
            ref_px = self.project(ref)
            result = self._fit(t_s, cand, pred, ref_px, self._acquire_gate(ref_px), acquire=True, ref=ref)
        if result.quality != INVALID:
            self._fixes = (self._fixes + [(float(t_s), result.pose)])[-2:]
        return result

    def fit_candidates(self, t_s: float, candidates_px) -> FrameResult3D:
        """Steps 2-4 on given blob positions (N, 2) px as an acquisition (no prediction, no
        track kept): for callers with their own detector, and for tests."""
        cand = np.asarray(candidates_px, dtype=float).reshape(-1, 2)
        ref = self.layout.workspace_centre
        ref_px = self.project(ref)
        return self._fit(t_s, cand, None, ref_px, self._acquire_gate(ref_px), acquire=True, ref=ref)

    def _acquire_gate(self, ref_px) -> float:
        """Pairing gate without a track: under half the smallest spacing of the markers'
        predicted images, so a blob pairs with at most the one marker it can be."""
        spacing = np.linalg.norm(ref_px[:, None] - ref_px[None], axis=-1)
        return 0.45 * float(np.min(spacing[~np.eye(len(ref_px), dtype=bool)]))

    def skip(self, t_s: float) -> FrameResult3D:
        """An unreadable frame: invalid, and the track coasts."""
        n = self.layout.workspace_centre.size
        M = self.layout.n_markers
        return FrameResult3D(float(t_s), np.full(n, np.nan), INVALID, math.nan, 0, np.full((n, n), np.nan),
                             np.full((M, 2), np.nan), False)

    def _invalid(self, t_s, full, markers=None):
        r = self.skip(t_s)
        if markers is not None:
            r = FrameResult3D(r.t_s, r.pose, r.quality, r.residual_px, 0, r.covariance, markers, full)
        return r

    def _fit(self, t_s, cand, pred, ref_px, gate, *, acquire: bool, ref=None) -> FrameResult3D:
        cfg = self.config
        obj = self.layout.positions_body_mm
        K, dist = self.K, self.dist
        mi, ci = _pair(ref_px, cand, gate)
        guess = self._rt_from_pose(pred) if pred is not None else None
        sol = None
        # On acquisition a distractor may hold a marker's pair: RANSAC when there are spare
        # pairs to lose (≥ 5) or blobs left over that could have been the right ones.
        if acquire and (len(mi) >= 5 or (len(mi) >= 4 and len(cand) > len(mi))):
            r = solve_pnp_ransac(obj[mi], cand[ci], K, dist, cfg.ransac_px, seed=int(round(t_s * 1e6)) & 0x7FFFFFFF)
            if r is not None:
                sol = (r[0], r[1])
                mi, ci = mi[r[2]], ci[r[2]]
        if len(mi) >= 4 or (len(mi) == 3 and guess is not None):
            sol = solve_pnp(obj[mi], cand[ci], K, dist, sol or guess)
        if sol is None:
            return self._invalid(t_s, acquire, self._markers(mi, ci, cand))
        # Drop the worst marker while it is an outlier and more than four remain.
        rms, err = rms_px(obj[mi], cand[ci], *sol, K, dist)
        while len(mi) > 4 and err.max() > cfg.outlier_px:
            keep = np.arange(len(mi)) != int(np.argmax(err))
            mi, ci = mi[keep], ci[keep]
            sol = solve_pnp(obj[mi], cand[ci], K, dist, sol)
            if sol is None:
                return self._invalid(t_s, acquire)
            rms, err = rms_px(obj[mi], cand[ci], *sol, K, dist)
        # Pair every blob again with the fitted projection: picks up markers the prediction missed.
        fitted_px = cv2.projectPoints(obj.reshape(-1, 1, 3), sol[0], sol[1], K, dist)[0].reshape(-1, 2)
        mi2, ci2 = _pair(fitted_px, cand, cfg.outlier_px)
        if len(mi2) > len(mi):
            sol2 = solve_pnp(obj[mi2], cand[ci2], K, dist, sol)
            if sol2 is not None:
                rms2, err2 = rms_px(obj[mi2], cand[ci2], *sol2, K, dist)
                if rms2 <= cfg.residual_tol_px:
                    mi, ci, sol, rms, err = mi2, ci2, sol2, rms2, err2
        n = len(mi)
        if not (rms <= cfg.residual_tol_px) or n < 3:
            return self._invalid(t_s, acquire, self._markers(mi, ci, cand))
        quality = OK if n >= 4 else DEGRADED
        guess_pose = pred if pred is not None else (ref if ref is not None else self.layout.workspace_centre)
        pose = self._pose_from_rt(sol[0], sol[1], guess_pose)
        cov = self._covariance(pose, mi, cand[ci])
        return FrameResult3D(float(t_s), pose, quality, rms, n, cov, self._markers(mi, ci, cand), acquire)

    def _markers(self, mi, ci, cand):
        out = np.full((self.layout.n_markers, 2), np.nan)
        if len(mi):
            out[mi] = cand[ci]
        return out

    def _covariance(self, pose, mi, observed_px):
        batch = np.vstack([pose, pose + np.diag(self._steps)])
        px = self.camera.project_points(self.layout.positions_base(batch)[:, mi])  # (1 + n, k, 2)
        J = ((px[1:] - px[0]).reshape(len(self._steps), -1) / self._steps[:, None]).T
        return pose_covariance(J, (observed_px - px[0]).ravel(), len(self._steps))


def track3d(frames, rig, calibration: CameraCalibration, *, fps: float | None = None,
            detector: DetectorConfig | None = None, config: Tracker3DConfig | None = None,
            progress: Callable[[VideoFrame, FrameResult3D], None] | None = None) -> PoseTrack3D:
    """Run the 3-D pipeline over a video path or an iterable of (t_s, image) → PoseTrack3D."""
    step = FrameTracker3D(rig, calibration, detector, config)
    results, unreadable = [], []
    for frame in iter_frames(frames, fps=fps):
        if frame.image is None:
            result = step.skip(frame.t_s)
            unreadable.append((frame.index, frame.error))
        else:
            result = step.process(frame.t_s, frame.image)
        results.append(result)
        if progress is not None:
            progress(frame, result)
    L = step.layout
    n, k, M = len(results), L.workspace_centre.size, L.n_markers
    return PoseTrack3D(
        edge_names=L.edge_names,
        angular=L.angular,
        t_s=np.array([r.t_s for r in results], dtype=float),
        pose=np.array([r.pose for r in results], dtype=float).reshape(n, k),
        quality=np.array([r.quality for r in results], dtype="<U8") if n else np.empty(0, dtype="<U8"),
        residual_px=np.array([r.residual_px for r in results], dtype=float),
        n_markers=np.array([r.n_markers for r in results], dtype=int),
        covariance=np.array([r.covariance for r in results], dtype=float).reshape(n, k, k),
        markers_px=np.array([r.markers_px for r in results], dtype=float).reshape(n, M, 2),
        unreadable=unreadable,
    )
