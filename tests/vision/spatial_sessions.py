"""Spatial sessions for the replay tests: 8 s emulated 6-UPS sessions and separate synthetic
videos of them on the camera's own clock (CAMERA_LAG_S behind the device clock, starting
VIDEO_START_S late), rendered once per test session."""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

import numpy as np

from hil.core.rig import resolve_rig
from hil.core.trajectory import trajectory_from_spec
from hil.devices.emulator.device import EmulatorConfig
from hil.devices.urls.devices import local_device_url
from hil.host.recorded import read_recording
from hil.host.recorded_samples import decode_samples
from hil.host.session import SessionConfig, SessionRunner
from hil.host.truth import simulation_truth
from tests.vision.spatial_fixtures import camera
from vision.camera_calibration import CameraCalibration
from vision.synthetic3d import SpatialSyntheticCamera, render_video3d

SESSION_S = 8.0
CAMERA_LAG_S = 0.25  # device time = camera time + CAMERA_LAG_S
VIDEO_START_S = 0.4
VIDEO_FPS = 30.0


def record_session(out: Path, seed: int) -> Path:
    rig = resolve_rig("stewart_6ups_bench")
    SessionRunner(SessionConfig(rig=rig, trajectory=trajectory_from_spec(rig, "random", SESSION_S, seed), out=out,
                                rate_hz=100, port=local_device_url(rig, EmulatorConfig(seed=seed), speed=4.0),
                                trajectory_spec="random"), progress=False).run()
    return out


def render_session_video(session: Path, path: Path, seed: int = 3) -> Path:
    """A 640x480 video of the session from its simulation truth, stamped on the camera's clock."""
    rec = read_recording(session, with_frames=False)
    rig = resolve_rig("stewart_6ups_bench")
    truth = simulation_truth(decode_samples(rec.rx_bytes, str(session), rig), rec, rig)
    t_dev = truth.t_us * 1e-6

    def pose_at_device_time(t):
        t = np.asarray(t, dtype=float)
        return np.stack([np.interp(t, t_dev, truth.pose[:, k]) for k in range(truth.pose.shape[1])], axis=-1)

    times_dev = np.arange(t_dev[0] + VIDEO_START_S, t_dev[-1], 1 / VIDEO_FPS)
    render_video3d(SpatialSyntheticCamera(rig, camera=camera(), seed=seed), path, times_dev - CAMERA_LAG_S,
                   lambda t_cam: pose_at_device_time(np.asarray(t_cam) + CAMERA_LAG_S))
    return path


@functools.cache
def assets() -> Path:
    folder = Path(tempfile.mkdtemp(prefix="hil-replay-video3d-"))
    record_session(folder / "s.mcap", seed=1)
    record_session(folder / "other.mcap", seed=2)
    render_session_video(folder / "s.mcap", folder / "s.avi")
    render_session_video(folder / "other.mcap", folder / "other.avi")
    CameraCalibration.from_camera_model(camera(), source="640x480 camera").save(folder / "cal.json")
    return folder
