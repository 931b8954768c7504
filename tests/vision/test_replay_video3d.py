"""`hil replay --video` and `--calibration` for a spatial session: a separate synthetic video of
a 6-UPS session on its own clock, its clock recovered from the platform's optical angular
velocity against the platform gyro, and the optical truth compared with the simulation truth
of the same session."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from hil.host.replay import replay_session
from tests.vision.spatial_sessions import CAMERA_LAG_S, VIDEO_FPS, assets
from vision.errors import VisionError


@functools.cache
def replays():
    a = assets()
    optical = replay_session(a / "s.mcap", video=a / "s.avi", calibration_path=a / "cal.json")
    sim = replay_session(a / "s.mcap", truth="simulation")
    return optical, sim


def test_video_clock_is_found_within_a_quarter_frame():
    optical, _ = replays()
    src = optical.session.metrics["source"]
    assert src["ground_truth"] == "optical-video"
    alignment = src["ground_truth_alignment"]
    # measured −9…−22 ms over four sessions: ~−7 ms is the emulator's own truth against its
    # gyro (the exact simulation truth aligns at −5…−8 ms, correlation 1.000), the rest the
    # optical rates of a platform turning at 1-2 deg/s RMS; a wrong peak is off by 50 ms or more
    assert alignment["offset_s"] == pytest.approx(CAMERA_LAG_S, abs=0.03)
    assert alignment["correlation"] > 0.75


def test_video_truth_agrees_with_simulation_truth():
    optical, sim = replays()
    both = np.all(np.isfinite(optical.session.truth_pose), axis=1) & np.all(np.isfinite(sim.session.truth_pose), axis=1)
    assert both.sum() > 0.8 * both.size  # the video starts VIDEO_START_S late
    diff = optical.session.truth_pose[both] - sim.session.truth_pose[both]
    # a 640x480 camera 1 m away (f 1500 px): position within 0.5 mm, angles within 0.1 deg RMS
    assert np.sqrt(np.mean(diff[:, :3] ** 2)) < 0.5
    assert np.sqrt(np.mean(diff[:, 3:] ** 2)) < 0.1


def test_video_of_another_session_is_refused():
    a = assets()
    with pytest.raises(VisionError, match="correlation .* is below the threshold 0.6"):
        replay_session(a / "s.mcap", video=a / "other.avi", calibration_path=a / "cal.json")


def test_video_of_another_camera_size_is_refused():
    a = assets()
    # no --calibration: the rig's nominal camera is 1280x960, the video 640x480
    with pytest.raises(VisionError, match="frames are 640x480 px but the calibration .* is for 1280x960 px"):
        replay_session(a / "s.mcap", video=a / "s.avi")
