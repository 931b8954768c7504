"""Optical ground truth: a synthetic-camera video of the session, on its own clock."""

import numpy as np
import pytest

from hil.host.replay import replay_session

from .conftest import CAMERA_LAG_S, VIDEO_FPS

def test_video_ground_truth_is_aligned_and_agrees_with_simulation_truth(emulated_session, video):
    optical = replay_session(emulated_session, video=video)
    sim = replay_session(emulated_session, truth="simulation")
    src = optical.session.metrics["source"]
    assert src["ground_truth"] == "optical-video"
    # the rate correlation of a 15 fps track is precise to about a tenth of a frame (measured
    # -1.5..+6.6 ms over eight sessions); a wrong peak would be off by a frame or more
    assert src["ground_truth_alignment"]["offset_s"] == pytest.approx(CAMERA_LAG_S, abs=0.25 / VIDEO_FPS)
    # the optical pipeline finds the pose the simulation had, sample for sample
    both = np.all(np.isfinite(optical.session.truth_pose), axis=1)
    assert both.sum() > 0.85 * both.size
    diff = optical.session.truth_pose[both] - sim.session.truth_pose[both]
    assert np.sqrt(np.mean(diff[:, :2] ** 2)) < 0.5  # mm
    # the estimators score alike against either truth: within 0.5 mm, or 5 % when NR lost its
    # assembly mode on the way (a session through the singular corner) and its errors are large
    for method in ("lls3_kalman", "nr"):
        a = optical.session.metrics["pose"][method]["x_mm"]["rmse"]
        b = sim.session.metrics["pose"][method]["x_mm"]["rmse"]
        assert a == pytest.approx(b, abs=0.5, rel=0.05)
