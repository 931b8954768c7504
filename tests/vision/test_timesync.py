import numpy as np
import pytest

from vision.errors import VisionError
from vision.timesync import DEFAULT_MIN_CORRELATION, check_alignment, estimate_clock_offset, optical_rate_dps


def platform_angle_deg(t):
    return 28 + 12 * np.sin(2 * np.pi * 0.31 * t + 0.4) + 5 * np.sin(2 * np.pi * 0.83 * t + 1.9)


def platform_rate_dps(t):
    return 12 * 2 * np.pi * 0.31 * np.cos(2 * np.pi * 0.31 * t + 0.4) + 5 * 2 * np.pi * 0.83 * np.cos(
        2 * np.pi * 0.83 * t + 1.9
    )


@pytest.mark.parametrize("offset_s", [0.137, -0.052, 0.0])
def test_offset_between_camera_and_gyro_clocks_is_recovered(offset_s):
    rng = np.random.default_rng(5)
    t_cam = np.arange(0, 14, 1 / 60.0)  # camera clock, 60 fps
    gamma = platform_angle_deg(t_cam) + rng.normal(0, 0.02, t_cam.size)
    t_dev = np.arange(0.3, 14.5, 1 / 57.85)  # device clock, the paper's 57.85 Hz
    # The device sees at its time t_dev the motion the camera saw at t_dev − offset.
    gyro = platform_rate_dps(t_dev - offset_s) + rng.normal(0, 0.3, t_dev.size)
    result = estimate_clock_offset(t_cam, gamma, t_dev, gyro, max_offset_s=0.4)
    assert result.offset_s == pytest.approx(offset_s, abs=0.002)
    assert result.correlation > 0.95


def test_optical_rate_skips_invalid_frames():
    t = np.arange(0, 2, 1 / 60.0)
    g = platform_angle_deg(t)
    g[10:14] = np.nan
    rate = optical_rate_dps(t, g)
    assert np.all(np.isnan(rate[10:14]))
    ok = np.isfinite(rate)
    ok[[0, -1, 9, 14]] = False  # one-sided differences at the ends and the gap
    np.testing.assert_allclose(rate[ok], platform_rate_dps(t[ok]), rtol=0.02, atol=0.3)


def test_streams_that_do_not_overlap_are_refused():
    t = np.arange(0, 2, 1 / 60.0)
    with pytest.raises(VisionError, match="overlap"):
        estimate_clock_offset(t, platform_angle_deg(t), t + 10, platform_rate_dps(t), max_offset_s=0.5)


def test_a_gyro_of_another_motion_is_refused_by_the_correlation_threshold():
    rng = np.random.default_rng(6)
    t_cam = np.arange(0, 14, 1 / 60.0)
    gamma = platform_angle_deg(t_cam) + rng.normal(0, 0.02, t_cam.size)
    t_dev = np.arange(0.3, 14.5, 1 / 57.85)
    own = estimate_clock_offset(t_cam, gamma, t_dev, platform_rate_dps(t_dev) + rng.normal(0, 0.3, t_dev.size))
    check_alignment(own, DEFAULT_MIN_CORRELATION, "own.mp4")
    # another session: the same kind of motion at other frequencies and phases
    other_rate = 9 * 2 * np.pi * 0.47 * np.cos(2 * np.pi * 0.47 * t_dev + 2.1) + 4 * 2 * np.pi * 0.71 * np.cos(
        2 * np.pi * 0.71 * t_dev)
    other = estimate_clock_offset(t_cam, gamma, t_dev, other_rate + rng.normal(0, 0.3, t_dev.size))
    assert other.correlation < DEFAULT_MIN_CORRELATION
    with pytest.raises(VisionError, match=rf"^other\.mp4: camera-IMU clock alignment correlation {other.correlation:.3f} "
                                          r"is below the threshold 0\.9 .*--min-alignment-correlation"):
        check_alignment(other, DEFAULT_MIN_CORRELATION, "other.mp4")
    check_alignment(other, other.correlation, "other.mp4")  # the override at the figure accepts it
