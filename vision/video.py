"""Reading frames with timestamps from a video file, surviving corrupt frames.

Timestamps, in order of preference: ``--fps`` (frame i at i / fps), a
``VIDEO.timestamps.csv`` sidecar (``frame,t_s``, written by the synthetic camera and
by recorders), else the container's presentation time (``CAP_PROP_POS_MSEC``).

Motion-JPEG AVI files are read frame-exactly through their index (vision.avi_mjpeg);
other containers go through OpenCV's FFmpeg backend. There, a frame the decoder cannot produce makes ``VideoCapture.read`` fail while the
stream carries on; such frames are yielded as unreadable (``image is None``) with the
error, and the next good frame's container time tells how many were lost, so frame
numbering and timestamps stay aligned with the file.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from vision.avi_mjpeg import decode_frame, decode_jpeg, open_mjpeg_avi
from vision.errors import VisionError
from vision.lazy import lazy_module

cv2 = lazy_module("cv2")  # OpenCV takes ~0.3 s to import: loaded at its first use


@dataclass(frozen=True)
class VideoFrame:
    index: int
    t_s: float
    image: np.ndarray | None  # BGR uint8, None if the frame could not be decoded
    error: str = ""


def timestamps_path(video_path) -> Path:
    p = Path(video_path)
    return p.with_name(p.name + ".timestamps.csv")


def write_timestamps(path, times_s) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["frame", "t_s"])
        for i, t in enumerate(times_s):
            w.writerow([i, repr(float(t))])


def read_timestamps(path) -> np.ndarray:
    path = Path(path)
    times = []
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header != ["frame", "t_s"]:
            raise VisionError(f"{path}: expected header 'frame,t_s', got {header}")
        for line_no, row in enumerate(reader, start=2):
            try:
                frame, t = int(row[0]), float(row[1])
            except (ValueError, IndexError):
                raise VisionError(f"{path}: line {line_no}: expected 'frame,t_s', got {row}") from None
            if frame != len(times):
                raise VisionError(f"{path}: line {line_no}: frame {frame} out of order (expected {len(times)})")
            times.append(t)
    return np.asarray(times, dtype=float)


class VideoReader:
    """Iterate over a video's frames as :class:`VideoFrame` (unreadable ones included)."""

    def __init__(self, path, fps: float | None = None, max_consecutive_failures: int = 300):
        self.path = Path(path)
        if not self.path.is_file():
            raise VisionError(f"{self.path}: no such video file")
        self._avi = open_mjpeg_avi(self.path)
        if self._avi is not None:
            self.capture = None
            _, index = self._avi
            self.container_fps = index.fps
            self.frame_count = len(index.frames)
            self.width, self.height = index.width, index.height
        else:
            self.capture = cv2.VideoCapture(str(self.path))
            if not self.capture.isOpened():
                raise VisionError(f"{self.path}: OpenCV cannot open this video (unknown container or codec)")
            self.container_fps = float(self.capture.get(cv2.CAP_PROP_FPS) or 0.0)
            self.frame_count = int(self.capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
            self.width = int(self.capture.get(cv2.CAP_PROP_FRAME_WIDTH))
            self.height = int(self.capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
        self.fps = fps
        self.sidecar = None
        if fps is None and timestamps_path(self.path).is_file():
            self.sidecar = read_timestamps(timestamps_path(self.path))
        self.max_consecutive_failures = int(max_consecutive_failures)
        self.unreadable = 0
        if fps is not None and not (fps > 0):
            raise VisionError(f"--fps must be positive, got {fps}")

    @property
    def timestamp_source(self) -> str:
        if self.fps is not None:
            return f"--fps {self.fps:g}"
        if self.sidecar is not None:
            return timestamps_path(self.path).name
        return "container"

    def _time_of(self, index: int, pos_msec: float | None) -> float:
        if self.fps is not None:
            return index / self.fps
        if self.sidecar is not None and index < len(self.sidecar):
            return float(self.sidecar[index])
        if pos_msec is not None and math.isfinite(pos_msec):
            return pos_msec / 1000.0
        rate = self.container_fps if self.container_fps > 0 else 60.0
        return index / rate

    def _index_from_time(self, pos_msec: float) -> int | None:
        rate = self.container_fps
        if rate <= 0 or not math.isfinite(pos_msec):
            return None
        return int(round(pos_msec / 1000.0 * rate))

    def __iter__(self) -> Iterator[VideoFrame]:
        if self._avi is not None:
            yield from self._iter_avi()
            return
        index = 0
        failures_in_row = 0
        pending_failures = 0
        try:
            while True:
                ok, image = self.capture.read()
                if not ok or image is None:
                    failures_in_row += 1
                    # The decoder fails both past the end and on damaged data; only the
                    # frame count (and what follows) tells them apart.
                    if failures_in_row > self.max_consecutive_failures or (
                        self.frame_count and index + pending_failures >= self.frame_count
                    ):
                        break
                    pending_failures += 1
                    continue
                failures_in_row = 0
                pos = float(self.capture.get(cv2.CAP_PROP_POS_MSEC))
                # Container time of this frame gives its true index after a damaged stretch.
                true_index = self._index_from_time(pos)
                lost = pending_failures
                if true_index is not None and true_index > index:
                    lost = true_index - index
                for _ in range(lost):
                    self.unreadable += 1
                    yield VideoFrame(index, self._time_of(index, None), None, "frame could not be decoded")
                    index += 1
                pending_failures = 0
                yield VideoFrame(index, self._time_of(index, pos), image)
                index += 1
        finally:
            self.capture.release()
        # Frames the container announced but the stream never delivered.
        missing = max(self.frame_count - index, 0) if self.frame_count else pending_failures
        for _ in range(missing):
            self.unreadable += 1
            yield VideoFrame(index, self._time_of(index, None), None, "frame missing or undecodable at end of stream")
            index += 1


    def _iter_avi(self) -> Iterator[VideoFrame]:
        buf, index = self._avi
        try:
            for i, (offset, size) in enumerate(index.frames):
                image, error = decode_frame(buf, offset, size)
                if image is None:
                    self.unreadable += 1
                yield VideoFrame(i, self._time_of(i, None), image, error)
        finally:
            self._avi = None
            buf.close()


def iter_mcap_frames(path, topic: str = "/camera/image") -> Iterator[tuple[float, bytes | None]]:
    """(t_s, JPEG bytes) of the foxglove.CompressedImage messages of an MCAP recording.

    The time is the message's own ``timestamp`` (the device clock for session
    recordings); a message whose JSON or base64 is damaged yields None."""
    import base64
    import json

    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    path = Path(path)
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise VisionError(f"{path}: cannot read: {exc.strerror or exc}") from None
    with fh:
        try:
            for _schema, _channel, message in make_reader(fh).iter_messages(topics=[topic]):
                try:
                    doc = json.loads(message.data)
                    stamp = doc["timestamp"]
                    t_s = int(stamp["sec"]) + int(stamp["nsec"]) * 1e-9
                    data = base64.b64decode(doc["data"], validate=True)
                except (ValueError, KeyError, TypeError):
                    yield message.publish_time * 1e-9, None
                    continue
                yield t_s, data
        except (McapError, ValueError, EOFError) as exc:
            raise VisionError(f"{path}: not a readable MCAP file ({exc}); try `hil recover`") from None


def iter_frames(frames, fps: float | None = None) -> Iterator[VideoFrame]:
    """Normalise the pipeline's frame inputs to :class:`VideoFrame`.

    Accepts a video path, an MCAP recording (its /camera/image frames), a
    :class:`VideoReader`, or an iterable of ``(t_s, image)``
    where image is a BGR array, encoded JPEG/PNG bytes, or None (unreadable).
    """
    if isinstance(frames, (str, Path)):
        if str(frames).lower().endswith(".mcap"):
            yield from iter_frames(iter_mcap_frames(frames), fps=fps)
            return
        yield from VideoReader(frames, fps=fps)
        return
    if isinstance(frames, VideoReader):
        yield from frames
        return
    for index, item in enumerate(frames):
        if isinstance(item, VideoFrame):
            yield item
            continue
        t_s, image = item
        if fps is not None:
            t_s = index / fps
        if isinstance(image, (bytes, bytearray, memoryview)):
            decoded, error = decode_jpeg(image) if bytes(image[:2]) == b"\xff\xd8" else (
                cv2.imdecode(np.frombuffer(image, np.uint8), cv2.IMREAD_COLOR), "")
            if decoded is None:
                yield VideoFrame(index, float(t_s), None, error or "image bytes could not be decoded")
                continue
            image = decoded
        if image is None:
            yield VideoFrame(index, float(t_s), None, "no image")
            continue
        yield VideoFrame(index, float(t_s), image)
