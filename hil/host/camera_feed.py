"""The session's synthetic camera: vision.synthetic filming the emulator's simulated platform.

`SyntheticCameraFeed(rig, recorder)` takes the SIM_TRUTH poses as they stream (`on_truth`) and
records frames at the rig camera's frame rate to /camera/image (foxglove.CompressedImage, JPEG,
stamped with device time) and their exact truth to /camera/truth.

Render workers are processes (spawn). They must never outlive the session: each asks the kernel
for SIGKILL when its parent dies (PR_SET_PDEATHSIG, Linux), so a `hil run` killed with SIGKILL,
which cannot close its pool, leaves no worker behind.
"""

from __future__ import annotations

import base64
import ctypes
import os
import queue
import signal
import sys
import threading
import time

import numpy as np

from hil.errors import HilError
from vision.synthetic import Effects, SyntheticCamera
from vision.synthetic3d import SpatialSyntheticCamera

# A 1280×960 frame with every effect takes longer than a 60 fps frame period on one core,
# so frames are rendered by a pool of processes (one per core, at most two: the streaming
# loop and the emulator need the rest). A frame depends only on the camera's seed and its
# own pose, rate and time, so the recording is the same whatever the number of workers.
CAMERA_WORKERS = max(1, min(2, os.cpu_count() or 1))
PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


class CameraFeedError(HilError):
    """The synthetic camera could not render its frames."""


def die_with_parent(parent_pid: int) -> None:
    """Linux: be sent SIGKILL when the parent dies. The parent may already have died before
    this call (then the signal never comes): that is checked after asking."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent_pid:
        os._exit(1)


_worker_camera = None


def _start_camera_worker(rig, parent_pid: int) -> None:
    global _worker_camera

    die_with_parent(parent_pid)
    # the session handles Ctrl-C, SIGTERM and SIGHUP, and then closes the pool
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)
    _worker_camera = _camera_for(rig)


def _camera_for(rig):
    # Spatial kinds are filmed by their [[markers]] (vision.synthetic3d); both cameras take
    # the pose in SIM_TRUTH's edge units and return (JPEG, truth with to_dict()).
    if getattr(rig.mechanism, "planar", False):
        return SyntheticCamera(rig, effects=Effects.realistic())
    return SpatialSyntheticCamera(rig, effects=Effects.realistic())


def _render_in_worker(pose, t_us: int, rate):
    return _worker_camera.render_jpeg(pose, t_us * 1e-6, pose_rate=rate)


class SyntheticCameraFeed:
    """vision.synthetic filming the simulated platform at the rig camera's frame rate.

    Frame instants are on the device clock (every 1/fps from the first truth); the pose of
    each frame is interpolated between the SIM_TRUTH messages around it, its rate (for motion
    blur) is their difference. Rendering runs in worker processes (or, with one worker, a
    thread) so the streaming loop never waits for it; a writer thread records the frames in
    order. A recording error in the writer thread (a full disk) goes to `on_record_error`
    (the session stops on it) and no further frame is written; nothing is raised in the thread."""

    def __init__(self, rig, recorder, workers: int = CAMERA_WORKERS, on_record_error=None):
        self.workers = int(workers)
        self._pool = None
        if self.workers > 1:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            # spawn, not fork: the session process has threads (pty reader, recorder) whose
            # locks a forked child could inherit held.
            self._pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_start_camera_worker, initargs=(rig, os.getpid()))
            self.camera = None
        else:
            self.camera = _camera_for(rig)
        self.recorder = recorder
        self.on_record_error = on_record_error
        self.period_us = 1e6 / rig.camera.fps
        self._next_us: float | None = None
        self._prev: tuple[int, np.ndarray] | None = None
        self._jobs: queue.Queue = queue.Queue()
        self.frames = 0
        self._queued = 0
        self.error: BaseException | None = None
        self.record_error: HilError | None = None
        self._thread = threading.Thread(target=self._work, name="synthetic-camera", daemon=True)
        self._thread.start()

    def on_truth(self, t_us: int, pose_deg) -> None:
        pose = np.array(pose_deg, dtype=float)
        if self._prev is None:
            self._prev = (t_us, pose)
            self._next_us = float(t_us)
        t0, p0 = self._prev
        if t_us <= t0 and t_us != self._next_us:
            return
        while self._next_us is not None and self._next_us <= t_us:
            w = 0.0 if t_us == t0 else (self._next_us - t0) / (t_us - t0)
            rate = (pose - p0) / ((t_us - t0) * 1e-6) if t_us > t0 else np.zeros_like(pose)
            t_frame_us = int(round(self._next_us))
            pose_frame = p0 + w * (pose - p0)
            future = None if self._pool is None else self._submit(pose_frame, t_frame_us, rate)
            self._jobs.put((t_frame_us, pose_frame, rate, self._queued, future))
            self._queued += 1
            self._next_us += self.period_us
        self._prev = (t_us, pose)

    def _work(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            t_us, pose, rate, index, future = job
            if self.record_error is not None:
                if future is not None:
                    future.cancel()
                continue  # the recording is broken: the frames are not wanted any more
            if future is None and self.camera is None:
                continue  # the pool refused the frame; its error is reported at close
            try:
                if future is None:
                    jpeg, truth = self.camera.render_jpeg(pose, t_us * 1e-6, pose_rate=rate)
                else:
                    jpeg, truth = future.result()
            except Exception as exc:  # noqa: BLE001 - reported at the end, the session goes on
                self.error = exc
                continue
            try:
                self._record(t_us, index, jpeg, truth)
            except HilError as exc:
                self.record_error = exc
                if self.on_record_error is not None:
                    self.on_record_error(exc)

    def _record(self, t_us: int, index: int, jpeg: bytes, truth) -> None:
        t_ns = time.time_ns()
        self.recorder.write("/camera/image", {
            "timestamp": {"sec": t_us // 1_000_000, "nsec": (t_us % 1_000_000) * 1000},
            "frame_id": "camera", "data": base64.b64encode(jpeg).decode(), "format": "jpeg",
        }, t_ns, t_us * 1000)
        truth_msg = truth.to_dict()
        truth_msg.update({"t_us": t_us, "frame": index})
        self.recorder.write("/camera/truth", truth_msg, t_ns, t_us * 1000)
        self.frames += 1

    def _submit(self, pose, t_us: int, rate):
        try:
            return self._pool.submit(_render_in_worker, pose, t_us, rate)
        except Exception as exc:  # noqa: BLE001 - a broken pool is reported at the end like a failed frame
            self.error = exc
            return None

    def close(self, progress: bool = True) -> int:
        """Render what is still queued, then stop; returns the number of frames recorded.
        After a recording error the queued frames are dropped instead of rendered."""
        pending = self._jobs.qsize()
        if pending and progress and self.record_error is None:
            from rich.console import Console

            Console(stderr=True).print(f"rendering the last {pending} synthetic camera frames ...")
        self._jobs.put(None)
        self._thread.join()
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=self.record_error is not None)
        if self.error is not None:
            raise CameraFeedError(f"synthetic camera failed: {type(self.error).__name__}: {self.error}")
        return self.frames
