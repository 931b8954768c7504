"""Synthetic camera: renders the rig's red platform-joint markers with exact ground truth.

``SyntheticCamera(rig, seed=..., effects=Effects(...)).render(pose, t_s)`` returns a BGR
uint8 frame and a :class:`FrameTruth`. Everything random (distractor layout, sensor
noise) derives from the seed and the frame time, so a frame is reproducible on its own.

Image formation, in order:
  scene (background, base, links, platform plate, markers, distractors, occluders)
  × illumination (gradient, vignetting) → optical blur → sensor noise → white balance
  → 8-bit quantisation → JPEG (optional).
Markers are integrated over the exposure per image row (motion blur and rolling
shutter); the frame time ``t_s`` is the middle of the exposure of row 0, row v starts
``v · line_delay_s`` later. Links and the platform plate are drawn at ``t_s`` only:
they are uniform grey, so their blur would not change what the detector sees.
"""

from __future__ import annotations

import threading
from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np

from vision.board import render_board
from vision.calibration import Calibration
from vision.camera import CameraModel
from vision.coverage import coverage_block, disc_image_ellipse, ellipse_bounds
from vision.geometry import RigGeometry
from vision.lazy import lazy_module

cv2 = lazy_module("cv2")  # OpenCV takes ~0.3 s to import: loaded at its first use

# BGR colours of the scene, 0..255 reflectance at full illumination.
BACKGROUND_BGR = (178.0, 182.0, 186.0)
BASE_BGR = (70.0, 72.0, 75.0)
LINK_BGR = (150.0, 140.0, 128.0)
PLATE_BGR = (62.0, 60.0, 58.0)
MARKER_BGR = (48.0, 42.0, 205.0)
DISTRACTOR_KINDS = ("dot", "strip", "area", "speck")
DISTRACTOR_BGR = ((40.0, 35.0, 200.0), (60.0, 45.0, 225.0), (35.0, 80.0, 195.0), (90.0, 40.0, 190.0))
DIRTY_TILE_PX = 32  # granularity at which a frame tracks the pixels it drew on


@dataclass(frozen=True)
class Occlusion:
    """A link-coloured bar over marker ``joint`` (1..3) while t_start_s ≤ t < t_end_s.

    ``offset_mm`` shifts the bar sideways from the marker centre (partial occlusion)."""

    joint: int
    t_start_s: float
    t_end_s: float
    width_mm: float = 14.0
    offset_mm: float = 0.0


@dataclass(frozen=True)
class Effects:
    """Imaging effects; all default to an ideal camera."""

    exposure_s: float = 0.0
    line_delay_s: float = 0.0  # rolling shutter: row v is exposed v·line_delay_s after row 0
    optical_blur_px: float = 0.0  # Gaussian σ of the lens blur
    read_noise_dn: float = 0.0  # σ of additive noise, 8-bit units
    shot_noise_gain: float = 0.0  # signal-dependent noise variance per DN of signal
    gradient: tuple[float, float] = (0.0, 0.0)  # relative illumination change across u and v
    vignetting: float = 0.0  # relative illumination loss at the image corner
    white_balance_bgr: tuple[float, float, float] = (1.0, 1.0, 1.0)
    jpeg_quality: int | None = None
    n_distractors: int = 0  # static red objects placed off the platform's swept area
    link_label_distractor: bool = False  # a red label moving on leg 1's link
    occlusions: tuple[Occlusion, ...] = ()
    draw_links: bool = True

    @classmethod
    def realistic(cls, **overrides) -> "Effects":
        """A plausible industrial camera at 60 fps: the effects the acceptance tests use."""
        base = dict(
            exposure_s=0.004,
            line_delay_s=0.0,
            optical_blur_px=0.8,
            read_noise_dn=2.0,
            shot_noise_gain=0.05,
            gradient=(0.12, -0.08),
            vignetting=0.1,
            white_balance_bgr=(1.04, 1.0, 0.95),
            jpeg_quality=90,
        )
        base.update(overrides)
        return cls(**base)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["occlusions"] = [asdict(o) for o in self.occlusions]
        return d


