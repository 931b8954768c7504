"""Camera–IMU clock alignment by cross-correlating angular rates.

Spatial bodies (:func:`estimate_clock_offset_3d`): the optical angular velocity from
successive rotations, ω = log(R_kᵀ·R_k+1)/Δt, against the body's gyro, as its magnitude
(needs no axis mounting) or as the vector.

The optical platform angle γ(t) (camera clock) differentiated gives the platform's
angular rate, which the platform gyro measures directly (device clock). Both are
resampled on one uniform grid over their common span, normalised, and correlated
over the allowed lags; the peak, refined by a parabola through its neighbours, is
the offset. Convention: ``t_device = t_camera + offset_s``.

The peak correlation is also the evidence that the video belongs to the session:
``check_alignment`` refuses one below ``DEFAULT_MIN_CORRELATION``. Measured on the emulator's
synthetic camera (15 fps videos of random-trajectory sessions, realistic effects), the right
video peaks at 0.989-0.990 on 8 s sessions and at 0.88-0.975 on 4 s ones; a video of another
session (another seed) peaked at -0.19 to 0.61 on 8 s sessions and up to 0.84 on 4 s ones.
Short sessions have few independent stretches of motion, so chance peaks run higher there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vision.errors import VisionError
from vision.peaks import peak_offset


DEFAULT_MIN_CORRELATION = 0.9
# The spatial form correlates the body-frame angular velocity vector, each rate averaged over
# SMOOTH_3D_S. Measured on emulated 6-UPS sessions (100 Hz, 640x480 synthetic video, realistic
# effects): a session's own video peaked at 0.84-0.96 (8 s, 30 fps) and 0.78-0.94 (6 s, 15 fps),
# another session's at 0.03-0.12 (the angular speed |omega| instead: 0.83-0.93 against 0.56,
# too close to tell apart).
DEFAULT_MIN_CORRELATION_3D = 0.6
SMOOTH_3D_S = 0.2


@dataclass(frozen=True)
class ClockOffset:
    offset_s: float  # t_device = t_camera + offset_s
    correlation: float  # normalised correlation at the peak (1 = identical shapes)
    grid_dt_s: float
    n_samples: int

    def to_dict(self) -> dict:
        return {
            "offset_s": self.offset_s,
            "correlation": self.correlation,
            "grid_dt_s": self.grid_dt_s,
            "n_samples": self.n_samples,
        }


def optical_rate_dps(t_s, gamma_deg) -> np.ndarray:
    """Angular rate (deg/s) of an optical angle track, ignoring NaN frames."""
    t = np.asarray(t_s, dtype=float)
    g = np.asarray(gamma_deg, dtype=float)
    ok = np.isfinite(t) & np.isfinite(g)
    rate = np.full(t.shape, np.nan)
    if ok.sum() >= 3:
        rate[ok] = np.gradient(np.degrees(np.unwrap(np.radians(g[ok]))), t[ok])
    return rate


def estimate_clock_offset(
    t_camera_s,
    gamma_deg,
    t_device_s,
    gyro_rate_dps,
    *,
    max_offset_s: float = 0.5,
    grid_dt_s: float | None = None,
) -> ClockOffset:
    """Offset between the camera and device clocks from γ (camera) and the platform gyro rate."""
    tc = np.asarray(t_camera_s, dtype=float)
    return _offset_from_rates(tc, optical_rate_dps(tc, gamma_deg), t_device_s, gyro_rate_dps, max_offset_s, grid_dt_s)


def optical_angular_velocity(t_s, R_base_body):
    """Body-frame angular velocity (rad/s) from an optical rotation track (N, 3, 3): for each
    pair of valid frames ω = log(R_kᵀ·R_k+1) / Δt at the midpoint time. Returns
    ``(t_mid (K,), omega (K, 3))``."""
    t = np.asarray(t_s, dtype=float)
    R = np.asarray(R_base_body, dtype=float)
    ok = np.isfinite(t) & np.all(np.isfinite(R), axis=(1, 2))
    t, R = t[ok], R[ok]
    if t.size < 2:
        return np.empty(0), np.empty((0, 3))
    A = np.einsum("nji,njk->nik", R[:-1], R[1:])  # R_kᵀ R_k+1, the step in the body frame
    v = 0.5 * np.stack([A[:, 2, 1] - A[:, 1, 2], A[:, 0, 2] - A[:, 2, 0], A[:, 1, 0] - A[:, 0, 1]], axis=-1)
    s = np.linalg.norm(v, axis=-1)
    c = 0.5 * (np.trace(A, axis1=1, axis2=2) - 1.0)
    theta = np.arctan2(s, c)
    scale = np.where(s > 1e-12, theta / np.where(s > 1e-12, s, 1.0), 1.0)  # θ/sinθ → 1 for small steps
    dt = np.diff(t)
    return 0.5 * (t[:-1] + t[1:]), v * scale[:, None] / dt[:, None]


def estimate_clock_offset_3d(
    t_camera_s,
    R_base_body,
    t_device_s,
    gyro_body_dps,
    *,
    vector: bool = False,
    max_offset_s: float = 0.5,
    grid_dt_s: float | None = None,
    smooth_s: float = 0.0,
) -> ClockOffset:
    """The camera–device clock offset of a spatial body: its optical rotations (N, 3, 3) against
    its gyro (M, 3) in deg/s. By default the angular speed |ω| is correlated: it needs no
    axis mounting (any rotation of the gyro's axes keeps it). With ``vector`` the three
    components are correlated jointly (Σ c·d / √(Σ|c|²·Σ|d|²)), sharper when the motion is
    mostly about one axis; then the gyro must be given in the body frame. ``smooth_s``: both
    rates are averaged over this window on the common grid before correlating (the same
    linear filter on both leaves the peak where it was, and takes out the frame-to-frame noise
    of a differentiated optical track, which a small platform rotation otherwise drowns in)."""
    tm, w = optical_angular_velocity(t_camera_s, R_base_body)
    rc = np.degrees(w)
    rd = np.asarray(gyro_body_dps, dtype=float).reshape(-1, 3)
    if not vector:
        rc, rd = np.linalg.norm(rc, axis=-1), np.linalg.norm(rd, axis=-1)
    return _offset_from_rates(tm, rc, t_device_s, rd, max_offset_s, grid_dt_s, smooth_s)


def _box(values, n: int):
    """Moving average over n grid points along axis 0 (shorter at the ends, by its own count)."""
    if n <= 1:
        return values
    k = np.ones(n)
    cols = values.reshape(values.shape[0], -1)
    count = np.convolve(np.ones(cols.shape[0]), k, mode="same")
    out = np.column_stack([np.convolve(cols[:, i], k, mode="same") / count for i in range(cols.shape[1])])
    return out.reshape(values.shape)


def _on_core(grid, idx, tc, rc, n_box):
    """The camera rates (N,) or (N, k) at grid[idx], averaged over n_box grid points over the
    camera's whole span first: at the core's ends the average then has its full window, as the
    device rates have everywhere (a window cut short at one end only shifts the peak)."""
    span = np.flatnonzero((grid >= tc[0]) & (grid <= tc[-1]))
    cols = rc.reshape(rc.shape[0], -1)
    full = _box(np.column_stack([np.interp(grid[span], tc, cols[:, i]) for i in range(cols.shape[1])]), n_box)
    at = np.searchsorted(span, idx)
    out = full[at]
    return out.reshape((len(idx),) + rc.shape[1:])


def _offset_from_rates(tc, rc, t_device_s, gyro_rate_dps, max_offset_s, grid_dt_s, smooth_s=0.0) -> ClockOffset:
    """The correlation peak of camera rates (N,) or (N, k) against device rates on one grid."""
    td = np.asarray(t_device_s, dtype=float)
    rd = np.asarray(gyro_rate_dps, dtype=float)
    okc = np.isfinite(rc) if rc.ndim == 1 else np.all(np.isfinite(rc), axis=1)
    okd = np.isfinite(td) & (np.isfinite(rd) if rd.ndim == 1 else np.all(np.isfinite(rd), axis=1))
    if okc.sum() < 10 or okd.sum() < 10:
        raise VisionError("clock alignment needs at least 10 valid camera frames and 10 gyro samples")
    tc, rc = tc[okc], rc[okc]
    td, rd = td[okd], rd[okd]
    if grid_dt_s is None:
        grid_dt_s = 0.25 * min(float(np.median(np.diff(tc))), float(np.median(np.diff(td))))
    # Device signal on a grid over its own span; the camera signal is shifted across it.
    lo = max(td[0], tc[0] - max_offset_s)
    hi = min(td[-1], tc[-1] + max_offset_s)
    if hi - lo < 4 * max_offset_s:
        raise VisionError(
            f"camera ({tc[0]:.3f}..{tc[-1]:.3f} s) and device ({td[0]:.3f}..{td[-1]:.3f} s) "
            f"streams overlap too little for a ±{max_offset_s} s search"
        )
    grid = np.arange(lo, hi, grid_dt_s)
    n_box = int(round(smooth_s / grid_dt_s))
    if rd.ndim == 2:
        return _offset_vector(grid, tc, rc, td, rd, max_offset_s, grid_dt_s, n_box)
    dev = _box(np.interp(grid, td, rd), n_box)
    n_lag = int(math.ceil(max_offset_s / grid_dt_s))
    lags = np.arange(-n_lag, n_lag + 1)
    # Central part of the camera span that stays inside the grid for every lag.
    core = (grid >= tc[0] + max_offset_s) & (grid <= tc[-1] - max_offset_s)
    if core.sum() < 10:
        core = (grid >= tc[0]) & (grid <= tc[-1])
    idx = np.flatnonzero(core)
    cam_core = _on_core(grid, idx, tc, rc, n_box)
    cam_core = cam_core - cam_core.mean()
    cam_norm = np.linalg.norm(cam_core)
    scores = np.full(lags.size, -np.inf)
    for i, lag in enumerate(lags):
        j = idx + lag
        valid = (j >= 0) & (j < grid.size)
        if valid.sum() < 10:
            continue
        d = dev[j[valid]] - dev[j[valid]].mean()
        c = cam_core[valid] - cam_core[valid].mean()
        denom = np.linalg.norm(c) * np.linalg.norm(d)
        scores[i] = float(c @ d / denom) if denom > 0 else -np.inf
    if not np.isfinite(scores).any() or cam_norm == 0:
        raise VisionError("clock alignment: the platform did not rotate (flat angular rate)")
    k = int(np.argmax(scores))
    frac = peak_offset(scores, k)
    return ClockOffset(float((lags[k] + frac) * grid_dt_s), float(scores[k]), float(grid_dt_s), int(idx.size))


def _offset_vector(grid, tc, rc, td, rd, max_offset_s, grid_dt_s, n_box=0) -> ClockOffset:
    """The scalar search of :func:`_offset_from_rates` for k-component rates, each component
    centred, the score summed over components before normalising."""
    dev = _box(np.column_stack([np.interp(grid, td, rd[:, i]) for i in range(rd.shape[1])]), n_box)
    n_lag = int(math.ceil(max_offset_s / grid_dt_s))
    lags = np.arange(-n_lag, n_lag + 1)
    core = (grid >= tc[0] + max_offset_s) & (grid <= tc[-1] - max_offset_s)
    if core.sum() < 10:
        core = (grid >= tc[0]) & (grid <= tc[-1])
    idx = np.flatnonzero(core)
    cam_core = _on_core(grid, idx, tc, rc, n_box)
    scores = np.full(lags.size, -np.inf)
    for i, lag in enumerate(lags):
        j = idx + lag
        valid = (j >= 0) & (j < grid.size)
        if valid.sum() < 10:
            continue
        d = dev[j[valid]] - dev[j[valid]].mean(axis=0)
        c = cam_core[valid] - cam_core[valid].mean(axis=0)
        denom = math.sqrt(float(np.sum(c * c)) * float(np.sum(d * d)))
        scores[i] = float(np.sum(c * d)) / denom if denom > 0 else -np.inf
    if not np.isfinite(scores).any():
        raise VisionError("clock alignment: the platform did not rotate (flat angular rate)")
    k = int(np.argmax(scores))
    frac = peak_offset(scores, k)
    return ClockOffset(float((lags[k] + frac) * grid_dt_s), float(scores[k]), float(grid_dt_s), int(idx.size))


def check_alignment(offset: ClockOffset, min_correlation: float, source) -> None:
    """Refuse an alignment whose peak correlation is below ``min_correlation``: the camera
    most likely filmed another session (or the platform barely rotated)."""
    if not offset.correlation >= min_correlation:
        raise VisionError(
            f"{source}: camera-IMU clock alignment correlation {offset.correlation:.3f} is below the threshold "
            f"{min_correlation:g} (a video of another session?); give --min-alignment-correlation "
            f"{max(-1.0, math.floor(offset.correlation * 100) / 100):g} to accept it"
        )
