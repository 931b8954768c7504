"""Camera–IMU clock alignment for optical ground truth: the offset that maps the camera's clock
onto the device clock, found by cross-correlating the optically measured platform rate with the
platform gyro (`vision.timesync`), and the record of how it was found (metrics.json's
`ground_truth_alignment`)."""

from __future__ import annotations

import numpy as np

from hil.errors import INPUT_ERRORS
from hil.host.recorded import ReplayError
from vision.timesync import (DEFAULT_MIN_CORRELATION, DEFAULT_MIN_CORRELATION_3D, SMOOTH_3D_S, check_alignment,
                             estimate_clock_offset, estimate_clock_offset_3d)


def camera_clock_offset(t_camera_s: np.ndarray, gamma_deg: np.ndarray, t_device_s: np.ndarray,
                        platform_rate_dps: np.ndarray | None, *, source, video=None,
                        min_correlation: float | None = None) -> dict:
    """{method, [coarse_offset_s,] offset_s, [correlation]}: device time = camera time + offset_s.

    `gamma_deg`: the optical platform angle at `t_camera_s`; `platform_rate_dps`: the platform
    gyro's rate at `t_device_s` (None: the streams are taken to start together). A `video` (a
    separate file, which may be of another session) must correlate at least `min_correlation`
    (default vision.timesync's); recorded frames are this session's by construction. `source`
    names the file in errors."""
    if platform_rate_dps is None:
        return {"method": "stream starts", "offset_s": float(t_device_s[0] - t_camera_s[0])}

    def estimate(shift_s, max_offset_s):
        return estimate_clock_offset(t_camera_s + shift_s, gamma_deg, t_device_s, platform_rate_dps,
                                     max_offset_s=max_offset_s)

    return _search(t_camera_s, t_device_s, estimate, "platform gyro vs optical rate cross-correlation",
                   source=source, video=video, min_correlation=min_correlation)


def camera_clock_offset_3d(t_camera_s: np.ndarray, R_base_body: np.ndarray, t_device_s: np.ndarray,
                           gyro_body_dps: np.ndarray, *, source, video=None,
                           min_correlation: float | None = None) -> dict:
    """The spatial form of :func:`camera_clock_offset`: the body-frame angular velocity of the
    platform's optical rotations `R_base_body` (N, 3, 3) at `t_camera_s` against the platform
    gyro's, in the body frame (M, 3) deg/s at `t_device_s`, both averaged over SMOOTH_3D_S
    (`vision.timesync.estimate_clock_offset_3d`). The vector tells another session's video
    apart far better than the speed |ω| does (vision.timesync's figures); its threshold is
    DEFAULT_MIN_CORRELATION_3D."""

    def estimate(shift_s, max_offset_s):
        return estimate_clock_offset_3d(t_camera_s + shift_s, R_base_body, t_device_s, gyro_body_dps, vector=True,
                                        max_offset_s=max_offset_s, smooth_s=SMOOTH_3D_S)

    return _search(t_camera_s, t_device_s, estimate, "platform gyro vs optical angular velocity cross-correlation",
                   source=source, video=video,
                   min_correlation=DEFAULT_MIN_CORRELATION_3D if min_correlation is None else min_correlation)


def _search(t_camera_s, t_device_s, estimate, method, *, source, video, min_correlation) -> dict:
    """The offset by `estimate(shift_s, max_offset_s)` (a vision.timesync estimator of the camera
    track shifted by shift_s) over the coarse hypotheses, refined about the winner."""
    # Two coarse hypotheses: the camera already runs on the device clock (recorded frames
    # stamped by the session), or the two streams started together (a separate video).
    starts_s = float(t_device_s[0] - t_camera_s[0])
    candidates = [0.0] if abs(starts_s) < 0.25 else [0.0, starts_s]
    span = float(min(t_device_s[-1] - t_device_s[0], t_camera_s[-1] - t_camera_s[0]))
    max_offset_s = min(0.5, span / 8)
    best = None
    for coarse_s in candidates:
        try:
            off = estimate(coarse_s, max_offset_s)
        except INPUT_ERRORS:  # vision's VisionError: no alignment at this coarse offset
            continue
        if best is None or off.correlation > best[1].correlation:
            best = (coarse_s, off)
    if best is None:
        raise ReplayError(f"{source}: camera and device streams could not be aligned in time "
                          "(too short an overlap, or the platform did not rotate)")
    # The winning peak may sit at the edge of its search window, where it cannot be refined
    # below the grid step: search once more centred on it, so the peak is interior.
    centred_s = best[0] + best[1].offset_s
    try:
        again = estimate(centred_s, max_offset_s)
    except INPUT_ERRORS:
        again = None
    if again is not None and again.correlation >= best[1].correlation - 1e-9:
        best = (centred_s, again)
    if video is not None:
        check_alignment(best[1], DEFAULT_MIN_CORRELATION if min_correlation is None else min_correlation, video)
    return {"method": method, "coarse_offset_s": best[0],
            "offset_s": best[0] + best[1].offset_s, "correlation": best[1].correlation}