@dataclass(frozen=True)
class FrameTruth:
    """Exact ground truth of one rendered frame."""

    t_s: float
    pose: np.ndarray  # (3,) x_mm, y_mm, gamma_deg at t_s
    markers_px: np.ndarray  # (3, 2) centroid of each marker's visible rendered area; NaN if hidden
    visible_fraction: np.ndarray  # (3,) visible share of each marker's area
    projected_px: np.ndarray  # (3, 2) image of each joint at t_s (no blur, no occlusion)

    def to_dict(self) -> dict:
        """JSON-ready form (e.g. for a /camera/truth message); hidden markers are null."""
        return {
            "t_s": self.t_s,
            "x_mm": float(self.pose[0]),
            "y_mm": float(self.pose[1]),
            "gamma_deg": float(self.pose[2]),
            "markers_px": [None if np.isnan(p[0]) else [float(p[0]), float(p[1])] for p in self.markers_px],
            "visible_fraction": [float(v) for v in self.visible_fraction],
            "projected_px": self.projected_px.tolist(),
        }


PoseSource = Callable[[np.ndarray], np.ndarray]


def _as_pose_function(pose, pose_rate) -> PoseSource:
    if callable(pose):
        return pose
    p0 = np.asarray(pose, dtype=float).reshape(3)
    rate = np.zeros(3) if pose_rate is None else np.asarray(pose_rate, dtype=float).reshape(3)

    def at(t_rel):
        t_rel = np.asarray(t_rel, dtype=float)
        return p0 + t_rel[..., None] * rate

    return at


