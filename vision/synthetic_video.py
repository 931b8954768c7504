"""The synthetic camera's files: a rendered video through OpenCV (mp4v or MJPG), its truth JSON
(format hil-vision-truth/1: every frame's pose, marker centres, visibility) and its per-frame
timestamps, and the truth file read back as arrays (`load_truth`), for `hil vision render` and
the tests and benchmarks that need a video with exact ground truth."""

from __future__ import annotations

import json
from contextlib import contextmanager
from pathlib import Path
from typing import Callable

import numpy as np

from vision.errors import VisionError
from vision.lazy import lazy_module
from vision.synthetic import FrameTruth, PoseSource, SyntheticCamera
from vision.textfile import read_text
from vision.video import timestamps_path, write_timestamps

cv2 = lazy_module("cv2")  # OpenCV takes ~0.3 s to import: loaded at its first use


def truth_to_dict(truths: list[FrameTruth]) -> dict:
    return {
        "t_s": [t.t_s for t in truths],
        "x_mm": [float(t.pose[0]) for t in truths],
        "y_mm": [float(t.pose[1]) for t in truths],
        "gamma_deg": [float(t.pose[2]) for t in truths],
        "markers_px": [t.to_dict()["markers_px"] for t in truths],
        "visible_fraction": [t.visible_fraction.tolist() for t in truths],
        "projected_px": [t.projected_px.tolist() for t in truths],
    }


@contextmanager
def truth_file_errors(path, what: str, malformed: tuple = (json.JSONDecodeError, AttributeError)):
    """Each way a truth file can fail to read as one VisionError naming `path`: unreadable, not
    `what` (`malformed`: the exceptions that mean so), nested too deeply, a missing key."""
    try:
        yield
    except OSError as exc:
        raise VisionError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except malformed as exc:
        raise VisionError(f"{path}: not a {what} file ({exc})") from None
    except RecursionError:
        raise VisionError(f"{path}: not a {what} file (nested too deeply)") from None
    except KeyError as exc:
        raise VisionError(f"{path}: missing key {exc.args[0]!r}") from None


def load_truth(path) -> dict:
    """Read a truth file written by :func:`render_video` into numpy arrays."""
    with truth_file_errors(path, "truth JSON"):
        doc = json.loads(read_text(path, VisionError))
        if doc.get("format") != "hil-vision-truth/1":
            raise VisionError(f"{path}: key 'format' must be 'hil-vision-truth/1'")
        frames = doc["frames"]
        out = dict(doc)
        for key in ("t_s", "x_mm", "y_mm", "gamma_deg"):
            out[key] = np.asarray(frames[key], dtype=float)
        out["markers_px"] = np.array(
            [[[np.nan, np.nan] if p is None else p for p in frame] for frame in frames["markers_px"]], dtype=float
        )
        out["visible_fraction"] = np.asarray(frames["visible_fraction"], dtype=float)
        out["projected_px"] = np.asarray(frames["projected_px"], dtype=float)
    return out


def write_frames(camera, path: Path, times: np.ndarray, pose_at, *, fourcc: str, fps: float | None,
                 progress: Callable[[int], None] | None, mjpeg_quality: int) -> tuple[list, float]:
    """Render `camera` (planar or spatial: anything with `render(pose_at, t_s)` and
    `camera.image_size`) at `times` into a video file through OpenCV; the frames' truths and
    the frame rate used (the median spacing of `times` when `fps` is None)."""
    if fps is None:
        fps = 1.0 / float(np.median(np.diff(times))) if times.size > 1 else 60.0
    w, h = camera.camera.image_size
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), float(fps), (w, h))
    if not writer.isOpened():
        raise VisionError(f"{path}: OpenCV cannot open a {fourcc} video writer")
    if fourcc == "MJPG":
        writer.set(cv2.VIDEOWRITER_PROP_QUALITY, float(mjpeg_quality))
    truths = []
    try:
        for i, t in enumerate(times):
            frame, truth = camera.render(lambda tr, t=t: pose_at(t + np.asarray(tr)), float(t))
            writer.write(frame)
            truths.append(truth)
            if progress is not None:
                progress(i + 1)
    finally:
        writer.release()
    return truths, fps


def render_video(
    camera: SyntheticCamera,
    path,
    times_s,
    pose_at: PoseSource,
    *,
    fourcc: str = "mp4v",
    fps: float | None = None,
    truth_path=None,
    progress: Callable[[int], None] | None = None,
    mjpeg_quality: int = 90,
):
    """Render frames at ``times_s`` of trajectory ``pose_at(t_s)`` into a video file.

    Writes the video (``fourcc`` mp4v or MJPG through OpenCV), a truth JSON (default
    ``PATH.truth.json``) and per-frame timestamps (``PATH.timestamps.csv``).
    Returns the list of :class:`FrameTruth`.
    """
    path = Path(path)
    times = np.asarray(times_s, dtype=float)
    truths, fps = write_frames(camera, path, times, pose_at, fourcc=fourcc, fps=fps, progress=progress,
                               mjpeg_quality=mjpeg_quality)
    truth_path = Path(truth_path) if truth_path else path.with_name(path.name + ".truth.json")
    doc = {
        "format": "hil-vision-truth/1",
        "video": path.name,
        "fps": fps,
        "seed": camera.seed,
        "marker_diameter_mm": camera.geometry.marker_diameter_mm,
        "camera": camera.camera.to_dict(),
        "effects": camera.effects.to_dict(),
        "frames": truth_to_dict(truths),
    }
    truth_path.write_text(json.dumps(doc))
    write_timestamps(timestamps_path(path), times)
    return truths
