"""The optical ground-truth pipeline: frames → detect → label → calibrate → pose.

``track(frames, rig, calibration)`` runs it over a video file or any iterable of
``(t_s, image)`` and returns a :class:`PoseTrack`; :class:`FrameTracker` is the same
per-frame step for live use. After the first fix only small windows around the
predicted joints are examined at full resolution; the full frame is searched (at
reduced resolution first) when the track is new, lost or incomplete.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from vision.calibration import Calibration
from vision.detect import DetectorConfig, blobs_to_array, refine_window, search_frame
from vision.errors import VisionError
from vision.geometry import RigGeometry
from vision.identify import DEGRADED, INVALID, OK, JointTracker, TrackerConfig
from vision.video import VideoFrame, iter_frames

CSV_COLUMNS = ("t_s", "x_mm", "y_mm", "gamma_deg", "quality", "residual_mm")


@dataclass(frozen=True)
class FrameResult:
    t_s: float
    pose: np.ndarray  # (3,) x_mm, y_mm, gamma_deg; NaN when invalid
    quality: str
    residual_mm: float
    markers_px: np.ndarray  # (3, 2) labelled marker centroids, NaN where missing
    n_candidates: int
    full_search: bool


@dataclass
class PoseTrack:
    """Per-frame optical poses: arrays over frames."""

    t_s: np.ndarray
    x_mm: np.ndarray
    y_mm: np.ndarray
    gamma_deg: np.ndarray
    quality: np.ndarray  # str: ok / degraded / invalid
    residual_mm: np.ndarray
    markers_px: np.ndarray  # (N, 3, 2)
    unreadable: list = field(default_factory=list)  # [(frame index, message)]

    def __len__(self) -> int:
        return int(self.t_s.size)

    @property
    def pose(self) -> np.ndarray:
        return np.column_stack([self.x_mm, self.y_mm, self.gamma_deg])

    def counts(self) -> dict:
        return {q: int(np.sum(self.quality == q)) for q in (OK, DEGRADED, INVALID)} | {"unreadable": len(self.unreadable)}

    def write_csv(self, path) -> None:
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(CSV_COLUMNS)
            for i in range(len(self)):
                w.writerow(
                    [
                        f"{self.t_s[i]:.6f}",
                        csv_number(self.x_mm[i], 4),
                        csv_number(self.y_mm[i], 4),
                        csv_number(self.gamma_deg[i], 4),
                        self.quality[i],
                        csv_number(self.residual_mm[i], 4),
                    ]
                )


def csv_number(v, digits):
    """A pose CSV's number: fixed digits, "nan" for a missing value."""
    return "nan" if not math.isfinite(v) else f"{v:.{digits}f}"


def read_pose_csv(path, columns: tuple[str, ...] = CSV_COLUMNS) -> dict:
    """Read a POSES.csv written by :meth:`PoseTrack.write_csv` (or a spatial track's, with its
    `columns`) into arrays: numbers as floats, `quality` as strings."""
    cols = {c: [] for c in columns}
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        if tuple(reader.fieldnames or ()) != columns:
            raise VisionError(f"{path}: expected columns {','.join(columns)}, got {reader.fieldnames}")
        for row in reader:
            for c in columns:
                cols[c].append(row[c])
    out = {c: np.asarray(cols[c], dtype=float) for c in columns if c != "quality"}
    out["quality"] = np.asarray(cols["quality"], dtype=str)
    return out


class FrameTracker:
    """Detect, label and fit one frame at a time, keeping the track between frames."""

    def __init__(
        self,
        rig,
        calibration: Calibration,
        detector: DetectorConfig | None = None,
        tracker: TrackerConfig | None = None,
        roi_margin_mm: float = 3.0,
    ):
        self.geometry = RigGeometry.from_rig(rig)
        self.calibration = calibration
        self._detector = detector
        self.tracker = JointTracker(self.geometry.platform_joints_mm, tracker or TrackerConfig(), self.geometry.workspace)
        self.roi_margin_mm = roi_margin_mm
        self._half_px = None

    def _setup(self, image):
        h, w = image.shape[:2]
        mm_per_px = self.calibration.mm_per_px_at(((w - 1) / 2, (h - 1) / 2))
        if self._detector is None:
            self._detector = DetectorConfig(marker_radius_px=self.geometry.marker_diameter_mm / 2 / mm_per_px)
        self._half_px = self._detector.window_half_px + int(math.ceil(self.roi_margin_mm / mm_per_px))

    @property
    def detector(self) -> DetectorConfig | None:
        return self._detector

    def process(self, t_s: float, image: np.ndarray) -> FrameResult:
        if self._half_px is None:
            self._setup(image)
        cfg = self._detector
        predicted = self.tracker.predicted_joints_mm(t_s)
        full = True
        labelling = None
        cand_px = np.empty((0, 2))
        if predicted is not None:
            found = []
            for p in self.calibration.mm_to_px(predicted):
                blob = refine_window(image, p, cfg, self._half_px)
                if blob is not None and all((blob.u_px - b.u_px) ** 2 + (blob.v_px - b.v_px) ** 2 > 1.0 for b in found):
                    found.append(blob)
            cand_px = blobs_to_array(found)
            if len(found) == 3:
                labelling = self.tracker.label(t_s, self.calibration.px_to_mm(cand_px))
                full = labelling.quality != OK
        if full:
            cand_px = blobs_to_array(search_frame(image, cfg))
            labelling = self.tracker.label(t_s, self.calibration.px_to_mm(cand_px))
        self.tracker.commit(t_s, labelling)
        markers = np.full((3, 2), np.nan)
        for k, c in enumerate(labelling.candidate_of_joint):
            if c >= 0:
                markers[k] = cand_px[c]
        return FrameResult(float(t_s), labelling.pose, labelling.quality, labelling.residual_mm, markers, len(cand_px), full)

    def skip(self, t_s: float) -> FrameResult:
        """An unreadable frame: invalid, and the track coasts."""
        return FrameResult(float(t_s), np.full(3, np.nan), INVALID, math.nan, np.full((3, 2), np.nan), 0, False)


def track(
    frames,
    rig,
    calibration: Calibration,
    *,
    fps: float | None = None,
    detector: DetectorConfig | None = None,
    tracker: TrackerConfig | None = None,
    progress: Callable[[VideoFrame, FrameResult], None] | None = None,
) -> PoseTrack:
    """Run the pipeline over a video path or an iterable of (t_s, image) → PoseTrack."""
    step = FrameTracker(rig, calibration, detector, tracker)
    results = []
    unreadable = []
    for frame in iter_frames(frames, fps=fps):
        if frame.image is None:
            result = step.skip(frame.t_s)
            unreadable.append((frame.index, frame.error))
        else:
            result = step.process(frame.t_s, frame.image)
        results.append(result)
        if progress is not None:
            progress(frame, result)
    n = len(results)
    return PoseTrack(
        t_s=np.array([r.t_s for r in results], dtype=float),
        x_mm=np.array([r.pose[0] for r in results], dtype=float),
        y_mm=np.array([r.pose[1] for r in results], dtype=float),
        gamma_deg=np.array([r.pose[2] for r in results], dtype=float),
        quality=np.array([r.quality for r in results], dtype="<U8") if n else np.empty(0, dtype="<U8"),
        residual_mm=np.array([r.residual_mm for r in results], dtype=float),
        markers_px=np.array([r.markers_px for r in results], dtype=float).reshape(n, 3, 2),
        unreadable=unreadable,
    )
