"""Red-marker detection: red weight, candidate search, sub-pixel centroids.

Red weight: w = R − max(G, B). It is a red-chromaticity measure that needs no hue
(so no wrap-around at 0°/360°), is zero on any grey or white surface whatever its
brightness, and is linear in the marker's pixel coverage when the marker and its
surroundings keep the same channel order, so a coverage-weighted centroid of it is
unbiased for an area-rendered disc.

Two paths:
* ``search_frame``: the whole frame at reduced resolution (area averaging by
  ``coarse_step``) finds candidate blobs, each refined at full resolution.
* ``refine_window``: full resolution in a small window around a predicted position,
  which is all the tracker needs once it has a track.

Refinement: subtract the window's background (median of its border), threshold at
half the peak, keep the connected component nearest the prediction, check its area
and elongation, grow it by a few pixels to take in the anti-aliased and blurred rim,
and take the intensity-weighted centroid of the background-subtracted weight.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from vision.lazy import lazy_module

cv2 = lazy_module("cv2")  # OpenCV takes ~0.3 s to import: loaded at its first use


@functools.cache
def _dilate_kernel():
    # built on first use, not at import: it would load OpenCV (see vision.lazy)
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))


@dataclass(frozen=True)
class DetectorConfig:
    marker_radius_px: float = 8.0
    min_contrast: float = 40.0  # minimum peak red weight above background, 8-bit units
    min_area_ratio: float = 0.3  # half-peak area relative to π r²
    max_area_ratio: float = 3.0
    max_elongation: float = 2.5  # ratio of the blob's principal standard deviations
    coarse_step: int = 4  # downsampling of the full-frame search
    max_candidates: int = 24

    @property
    def window_half_px(self) -> int:
        return int(math.ceil(1.6 * self.marker_radius_px + 4))


@dataclass(frozen=True)
class Blob:
    u_px: float
    v_px: float
    area_px: float  # half-peak area
    contrast: float  # peak red weight above background
    elongation: float


def red_weight(bgr: np.ndarray) -> np.ndarray:
    """R − max(G, B), saturated at 0 (uint8)."""
    b, g, r = cv2.split(bgr)
    return cv2.subtract(r, cv2.max(g, b))


def refine_window(bgr: np.ndarray, centre_px, cfg: DetectorConfig, half_px: int | None = None) -> Blob | None:
    """The marker nearest ``centre_px`` within a window of half size ``half_px``, or None."""
    h, w = bgr.shape[:2]
    half = cfg.window_half_px if half_px is None else int(half_px)
    cu, cv_ = float(centre_px[0]), float(centre_px[1])
    if not (math.isfinite(cu) and math.isfinite(cv_)):
        return None
    c0 = max(int(round(cu)) - half, 0)
    c1 = min(int(round(cu)) + half + 1, w)
    r0 = max(int(round(cv_)) - half, 0)
    r1 = min(int(round(cv_)) + half + 1, h)
    if c1 - c0 < 5 or r1 - r0 < 5:
        return None
    win = bgr[r0:r1, c0:c1]
    # Unsaturated here (numpy is cheaper than cv2 calls on a window this small).
    weight = win[..., 2].astype(np.float32) - np.maximum(win[..., 0], win[..., 1])
    border = np.concatenate([weight[0], weight[-1], weight[1:-1, 0], weight[1:-1, -1]])
    mid = border.size // 2
    background = float(np.partition(border, mid)[mid])  # median: robust to a blob at the edge
    signal = weight - background
    peak = float(signal.max())
    if peak < cfg.min_contrast:
        return None
    mask = (signal > 0.5 * peak).astype(np.uint8)
    n, labels, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return None
    best = None
    best_d2 = math.inf
    nominal_area = math.pi * cfg.marker_radius_px**2
    wh, ww = mask.shape
    for k in range(1, n):
        x, y, bw, bh, area = stats[k]
        if area < cfg.min_area_ratio * nominal_area or area > cfg.max_area_ratio * nominal_area:
            continue
        # A component cut by the window edge is not a whole marker (or is something larger).
        if (x == 0 and c0 > 0) or (y == 0 and r0 > 0) or (x + bw == ww and c1 < w) or (y + bh == wh and r1 < h):
            continue
        d2 = (centroids[k][0] + c0 - cu) ** 2 + (centroids[k][1] + r0 - cv_) ** 2
        if d2 < best_d2:
            best, best_d2 = k, d2
    if best is None:
        return None
    component = (labels == best).astype(np.uint8)
    grown = cv2.dilate(component, _dilate_kernel())
    weights = cv2.max(signal, 0.0) * grown
    wm = cv2.moments(weights)
    if wm["m00"] <= 0:
        return None
    # Shape from the weighted second moments: a blurred disc stays round, a strip does not.
    mu20, mu02, mu11 = wm["mu20"] / wm["m00"], wm["mu02"] / wm["m00"], wm["mu11"] / wm["m00"]
    spread = math.sqrt(((mu20 - mu02) / 2) ** 2 + mu11**2)
    lam1 = (mu20 + mu02) / 2 + spread
    lam2 = max((mu20 + mu02) / 2 - spread, 1e-9)
    elongation = math.sqrt(lam1 / lam2)
    if elongation > cfg.max_elongation:
        return None
    return Blob(
        u_px=wm["m10"] / wm["m00"] + c0,
        v_px=wm["m01"] / wm["m00"] + r0,
        area_px=float(stats[best][4]),
        contrast=peak,
        elongation=elongation,
    )


def coarse_candidates(bgr: np.ndarray, cfg: DetectorConfig) -> np.ndarray:
    """Full-resolution centres (N, 2) of red blobs found at 1/coarse_step resolution."""
    h, w = bgr.shape[:2]
    step = max(int(cfg.coarse_step), 1)
    small = cv2.resize(bgr, (w // step, h // step), interpolation=cv2.INTER_AREA) if step > 1 else bgr
    weight = red_weight(small)
    # Area averaging dilutes a small marker's contrast by about its coverage of a coarse pixel.
    dilution = min(1.0, math.pi * cfg.marker_radius_px**2 / (step * step) / 2.0)
    _, binary = cv2.threshold(weight, max(0.5 * cfg.min_contrast * dilution, 8.0), 255, cv2.THRESH_BINARY)
    n, _, stats, centroids = cv2.connectedComponentsWithStats(binary, connectivity=8)
    if n <= 1:
        return np.empty((0, 2))
    max_area = cfg.max_area_ratio * math.pi * (cfg.marker_radius_px / step + 1.5) ** 2
    keep = [k for k in range(1, n) if stats[k][4] <= max_area]
    keep.sort(key=lambda k: -stats[k][4])
    keep = keep[: cfg.max_candidates]
    # Coarse pixel i covers full-resolution pixels step·i … step·i + step − 1.
    return np.array([(centroids[k] + 0.5) * step - 0.5 for k in keep]).reshape(-1, 2)


def search_frame(bgr: np.ndarray, cfg: DetectorConfig) -> list[Blob]:
    """Every marker-like blob in the frame (full-frame search)."""
    blobs = []
    half = cfg.window_half_px + cfg.coarse_step
    for centre in coarse_candidates(bgr, cfg):
        blob = refine_window(bgr, centre, cfg, half)
        if blob is None:
            continue
        if any((b.u_px - blob.u_px) ** 2 + (b.v_px - blob.v_px) ** 2 < cfg.marker_radius_px**2 for b in blobs):
            continue
        blobs.append(blob)
    # Most marker-like first (area nearest the nominal one): the labeller may look at
    # only the first few when the frame is crowded.
    nominal = math.pi * cfg.marker_radius_px**2
    blobs.sort(key=lambda b: abs(math.log(b.area_px / nominal)))
    return blobs


def blobs_to_array(blobs: list[Blob]) -> np.ndarray:
    return np.array([[b.u_px, b.v_px] for b in blobs], dtype=float).reshape(-1, 2)
