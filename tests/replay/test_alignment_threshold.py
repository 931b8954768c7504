"""A --video must belong to the session: a camera-IMU clock alignment that peaks below the
correlation threshold is refused, with the figure, the threshold and the override."""

import re

import pytest

from hil.host.replay import replay_session
from vision.errors import VisionError
from vision.timesync import DEFAULT_MIN_CORRELATION


def test_the_sessions_own_video_is_accepted_far_above_the_threshold(emulated_session, video):
    result = replay_session(emulated_session, video=video)
    assert result.session.metrics["source"]["ground_truth_alignment"]["correlation"] > 0.97 > DEFAULT_MIN_CORRELATION


def test_a_video_of_another_session_is_refused_with_its_correlation(other_session, video):
    with pytest.raises(VisionError) as info:
        replay_session(other_session, video=video)
    message = str(info.value)
    m = re.fullmatch(rf"{re.escape(str(video))}: camera-IMU clock alignment correlation (-?[0-9.]+) is below the "
                     rf"threshold 0\.9 \(a video of another session\?\); give --min-alignment-correlation "
                     rf"(-?[0-9.]+) to accept it", message)
    assert m, message
    figure, override = float(m.group(1)), float(m.group(2))
    assert figure < 0.7 and override <= figure
    # the override accepts it, and the metrics record the figure that was accepted
    result = replay_session(other_session, video=video, min_alignment_correlation=override)
    assert result.session.metrics["source"]["ground_truth_alignment"]["correlation"] == pytest.approx(figure, abs=1e-3)
