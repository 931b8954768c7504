from pathlib import Path

import numpy as np
import pytest

from hil.devices.emulator.device import EmulatorConfig
from hil.core.kinematics.interface import pose_to_edge
from hil.host.recorded import read_recording
from hil.host.recorded_samples import decode_samples
from hil.host.truth import simulation_truth
from hil.core.rig import loads_rig
from hil.core.rig import resolve_rig
from hil.host.session import SessionConfig, SessionRunner
from hil.core.trajectory import trajectory_from_spec
from hil.devices.urls.devices import local_device_url
from vision.synthetic import SyntheticCamera
from vision.synthetic_video import render_video

SESSION_S = 8.0
RATE_HZ = 57.85  # the paper's experiment (Table 2, row 4)
CAMERA_LAG_S = 0.25  # the camera clock of a session video runs this far behind the device clock
VIDEO_START_S = 0.5  # and the video starts this long after the first sample
VIDEO_FPS = 15.0  # keeps the tests short


def record_emulated_session(out, duration_s=SESSION_S, seed=1, camera=None, speed=4.0):
    """A real emulated session: emulator behind a pty, session runner, MCAP recorder."""
    rig = resolve_rig("planar_3rpr_paper")
    # fill 0.6: the replay tests compare estimators and truths, so their sessions stay clear of the
    # workspace's singular corner (x 240 mm, gamma 9 deg), where NR with 3 iterations can lose the
    # assembly mode for good (the default fill reaches it; hil perf fidelity counts those sessions)
    trajectory = trajectory_from_spec(rig, "random", duration_s, seed, fill=0.6)
    config = SessionConfig(rig=rig, trajectory=trajectory, out=Path(out),
                           rate_hz=RATE_HZ,
                           port=local_device_url(rig, EmulatorConfig(seed=seed, joint_error_mm=0.5), speed=speed),
                           camera=camera, trajectory_spec="random")
    SessionRunner(config, progress=False).run()
    return out


@pytest.fixture(scope="session")
def emulated_session(tmp_path_factory):
    return record_emulated_session(tmp_path_factory.mktemp("session") / "session.mcap")


def render_session_video(session, path, fps=VIDEO_FPS):
    """A synthetic-camera video of a recorded session on its own clock (CAMERA_LAG_S behind)."""
    rec = read_recording(session, with_frames=False)
    rig = loads_rig(rec.metadata["rig"]["toml"])
    truth = simulation_truth(decode_samples(rec.rx_bytes), rec, rig)
    t_dev = truth.t_us * 1e-6
    pose_edge = pose_to_edge(rig.mechanism, truth.pose)  # the camera takes mm and degrees

    def pose_at_device_time(t):
        t = np.asarray(t, dtype=float)
        return np.stack([np.interp(t, t_dev, pose_edge[:, k]) for k in range(3)], axis=-1)

    times_dev = np.arange(t_dev[0] + VIDEO_START_S, t_dev[-1], 1 / fps)
    # frame times in the sidecar are camera-clock times
    render_video(SyntheticCamera(rig, seed=3), path, times_dev - CAMERA_LAG_S,
                 lambda t_cam: pose_at_device_time(np.asarray(t_cam) + CAMERA_LAG_S))
    return path


@pytest.fixture(scope="session")
def video(emulated_session, tmp_path_factory):
    return render_session_video(emulated_session, tmp_path_factory.mktemp("video") / "session.mp4")


@pytest.fixture(scope="session")
def other_session(tmp_path_factory):
    """Another emulated session (another seed, so another random trajectory)."""
    return record_emulated_session(tmp_path_factory.mktemp("other") / "other.mcap", seed=2, speed=8.0)