class SyntheticCamera:
    """Renders frames of the rig's platform markers with exact, seed-reproducible truth."""

    def __init__(self, rig, *, camera: CameraModel | None = None, effects: Effects = Effects(), seed: int = 0):
        self.geometry = RigGeometry.from_rig(rig)
        self.camera = camera if camera is not None else CameraModel.from_rig(rig)
        self.effects = effects
        self.seed = int(seed)
        self.marker_radius_mm = self.geometry.marker_diameter_mm / 2.0
        w, h = self.camera.image_size
        u = np.arange(w, dtype=np.float32) / max(w - 1, 1) - 0.5
        v = np.arange(h, dtype=np.float32) / max(h - 1, 1) - 0.5
        gx, gy = effects.gradient
        r2 = (u[None, :] ** 2 + v[:, None] ** 2) / 0.5
        lit = ((1.0 + gx * u[None, :] + gy * v[:, None]) * (1.0 - effects.vignetting * r2)).astype(np.float32)
        self._illumination = cv2.merge([lit, lit, lit])
        self._white_balance = np.empty((h, w, 3), np.float32)
        self._white_balance[:] = np.asarray(effects.white_balance_bgr, np.float32)
        self._dirty = None  # tile mask of the pixels the frame being rendered changed
        self._static = self._render_static()
        # Most of a frame is the static scene: its illuminated, blurred image (and the noise
        # σ of each of its pixels) is computed once, and each frame redoes these steps only
        # around the tiles it drew on (blur and the per-pixel steps are local, so the result
        # is the same as redoing the whole frame).
        self._canvas = self._static.copy()
        self._canvas_lock = threading.Lock()
        lit = cv2.multiply(self._static, self._illumination)
        self._blurred_static = cv2.GaussianBlur(lit, (0, 0), effects.optical_blur_px) if effects.optical_blur_px > 0 else lit
        # OpenCV's kernel size for a float image: round(8σ + 1) | 1; one pixel spare.
        self._blur_margin_px = (int(round(effects.optical_blur_px * 8 + 1)) | 1) // 2 + 1 if effects.optical_blur_px > 0 else 0

    # --- scene pieces --------------------------------------------------------------

    def _fill_polygon(self, img, poly_px, colour, alpha_out=None):
        """Composite filled, anti-aliased polygons (pixel coordinates) into img in place.

        ``poly_px`` is one polygon (n, 2) or a list of them, filled as their union."""
        polys = [np.asarray(p, dtype=float) for p in (poly_px if isinstance(poly_px, list) else [poly_px])]
        allpts = np.vstack(polys)
        h, w = img.shape[:2]
        c0 = max(int(np.floor(allpts[:, 0].min())) - 2, 0)
        c1 = min(int(np.ceil(allpts[:, 0].max())) + 3, w)
        r0 = max(int(np.floor(allpts[:, 1].min())) - 2, 0)
        r1 = min(int(np.ceil(allpts[:, 1].max())) + 3, h)
        if c1 <= c0 or r1 <= r0:
            return
        mask = np.zeros((r1 - r0, c1 - c0), np.uint8)
        shift = 4
        pts = [np.round((p - (c0, r0)) * (1 << shift)).astype(np.int32) for p in polys]
        cv2.fillPoly(mask, pts, 255, lineType=cv2.LINE_AA, shift=shift)
        if cv2.countNonZero(mask) > 0.3 * mask.size:  # compact shape: blend the whole box
            self._blend_box(img, mask, r0, c0, colour, alpha_out)
            self._mark_dirty(r0, r1, c0, c1)
            return
        if self._dirty is not None and alpha_out is None:
            # Long diagonal links cover a few per cent of their bounding box: blend only the
            # runs of tiles they touch (pixels outside the mask are left exactly as they were).
            T = DIRTY_TILE_PX
            tr0, tc0 = r0 // T, c0 // T
            nr, nc = (r1 - 1) // T - tr0 + 1, (c1 - 1) // T - tc0 + 1
            padded = np.zeros((nr * T, nc * T), np.uint8)
            padded[r0 - tr0 * T : r1 - tr0 * T, c0 - tc0 * T : c1 - tc0 * T] = mask
            touched = padded.reshape(nr, T, nc * T).max(axis=1).reshape(nr, nc, T).max(axis=2) > 0
            for i, j0, j1 in _tile_runs(touched):
                br0, bc0 = max((tr0 + i) * T, r0), max((tc0 + j0) * T, c0)
                br1, bc1 = min((tr0 + i + 1) * T, r1), min((tc0 + j1) * T, c1)
                self._blend_box(img, mask[br0 - r0 : br1 - r0, bc0 - c0 : bc1 - c0], br0, bc0, colour, None)
                self._mark_dirty(br0, br1, bc0, bc1)
            return
        rows, cols = np.nonzero(mask)
        a = mask[rows, cols].astype(np.float32)[:, None] * (1.0 / 255.0)
        rows += r0
        cols += c0
        px = img[rows, cols]
        px -= a * (px - np.asarray(colour, np.float32))
        img[rows, cols] = px
        if alpha_out is not None:
            alpha_out[rows, cols] = np.maximum(alpha_out[rows, cols], a[:, 0])
        self._mark_dirty(r0, r1, c0, c1)

    @staticmethod
    def _blend_box(img, mask, r0, c0, colour, alpha_out):
        """img[box] ← img − α·(img − colour) with α = mask / 255, the box at (r0, c0)."""
        a = cv2.cvtColor(mask, cv2.COLOR_GRAY2BGR).astype(np.float32)
        a *= 1.0 / 255.0
        block = img[r0 : r0 + mask.shape[0], c0 : c0 + mask.shape[1]]
        block -= cv2.multiply(cv2.subtract(block, tuple(float(c) for c in colour) + (0.0,)), a)
        if alpha_out is not None:
            region = alpha_out[r0 : r0 + mask.shape[0], c0 : c0 + mask.shape[1]]
            np.maximum(region, a[..., 0], out=region)

    def _mark_dirty(self, r0, r1, c0, c1):
        if self._dirty is not None and r1 > r0 and c1 > c0:
            T = DIRTY_TILE_PX
            self._dirty[r0 // T : (r1 - 1) // T + 1, c0 // T : (c1 - 1) // T + 1] = True

    def _plane_polygon_px(self, poly_mm, subdivide: int = 6):
        """Project a plane polygon, subdividing edges so lens distortion bends them."""
        poly = np.asarray(poly_mm, dtype=float)
        pts = []
        for k in range(len(poly)):
            a, b = poly[k], poly[(k + 1) % len(poly)]
            for s in range(subdivide):
                pts.append(a + (b - a) * s / subdivide)
        return self.camera.project_plane(np.array(pts))

    def _disc_polygon_mm(self, centre_mm, radius_mm, n=32):
        a = np.linspace(0, 2 * np.pi, n, endpoint=False)
        return np.column_stack([centre_mm[0] + radius_mm * np.cos(a), centre_mm[1] + radius_mm * np.sin(a)])

    def _bar_mm(self, a_mm, b_mm, width_mm):
        a, b = np.asarray(a_mm, float), np.asarray(b_mm, float)
        d = b - a
        n = np.array([-d[1], d[0]]) / max(np.hypot(*d), 1e-9) * width_mm / 2
        return np.array([a + n, b + n, b - n, a - n])

    def _render_static(self) -> np.ndarray:
        w, h = self.camera.image_size
        img = np.empty((h, w, 3), np.float32)
        img[:] = BACKGROUND_BGR
        g = self.geometry
        for k in range(3):
            self._fill_polygon(img, self._plane_polygon_px(self._disc_polygon_mm(g.base_joints_mm[k], 12.0), 1), BASE_BGR)
        self.distractors = []  # (kind, centre_px) of each static red object
        rng = np.random.default_rng([self.seed, 0xD15])
        keep_out = self._swept_box_px()
        r_px = self.marker_radius_mm / self._mm_per_px_nominal()
        placed = 0
        tries = 0
        while placed < self.effects.n_distractors and tries < 1000:
            tries += 1
            centre = rng.uniform((0, 0), (w - 1, h - 1))
            if keep_out is not None and np.all(centre >= keep_out[0]) and np.all(centre <= keep_out[1]):
                continue
            # Apart from each other and from the border, so each stays one whole object.
            if np.any(centre < 3 * r_px) or np.any(centre > (w - 1 - 3 * r_px, h - 1 - 3 * r_px)):
                continue
            if any(np.hypot(*(centre - c)) < 14 * r_px for _, c in self.distractors):
                continue
            shape = placed % 4
            colour = DISTRACTOR_BGR[placed % len(DISTRACTOR_BGR)]
            if shape == 0:  # a marker-sized red dot: only geometry can reject it
                rad = r_px * rng.uniform(0.8, 1.2)
                poly = centre + rad * np.column_stack([np.cos(np.linspace(0, 2 * np.pi, 40)), np.sin(np.linspace(0, 2 * np.pi, 40))])
            elif shape == 1:  # an elongated red strip (a cable)
                ang = rng.uniform(0, np.pi)
                d = np.array([np.cos(ang), np.sin(ang)])
                n = np.array([-d[1], d[0]])
                L, W = r_px * rng.uniform(6, 12), r_px * rng.uniform(0.5, 1.0)
                poly = np.array([centre + L * d + W * n, centre + L * d - W * n, centre - L * d - W * n, centre - L * d + W * n])
            elif shape == 2:  # a large red area
                rad = r_px * rng.uniform(3, 5)
                poly = centre + rad * np.column_stack([np.cos(np.linspace(0, 2 * np.pi, 40)), np.sin(np.linspace(0, 2 * np.pi, 40))])
            else:  # a small red speck
                rad = r_px * rng.uniform(0.3, 0.5)
                poly = centre + rad * np.column_stack([np.cos(np.linspace(0, 2 * np.pi, 20)), np.sin(np.linspace(0, 2 * np.pi, 20))])
            self._fill_polygon(img, poly, colour)
            self.distractors.append((DISTRACTOR_KINDS[shape], centre))
            placed += 1
        return img

    def _mm_per_px_nominal(self) -> float:
        """Plane millimetres per pixel at the image centre."""
        w, h = self.camera.image_size
        c = np.array([[(w - 1) / 2, (h - 1) / 2], [(w - 1) / 2 + 1, (h - 1) / 2]])
        p = self.camera.unproject_to_plane(c)
        return float(np.hypot(*(p[1] - p[0])))

    def _swept_box_px(self):
        """Pixel bounding box of the markers over the rig's workspace (kept free of distractors)."""
        ws = self.geometry.workspace
        if not ws:
            return None
        grid = np.array(
            [[x, y, g] for x in ws["x_mm"] for y in ws["y_mm"] for g in np.linspace(*ws["gamma_deg"], 5)], dtype=float
        )
        joints = self.geometry.joints_mm(grid).reshape(-1, 2)
        px = self.camera.project_plane(joints)
        r_px = 4 * self.marker_radius_mm / self._mm_per_px_nominal()
        return px.min(axis=0) - r_px, px.max(axis=0) + r_px

    # --- rendering -----------------------------------------------------------------

    def _marker_ellipses(self, pose_at: PoseSource, joint: int, t_rel):
        """Image ellipses (centres (n, 2), matrices (n, 2, 2)) of a marker at times t_rel (n,)."""
        H = self.camera.plane_to_undistorted
        poses = np.asarray(pose_at(np.asarray(t_rel, dtype=float)), dtype=float).reshape(-1, 3)
        centres_mm = self.geometry.joints_mm(poses)[:, joint]
        c_u, Q_u = disc_image_ellipse(H, centres_mm, self.marker_radius_mm)
        # Local affine model of the distortion over the marker (its size is ≪ the image).
        Ji = np.linalg.inv(self.camera.distortion_jacobian(c_u))
        return self.camera.distort(c_u), np.swapaxes(Ji, 1, 2) @ Q_u @ Ji

    def _marker_block(self, pose_at: PoseSource, joint: int, t_s: float):
        """Exposure-integrated coverage of one marker: (row0, col0, coverage)."""
        e = self.effects
        c_mid, Q_mid = self._marker_ellipses(pose_at, joint, [0.0])
        r0, c0, rows, cols = ellipse_bounds(c_mid[0], Q_mid[0])
        v_first, v_last = r0 - 2, r0 + rows + 2
        t_lo = -e.exposure_s / 2 + max(v_first, 0) * e.line_delay_s
        t_hi = e.exposure_s / 2 + max(v_last, 0) * e.line_delay_s
        if t_hi - t_lo <= 0:
            return r0, c0, coverage_block(c_mid, Q_mid, r0, c0, (rows, cols))[0]
        ends, _ = self._marker_ellipses(pose_at, joint, [t_lo, t_hi])
        n = int(np.clip(np.ceil(np.hypot(*(ends[1] - ends[0])) / 0.05) + 1, 2, 400))
        taus = np.linspace(t_lo, t_hi, n)
        dtau = taus[1] - taus[0]
        centres, Qs = self._marker_ellipses(pose_at, joint, taus)
        # One block covering every sample.
        bounds = np.array([ellipse_bounds(c, Q) for c, Q in ((centres[0], Qs[0]), (centres[-1], Qs[-1]))])
        r0 = int(bounds[:, 0].min())
        c0 = int(bounds[:, 1].min())
        r1 = int((bounds[:, 0] + bounds[:, 2]).max())
        c1 = int((bounds[:, 1] + bounds[:, 3]).max())
        cov = coverage_block(centres, Qs, r0, c0, (r1 - r0, c1 - c0))
        rows_v = np.arange(r0, r1, dtype=float)
        # Row v integrates [v·ld − E/2, v·ld + E/2]; a sample stands for [τ − Δ/2, τ + Δ/2].
        half = max(e.exposure_s, dtau) / 2
        win_lo = rows_v * e.line_delay_s - half
        win_hi = rows_v * e.line_delay_s + half
        weights = np.clip(
            np.minimum(win_hi[:, None], taus[None, :] + dtau / 2) - np.maximum(win_lo[:, None], taus[None, :] - dtau / 2),
            0.0,
            None,
        )
        weights /= np.maximum(weights.sum(axis=1, keepdims=True), 1e-300)
        return r0, c0, np.einsum("nrc,rn->rc", cov, weights)

    def render(self, pose, t_s: float, pose_rate=None, _encoded: bool = False):
        """Render one frame.

        ``pose`` is (x_mm, y_mm, gamma_deg) at ``t_s`` (optionally moving at ``pose_rate``
        per second over the exposure) or a function mapping times relative to ``t_s``
        (array, s) to poses (..., 3). Returns ``(bgr_uint8, FrameTruth)``.
        """
        with self._canvas_lock:
            try:
                return self._render_on_canvas(_as_pose_function(pose, pose_rate), t_s, _encoded)
            except BaseException:
                self._canvas[:] = self._static  # a failed frame must not leave its drawing behind
                self._dirty = None
                raise

    def _render_on_canvas(self, pose_at: PoseSource, t_s: float, _encoded: bool):
        e = self.effects
        g = self.geometry
        img = self._canvas  # the static scene; the tiles drawn on are restored at the end
        h, w = img.shape[:2]
        T = DIRTY_TILE_PX
        self._dirty = np.zeros(((h + T - 1) // T, (w + T - 1) // T), bool)
        pose0 = np.asarray(pose_at(np.array([0.0]))[0], dtype=float)
        joints = g.joints_mm(pose0)
        if e.draw_links:
            links = [self._plane_polygon_px(self._bar_mm(g.base_joints_mm[k], joints[k], 16.0), 4) for k in range(3)]
            self._fill_polygon(img, links, LINK_BGR)
        self._fill_polygon(img, self._plane_polygon_px(g.plate_outline_mm(pose0, margin_mm=12.0), 3), PLATE_BGR)
        if e.link_label_distractor:
            a = g.base_joints_mm[0] + 0.55 * (joints[0] - g.base_joints_mm[0])
            b = g.base_joints_mm[0] + 0.62 * (joints[0] - g.base_joints_mm[0])
            self._fill_polygon(img, self._plane_polygon_px(self._bar_mm(a, b, 10.0), 2), DISTRACTOR_BGR[1])

        markers = np.full((3, 2), np.nan)
        visible = np.zeros(3)
        colour = np.asarray(MARKER_BGR, np.float32)
        occluders = [o for o in e.occlusions if o.t_start_s <= t_s < o.t_end_s]
        occ_alpha = np.zeros((h, w), np.float32) if occluders else None
        blocks = []
        for k in range(3):
            r0, c0, cov = self._marker_block(pose_at, k, t_s)
            # Clip to the image.
            rr0, cc0 = max(r0, 0), max(c0, 0)
            rr1, cc1 = min(r0 + cov.shape[0], h), min(c0 + cov.shape[1], w)
            blocks.append((r0, c0, cov, rr0, cc0, rr1, cc1))
            if rr1 <= rr0 or cc1 <= cc0:
                continue
            a = cov[rr0 - r0 : rr1 - r0, cc0 - c0 : cc1 - c0].astype(np.float32)[..., None]
            block = img[rr0:rr1, cc0:cc1]
            block *= 1.0 - a
            block += a * colour
            self._mark_dirty(rr0, rr1, cc0, cc1)
        for o in occluders:
            k = o.joint - 1
            link_dir = joints[k] - g.base_joints_mm[k]
            link_dir /= max(np.hypot(*link_dir), 1e-9)
            normal = np.array([-link_dir[1], link_dir[0]])
            centre = joints[k] + o.offset_mm * normal
            bar = self._bar_mm(centre - 25 * link_dir, centre + 25 * link_dir, o.width_mm)
            self._fill_polygon(img, self._plane_polygon_px(bar, 4), LINK_BGR, alpha_out=occ_alpha)
        for k, (r0, c0, cov, rr0, cc0, rr1, cc1) in enumerate(blocks):
            total = cov.sum()
            if rr1 <= rr0 or cc1 <= cc0 or total <= 0:
                continue
            seen = cov[rr0 - r0 : rr1 - r0, cc0 - c0 : cc1 - c0]
            if occ_alpha is not None:
                seen = seen * (1.0 - occ_alpha[rr0:rr1, cc0:cc1])
            mass = seen.sum()
            visible[k] = mass / total
            if mass > 1e-9:
                ii, jj = np.mgrid[rr0:rr1, cc0:cc1]
                markers[k] = ((seen * jj).sum() / mass, (seen * ii).sum() / mass)

        runs = [(i * T, min((i + 1) * T, h), j0 * T, min(j1 * T, w)) for i, j0, j1 in _tile_runs(self._dirty)]
        self._dirty = None
        img = self._image_formation(runs, t_s)
        for r0, r1, c0, c1 in runs:
            self._canvas[r0:r1, c0:c1] = self._static[r0:r1, c0:c1]
        if e.white_balance_bgr != (1.0, 1.0, 1.0):
            out = cv2.multiply(img, self._white_balance, dtype=cv2.CV_8U)  # rounds and saturates
        else:
            out = cv2.convertScaleAbs(cv2.max(img, 0.0))  # rounds and saturates to 0..255
        if e.jpeg_quality is not None and not _encoded:
            ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(e.jpeg_quality)])
            out = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        truth = FrameTruth(
            t_s=float(t_s),
            pose=pose0,
            markers_px=markers,
            visible_fraction=visible,
            projected_px=self.camera.project_plane(joints),
        )
        return out, truth

    def _image_formation(self, runs, t_s: float):
        """Illumination, optical blur and sensor noise of the canvas, before white balance.

        The static scene's share comes precomputed; each drawn box (r0, r1, c0, c1) in
        ``runs`` is redone from the canvas, widened by the blur's reach and blurred with
        as much context again (or the image border, which the full-frame blur reflects
        the same way)."""
        e = self.effects
        h, w = self._canvas.shape[:2]
        m = self._blur_margin_px
        noisy = e.read_noise_dn > 0 or e.shot_noise_gain > 0
        img = self._blurred_static.copy()
        if noisy:
            noise = self._noise_window(img, t_s)
            cv2.accumulateProduct(self._sigma_static, noise, img)  # img += σ · noise in one pass
        for r0, r1, c0, c1 in runs:
            o0, o1, p0, p1 = max(r0 - m, 0), min(r1 + m, h), max(c0 - m, 0), min(c1 + m, w)
            i0, i1, q0, q1 = max(o0 - m, 0), min(o1 + m, h), max(p0 - m, 0), min(p1 + m, w)
            lit = cv2.multiply(self._canvas[i0:i1, q0:q1], self._illumination[i0:i1, q0:q1])
            if m:
                lit = cv2.GaussianBlur(lit, (0, 0), e.optical_blur_px)
            part = np.ascontiguousarray(lit[o0 - i0 : o1 - i0, p0 - q0 : p1 - q0])
            if noisy:
                sigma = cv2.LUT(cv2.convertScaleAbs(part), self._sigma_lut)
                cv2.accumulateProduct(sigma, np.ascontiguousarray(noise[o0:o1, p0:p1]), part)
            img[o0:o1, p0:p1] = part
        return img

    def _noise_window(self, img, t_s: float):
        """Gaussian read + shot noise. Drawing 3·W·H normals per frame would dominate the
        render time, so a seeded bank of two frames' worth is drawn once and each frame
        takes a window at a random offset (pixelwise still N(0, 1), reproducible)."""
        e = self.effects
        n = img.size
        if getattr(self, "_noise_bank", None) is None or self._noise_bank.size < 2 * n:
            bank_rng = np.random.default_rng([self.seed, 0xB0A])
            self._noise_bank = bank_rng.standard_normal(2 * n, dtype=np.float32)
            levels = np.arange(256, dtype=np.float32)
            self._sigma_lut = np.sqrt(e.read_noise_dn**2 + e.shot_noise_gain * levels).astype(np.float32)
            self._sigma_static = cv2.LUT(cv2.convertScaleAbs(self._blurred_static), self._sigma_lut)
        rng = np.random.default_rng([self.seed, int(round(t_s * 1e6)) & 0xFFFFFFFFFFFF])
        offset = int(rng.integers(0, n // 16)) * 16  # aligned windows keep cv2 on its fast path
        return self._noise_bank[offset : offset + n].reshape(img.shape)

    def exact_calibration(self):
        """The pixel → plane calibration implied by the camera model (what a perfect
        calibration would recover)."""
        H = np.linalg.inv(self.camera.plane_to_undistorted)
        return Calibration(
            "homography",
            H_mm_from_px=H / H[2, 2],
            camera_matrix=self.camera.camera_matrix,
            dist_coeffs=self.camera.dist_coeffs,
            image_size=self.camera.image_size,
            residual_rms_mm=0.0,
            residual_max_mm=0.0,
            source="synthetic camera model",
        )

    def render_jpeg(self, pose, t_s: float, quality: int | None = None, pose_rate=None):
        """Render and JPEG-encode one frame (for CompressedImage messages): (bytes, truth).

        The frame is encoded once, at ``quality`` (default: the effects' JPEG quality, else 90)."""
        img, truth = self.render(pose, t_s, pose_rate, _encoded=True)
        q = quality if quality is not None else (self.effects.jpeg_quality or 90)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(q)])
        return buf.tobytes(), truth

    def render_checkerboard(self, origin_mm, square_mm: float, inner_corners: tuple[int, int]):
        """A frame of a checkerboard lying on the plane (for calibration): vision.board.render_board
        through this camera's model, lighting, blur and read noise.

        ``inner_corners`` = (columns, rows) of inner corners; the first inner corner sits
        at ``origin_mm`` + (square, square) and the board's rows run along base +x.
        Returns ``(bgr_uint8, corners_mm (N, 2))`` with the corners in OpenCV's order.
        """
        e = self.effects
        return render_board(self.camera, origin_mm, square_mm, inner_corners, illumination=self._illumination,
                            optical_blur_px=e.optical_blur_px, read_noise_dn=e.read_noise_dn, seed=self.seed)


def _tile_runs(tiles: np.ndarray):
    """(row, first column, end column) of each horizontal run of True tiles."""
    padded = np.zeros((tiles.shape[0], tiles.shape[1] + 2), np.int8)
    padded[:, 1:-1] = tiles
    edges = np.diff(padded, axis=1)  # +1 where a run starts, −1 one past its end
    rows, starts = np.nonzero(edges > 0)
    _, ends = np.nonzero(edges < 0)
    return list(zip(rows.tolist(), starts.tolist(), ends.tolist()))


def render(rig, pose, t_s: float, *, seed: int = 0, effects: Effects = Effects(), pose_rate=None):
    """One frame from a fresh camera (convenience; keep a SyntheticCamera for many frames)."""
    return SyntheticCamera(rig, effects=effects, seed=seed).render(pose, t_s, pose_rate)


# --- trajectories ---------------------------------------------------------


def workspace_trajectory(rig, seed: int = 0, n_terms: int = 3):
    """A smooth seeded pose trajectory inside the rig's workspace: pose(t_s) → (..., 3).

    Each coordinate is the workspace centre plus a sum of sinusoids whose amplitudes
    sum to at most the half range, so the path never leaves the workspace.
    """
    ws = RigGeometry.from_rig(rig).workspace
    rng = np.random.default_rng([int(seed), 0x7A1])
    names = ("x_mm", "y_mm", "gamma_deg")
    centre = np.array([(ws[n][0] + ws[n][1]) / 2 for n in names])
    half = np.array([(ws[n][1] - ws[n][0]) / 2 for n in names]) * 0.9
    freq = rng.uniform(0.05, 0.35, (3, n_terms))
    phase = rng.uniform(0, 2 * np.pi, (3, n_terms))
    amp = rng.dirichlet(np.ones(n_terms), 3) * half[:, None]

    def pose(t_s):
        t = np.asarray(t_s, dtype=float)[..., None, None]
        return centre + (amp * np.sin(2 * np.pi * freq * t + phase)).sum(axis=-1)

    return pose
