"""Camera–IMU clock alignment for optical ground truth: the offset that maps the camera's clock
onto the device clock, found by cross-correlating the optically measured platform rate with the
platform gyro (`vision.timesync`), and the record of how it was found (metrics.json's
`ground_truth_alignment`)."""

from __future__ import annotations

import numpy as np

from hil.errors import INPUT_ERRORS
from hil.host.recorded import ReplayError
from vision.timesync import DEFAULT_MIN_CORRELATION, check_alignment, estimate_clock_offset


def camera_clock_offset(t_camera_s: np.ndarray, gamma_deg: np.ndarray, t_device_s: np.ndarray,
                        platform_rate_dps: np.ndarray | None, *, source, video=None,
                        min_correlation: float | None = None) -> dict:
    """{method, [coarse_offset_s,] offset_s, [correlation]}: device time = camera time + offset_s.

    `gamma_deg`: the optical platform angle at `t_camera_s`; `platform_rate_dps`: the platform
    gyro's rate at `t_device_s` (None: the streams are taken to start together). A `video` (a
    separate file, which may be of another session) must correlate at least `min_correlation`
    (default vision.timesync's); recorded frames are this session's by construction. `source`
    names the file in errors."""
    # Two coarse hypotheses: the camera already runs on the device clock (recorded frames
    # stamped by the session), or the two streams started together (a separate video).
    starts_s = float(t_device_s[0] - t_camera_s[0])
    candidates = [0.0] if abs(starts_s) < 0.25 else [0.0, starts_s]
    if platform_rate_dps is None:
        return {"method": "stream starts", "offset_s": starts_s}
    span = float(min(t_device_s[-1] - t_device_s[0], t_camera_s[-1] - t_camera_s[0]))
    best = None
    for coarse_s in candidates:
        try:
            off = estimate_clock_offset(t_camera_s + coarse_s, gamma_deg, t_device_s, platform_rate_dps,
                                        max_offset_s=min(0.5, span / 8))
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
        again = estimate_clock_offset(t_camera_s + centred_s, gamma_deg, t_device_s, platform_rate_dps,
                                      max_offset_s=min(0.5, span / 8))
    except INPUT_ERRORS:
        again = None
    if again is not None and again.correlation >= best[1].correlation - 1e-9:
        best = (centred_s, again)
    if video is not None:
        check_alignment(best[1], DEFAULT_MIN_CORRELATION if min_correlation is None else min_correlation, video)
    return {"method": "platform gyro vs optical rate cross-correlation", "coarse_offset_s": best[0],
            "offset_s": best[0] + best[1].offset_s, "correlation": best[1].correlation}
