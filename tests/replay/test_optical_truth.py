"""Optical ground truth: a synthetic-camera video of the session, on its own clock."""

import numpy as np
import pytest

from hil.replay import decode_samples, read_recording, replay_session, simulation_truth
from hil.rig import loads_rig
from vision.synthetic import SyntheticCamera, render_video

CAMERA_LAG_S = 0.25  # the camera clock runs this far behind the device clock
VIDEO_START_S = 0.5  # and the video starts this long after the first sample


@pytest.fixture(scope="module")
def video(emulated_session, tmp_path_factory):
    rec = read_recording(emulated_session, with_frames=False)
    rig = loads_rig(rec.metadata["rig"]["toml"])
    truth = simulation_truth(decode_samples(rec.rx_bytes), rec)
    t_dev = truth.t_us * 1e-6

    def pose_at_device_time(t):
        t = np.asarray(t, dtype=float)
        return np.stack([np.interp(t, t_dev, truth.pose[:, k]) for k in range(3)], axis=-1)

    times_dev = np.arange(t_dev[0] + VIDEO_START_S, t_dev[-1], 1 / 15)  # 15 fps keeps the test short
    path = tmp_path_factory.mktemp("video") / "session.mp4"
    # frame times in the sidecar are camera-clock times
    render_video(SyntheticCamera(rig, seed=3), path, times_dev - CAMERA_LAG_S,
                 lambda t_cam: pose_at_device_time(np.asarray(t_cam) + CAMERA_LAG_S))
    return path


def test_video_ground_truth_is_aligned_and_agrees_with_simulation_truth(emulated_session, video):
    optical = replay_session(emulated_session, video=video)
    sim = replay_session(emulated_session, truth="simulation")
    src = optical.session.metrics["source"]
    assert src["ground_truth"] == "optical-video"
    assert src["ground_truth_alignment"]["offset_s"] == pytest.approx(CAMERA_LAG_S, abs=0.005)
    # the optical pipeline finds the pose the simulation had, sample for sample
    both = np.all(np.isfinite(optical.session.truth_pose), axis=1)
    assert both.sum() > 0.85 * both.size
    diff = optical.session.truth_pose[both] - sim.session.truth_pose[both]
    assert np.sqrt(np.mean(diff[:, :2] ** 2)) < 0.5  # mm
    for method in ("lls3_kalman", "nr"):
        a = optical.session.metrics["pose"][method]["x_mm"]["rmse"]
        b = sim.session.metrics["pose"][method]["x_mm"]["rmse"]
        assert a == pytest.approx(b, abs=0.5)
