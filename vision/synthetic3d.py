"""Synthetic camera for spatial rigs: the tracked body's marker spheres, the links and the
platform plate, seen through a pinhole camera with lens distortion, with exact truth.

``SpatialSyntheticCamera(rig, effects=Effects(...)).render(pose, t_s)`` returns a BGR uint8
frame and a :class:`FrameTruth3D`. The scene comes from the mechanism interface only (marker
positions by ``point_motion``, the links from each leg body's origin to its platform joint of
``inverse``), so any kind with ``[[markers]]`` renders; poses are the kind's internal units.

Image formation: background and base plate (static) → links (capsules of radius
``link_radius_mm``) and plate at ``t_s`` → marker spheres by ray casting, n×n rays per pixel
and ``time_samples`` instants over the exposure (motion blur), each ray shaded by a light on
the camera axis (a ring light: Lambert term n·v, symmetric about the sphere's image) and
hidden where a link, an extra occluder or a nearer marker meets it first → illumination
(gradient, vignetting) → optical blur → read and shot noise → white balance → 8 bits → JPEG.
Everything random derives from the seed and the frame time. Rolling shutter is not modelled
here (the planar camera has it).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from vision.camera import CameraModel
from vision.camera_calibration import CameraCalibration
from vision.errors import VisionError
from vision.lazy import lazy_module
from vision.markers3d import MarkerLayout
from vision.synthetic import BACKGROUND_BGR, BASE_BGR, LINK_BGR, MARKER_BGR, PLATE_BGR, Effects
from vision.synthetic_video import truth_file_errors, write_frames
from vision.textfile import read_text
from vision.video import timestamps_path, write_timestamps

cv2 = lazy_module("cv2")  # OpenCV takes ~0.3 s to import: loaded at its first use

TRUTH_FORMAT = "hil-vision-truth3d/1"
# The plate reaches this far past the platform joints (a plate larger than its joint circle,
# so markers near the joints sit on a uniform surface).
PLATE_RIM_MM = 35.0
AMBIENT = 0.35  # share of a marker's brightness that does not depend on its surface normal


@dataclass(frozen=True)
class Capsule:
    """An extra occluder (a hand, a cable): a capsule between base-frame points a and b (mm),
    present while t_start_s ≤ t < t_end_s."""

    a_mm: tuple[float, float, float]
    b_mm: tuple[float, float, float]
    radius_mm: float
    t_start_s: float = -math.inf
    t_end_s: float = math.inf


@dataclass(frozen=True)
class FrameTruth3D:
    """Exact truth of one frame: the pose at ``t_s`` (internal units), each marker's visible
    rendered centroid (NaN when hidden) and share, and its centre's projection at ``t_s``."""

    t_s: float
    pose: np.ndarray  # (n_pose,) mm, rad
    markers_px: np.ndarray  # (M, 2)
    visible_fraction: np.ndarray  # (M,)
    projected_px: np.ndarray  # (M, 2)
    edge_names: tuple[str, ...]  # the pose's names at the edges: x_mm ... yaw_deg
    angular: np.ndarray  # (n_pose,) bool: coordinates in rad

    def to_dict(self) -> dict:
        """JSON-ready form (a /camera/truth message): the pose by its edge names (mm, deg),
        hidden markers as null."""
        pose = np.array(self.pose, dtype=float)
        pose[self.angular] = np.degrees(pose[self.angular])
        return {
            "t_s": self.t_s,
            **{name: float(v) for name, v in zip(self.edge_names, pose)},
            "markers_px": [None if np.isnan(q[0]) else [float(q[0]), float(q[1])] for q in self.markers_px],
            "visible_fraction": [float(v) for v in self.visible_fraction],
            "projected_px": self.projected_px.tolist(),
        }


PoseSource = Callable[[np.ndarray], np.ndarray]


def _ray_sphere(d, centre, radius):
    """Distance along unit rays d (..., 3) from the origin to a sphere; inf where missed, and
    the Lambert term n·(−d) at the hit."""
    b = d @ centre
    disc = b * b - (centre @ centre - radius * radius)
    root = np.sqrt(np.maximum(disc, 0.0))
    t = np.where((disc > 0) & (b - root > 0), b - root, np.inf)
    return t, root / radius


def _ray_capsule(d, a, b, radius):
    """Distance along unit rays d (..., 3) from the origin to a capsule a–b; inf where missed
    (the closed form of a ray against a cylinder with spherical caps)."""
    ba = b - a
    oa = -a
    baba = ba @ ba
    bard = d @ ba
    baoa = ba @ oa
    rdoa = d @ oa
    oaoa = oa @ oa
    qa = baba - bard * bard
    qb = baba * rdoa - baoa * bard
    qc = baba * oaoa - baoa * baoa - radius * radius * baba
    h = qb * qb - qa * qc
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (-qb - np.sqrt(np.maximum(h, 0.0))) / qa
    y = baoa + t * bard
    side = (h >= 0) & (y > 0) & (y < baba) & (t > 0)
    out = np.where(side, t, np.inf)
    for cap in (a, b):
        tc, _ = _ray_sphere(d, cap, radius)
        out = np.minimum(out, tc)
    return out


class SpatialSyntheticCamera:
    """Renders a spatial rig's markers with exact, seed-reproducible truth."""

    def __init__(self, rig, *, camera: CameraModel | None = None, effects: Effects = Effects(), seed: int = 0,
                 link_radius_mm: float = 8.0, occluders: tuple[Capsule, ...] = (), samples: int = 3,
                 time_samples: int = 5):
        self.layout = MarkerLayout.from_rig(rig)
        self.mechanism = rig.mechanism
        self.camera = camera if camera is not None else CameraModel.from_rig(rig)
        self.effects = effects
        self.seed = int(seed)
        self.link_radius_mm = float(link_radius_mm)
        self.occluders = tuple(occluders)
        self.samples = int(samples)
        self.time_samples = int(time_samples) if effects.exposure_s > 0 else 1
        self.legs = [(i, b.leg) for i, b in enumerate(self.mechanism.bodies) if b.role == "leg"]
        w, h = self.camera.image_size
        u = np.arange(w, dtype=np.float32) / max(w - 1, 1) - 0.5
        v = np.arange(h, dtype=np.float32) / max(h - 1, 1) - 0.5
        gx, gy = effects.gradient
        r2 = (u[None, :] ** 2 + v[:, None] ** 2) / 0.5
        lit = ((1.0 + gx * u[None, :] + gy * v[:, None]) * (1.0 - effects.vignetting * r2)).astype(np.float32)
        self._illumination = cv2.merge([lit, lit, lit])
        self._static = self._render_static()
        self._noise_bank = None
        self._sigma_lut = None

    # --- scene ---------------------------------------------------------------------------

    def _links(self, poses):
        """Link capsules (n_t, n_legs, 2, 3) in the base frame: leg body origin → platform joint."""
        poses = np.asarray(poses, dtype=float)
        joints = self.mechanism.inverse(poses).platform_joints_mm
        zero = np.zeros_like(poses)
        ends = []
        for body, leg in self.legs:
            origin = self.mechanism.point_motion(poses, zero, zero, body, np.zeros(3))[0]
            ends.append(np.stack([origin, joints[..., leg, :]], axis=-2))
        return np.stack(ends, axis=-3) if ends else np.zeros(poses.shape[:-1] + (0, 2, 3))

    def _render_static(self):
        w, h = self.camera.image_size
        img = np.empty((h, w, 3), np.float32)
        img[:] = BACKGROUND_BGR
        centre = self.layout.workspace_centre
        links = self._links(centre[None])[0]
        self.distractors = []
        if len(links):
            base = links[:, 0, :2]
            c = base.mean(axis=0)
            radius = float(np.max(np.linalg.norm(base - c, axis=1))) + 25.0
            a = np.linspace(0, 2 * np.pi, 64, endpoint=False)
            ring = np.column_stack([c[0] + radius * np.cos(a), c[1] + radius * np.sin(a), np.zeros(64)])
            self._fill(img, self.camera.project_points(ring), BASE_BGR)
        rng = np.random.default_rng([self.seed, 0xD15])
        swept = self._swept_box_px()
        r_px = self._marker_radius_px(self.layout.positions_base(centre)).mean()
        tries = 0
        while len(self.distractors) < self.effects.n_distractors and tries < 2000:
            tries += 1
            p = rng.uniform((3 * r_px, 3 * r_px), (w - 1 - 3 * r_px, h - 1 - 3 * r_px))
            if np.all(p >= swept[0]) and np.all(p <= swept[1]):
                continue
            if any(np.hypot(*(p - q)) < 10 * r_px for q in self.distractors):
                continue
            a = np.linspace(0, 2 * np.pi, 40, endpoint=False)
            rad = r_px * rng.uniform(0.8, 1.2)
            self._fill(img, p + rad * np.column_stack([np.cos(a), np.sin(a)]), MARKER_BGR)
            self.distractors.append(p)
        return img

    def _swept_box_px(self):
        L = self.layout
        corners = np.array(np.meshgrid(*[[-1.0, 1.0]] * len(L.workspace_half))).reshape(len(L.workspace_half), -1).T
        poses = L.workspace_centre + corners * L.workspace_half
        px = self.camera.project_points(L.positions_base(poses)).reshape(-1, 2)
        r = 3 * self._marker_radius_px(L.positions_base(L.workspace_centre)).max()
        return px.min(axis=0) - r, px.max(axis=0) + r

    def _marker_radius_px(self, centres_base):
        z = self.camera.to_camera(centres_base)[..., 2]
        return self.camera.camera_matrix[0, 0] * (self.layout.diameter_mm / 2) / z

    @staticmethod
    def _fill(img, poly_px, colour):
        pts = np.round(np.asarray(poly_px, dtype=float) * 16).astype(np.int32)
        cv2.fillPoly(img, [pts], tuple(float(c) for c in colour), lineType=cv2.LINE_AA, shift=4)

    def _capsule_polygon(self, a, b, radius):
        """Image outline of a capsule a–b (base frame): a quad between the projected ends,
        each end as wide as the capsule appears there."""
        pa, pb = self.camera.project_points(np.array([a, b]))
        za, zb = self.camera.to_camera(np.array([a, b]))[:, 2]
        f = self.camera.camera_matrix[0, 0]
        d = pb - pa
        n = np.array([-d[1], d[0]]) / max(np.hypot(*d), 1e-9)
        wa, wb = f * radius / za, f * radius / zb
        return np.array([pa + wa * n, pb + wb * n, pb - wb * n, pa - wa * n])

    # --- rendering -----------------------------------------------------------------------

    def render(self, pose, t_s: float, pose_rate=None):
        """One frame. ``pose`` (n_pose,) internal units at ``t_s`` (moving at ``pose_rate``
        per second over the exposure), or a function of times relative to ``t_s`` (s) →
        poses (..., n_pose). Returns ``(bgr_uint8, FrameTruth3D)``."""
        pose_at = _as_pose_function(pose, pose_rate)
        e = self.effects
        L = self.layout
        cam = self.camera
        h, w = self._static.shape[:2]
        n_t = self.time_samples
        t_rel = ((np.arange(n_t) + 0.5) / n_t - 0.5) * e.exposure_s if n_t > 1 else np.zeros(1)
        poses = np.asarray(pose_at(t_rel), dtype=float).reshape(n_t, -1)
        pose0 = np.asarray(pose_at(np.zeros(1)), dtype=float).reshape(-1)
        if not np.all(np.isfinite(poses)):
            raise VisionError(f"t = {t_s:.6f} s: the pose to render is not finite")
        img = self._static.copy()
        links_t = self._links(poses)  # (n_t, n_legs, 2, 3)
        links0 = self._links(pose0[None])[0]
        cam_depth = [cam.to_camera(l.mean(axis=0))[2] for l in links0]
        for k in np.argsort(cam_depth)[::-1]:
            self._fill(img, self._capsule_polygon(links0[k, 0], links0[k, 1], self.link_radius_mm), LINK_BGR)
        joints0 = self.mechanism.inverse(pose0).platform_joints_mm
        if len(joints0) >= 3:
            c = joints0.mean(axis=0)
            rim = c + (joints0 - c) * (1 + PLATE_RIM_MM / max(np.linalg.norm(joints0 - c, axis=1).mean(), 1e-9))
            hull = cv2.convexHull(cam.project_points(rim).astype(np.float32)).reshape(-1, 2)
            self._fill(img, hull, PLATE_BGR)
        active = [o for o in self.occluders if o.t_start_s <= t_s < o.t_end_s]
        for o in active:
            self._fill(img, self._capsule_polygon(np.asarray(o.a_mm, float), np.asarray(o.b_mm, float), o.radius_mm), LINK_BGR)

        centres_t = cam.to_camera(L.positions_base(poses))  # (n_t, M, 3) camera frame
        links_cam = cam.to_camera(links_t)
        occ_cam = [cam.to_camera(np.array([o.a_mm, o.b_mm], dtype=float)) for o in active]
        radii = L.diameter_mm / 2
        f = cam.camera_matrix[0, 0]
        M = L.n_markers
        markers_px = np.full((M, 2), np.nan)
        visible = np.zeros(M)
        colour = np.asarray(MARKER_BGR, np.float32)
        n = self.samples
        offsets = (np.arange(n) + 0.5) / n - 0.5
        for j in range(M):
            z = centres_t[:, j, 2]
            if np.any(z <= radii[j]):
                continue
            px = cam.project_points(L.positions_base(poses)[:, j])
            r_px = f * radii[j] / z.min() * 1.3 + 3
            c0 = max(int(np.floor(px[:, 0].min() - r_px)), 0)
            c1 = min(int(np.ceil(px[:, 0].max() + r_px)) + 1, w)
            r0 = max(int(np.floor(px[:, 1].min() - r_px)), 0)
            r1 = min(int(np.ceil(px[:, 1].max() + r_px)) + 1, h)
            if c1 <= c0 or r1 <= r0:
                continue
            U, V = np.meshgrid(np.arange(c0, c1, dtype=float), np.arange(r0, r1, dtype=float))
            sub = np.stack([U[:, None, :, None] + offsets[None, None, None, :] + 0 * offsets[None, :, None, None],
                            V[:, None, :, None] + offsets[None, :, None, None] + 0 * offsets[None, None, None, :]], axis=-1)
            d = cam.rays(sub)  # (rows, n, cols, n, 3)
            box = (c0, r0, c1, r1)
            # Only occluders whose image meets this box and that reach nearer than the marker
            # can hide it: the others are not ray-tested (most of the cost otherwise).
            near = z.max() + radii[j]
            others = [k for k in range(M) if k != j and self._overlaps(box, centres_t[:, k], radii[k], near)]
            link_ids = [q for q in range(links_cam.shape[1]) if self._overlaps(box, links_cam[:, q].reshape(-1, 3), self.link_radius_mm, near)]
            occ_ids = [q for q, ends in enumerate(occ_cam) if self._overlaps(box, ends, active[q].radius_mm, near)]
            hit_any = np.zeros(d.shape[:-1])
            shade = np.zeros(d.shape[:-1])
            unhidden = np.zeros(d.shape[:-1])
            for ti in range(n_t):
                t_hit, lambert = _ray_sphere(d, centres_t[ti, j], radii[j])
                hit = np.isfinite(t_hit)
                nearest = np.full(t_hit.shape, np.inf)
                for k in others:
                    nearest = np.minimum(nearest, _ray_sphere(d, centres_t[ti, k], radii[k])[0])
                for q in link_ids:
                    link = links_cam[ti, q]
                    nearest = np.minimum(nearest, _ray_capsule(d, link[0], link[1], self.link_radius_mm))
                for q in occ_ids:
                    ends = occ_cam[q]
                    nearest = np.minimum(nearest, _ray_capsule(d, ends[0], ends[1], active[q].radius_mm))
                seen = hit & (nearest > t_hit)
                hit_any += hit
                unhidden += seen
                shade += np.where(seen, AMBIENT + (1 - AMBIENT) * lambert, 0.0)
            per = n * n * n_t
            a = (unhidden.sum(axis=(1, 3)) / per).astype(np.float32)
            s = (shade.sum(axis=(1, 3)) / per).astype(np.float32)
            block = img[r0:r1, c0:c1]
            block *= (1.0 - a)[..., None]
            block += s[..., None] * colour
            total = hit_any.sum()
            if total > 0:
                visible[j] = unhidden.sum() / total
                mass = a.sum()
                if mass > 1e-9:
                    markers_px[j] = ((a * U).sum() / mass, (a * V).sum() / mass)
        out = self._image_formation(img, t_s)
        truth = FrameTruth3D(float(t_s), pose0, markers_px, visible, cam.project_points(L.positions_base(pose0)),
                             L.edge_names, L.angular)
        return out, truth

    def render_jpeg(self, pose_edge, t_s: float, quality: int | None = None, pose_rate=None):
        """One frame JPEG-encoded (for CompressedImage messages), the pose and its rate in edge
        units (mm, deg, as SIM_TRUTH carries them): (bytes, FrameTruth3D)."""
        L = self.layout
        pose = L.from_edge(np.asarray(pose_edge, dtype=float))
        rate = None if pose_rate is None else L.from_edge(np.asarray(pose_rate, dtype=float))
        img, truth = self.render(pose, t_s, rate)
        q = quality if quality is not None else (self.effects.jpeg_quality or 90)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(q)])
        if not ok:
            raise VisionError(f"t = {t_s:.6f} s: JPEG encoding failed")
        return buf.tobytes(), truth

    def _overlaps(self, box, points_cam, radius_mm, near_mm) -> bool:
        """Whether a shape (the hull of spheres of ``radius_mm`` about camera-frame points (k, 3))
        can cover pixels of ``box`` (c0, r0, c1, r1) and come nearer than ``near_mm``."""
        pts = np.asarray(points_cam, dtype=float).reshape(-1, 3)
        if pts[:, 2].min() - radius_mm > near_mm:
            return False
        if np.any(pts[:, 2] <= radius_mm):
            return True  # reaches the camera: test it, do not guess
        K = self.camera.camera_matrix
        und = np.column_stack([K[0, 0] * pts[:, 0] / pts[:, 2] + K[0, 2], K[1, 1] * pts[:, 1] / pts[:, 2] + K[1, 2]])
        px = self.camera.distort(und)
        grow = K[0, 0] * radius_mm / pts[:, 2].min() * 1.2 + 2
        lo, hi = px.min(axis=0) - grow, px.max(axis=0) + grow
        c0, r0, c1, r1 = box
        if hi[0] < c0 or lo[0] > c1 or hi[1] < r0 or lo[1] > r1:
            return False
        return True

    def _image_formation(self, img, t_s: float):
        e = self.effects
        img = cv2.multiply(img, self._illumination)
        if e.optical_blur_px > 0:
            img = cv2.GaussianBlur(img, (0, 0), e.optical_blur_px)
        if e.read_noise_dn > 0 or e.shot_noise_gain > 0:
            n = img.size
            if self._noise_bank is None:
                self._noise_bank = np.random.default_rng([self.seed, 0xB0A]).standard_normal(2 * n, dtype=np.float32)
            rng = np.random.default_rng([self.seed, int(round(t_s * 1e6)) & 0xFFFFFFFFFFFF])
            offset = int(rng.integers(0, n // 16)) * 16
            noise = self._noise_bank[offset : offset + n].reshape(img.shape)
            if self._sigma_lut is None:
                levels = np.arange(256, dtype=np.float32)
                self._sigma_lut = np.sqrt(e.read_noise_dn**2 + e.shot_noise_gain * levels).astype(np.float32)
            sigma = cv2.LUT(cv2.convertScaleAbs(img), self._sigma_lut)  # σ of each pixel's signal level
            cv2.accumulateProduct(sigma, noise, img)  # img += σ · noise in one pass
        if e.white_balance_bgr != (1.0, 1.0, 1.0):
            img = img * np.asarray(e.white_balance_bgr, np.float32)
        out = cv2.convertScaleAbs(cv2.max(img, 0.0))
        if e.jpeg_quality is not None:
            ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(e.jpeg_quality)])
            out = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        return out

    def exact_calibration(self):
        """The camera calibration a perfect calibration would recover."""
        return CameraCalibration.from_camera_model(self.camera, source="synthetic camera model")


def _as_pose_function(pose, pose_rate) -> PoseSource:
    if callable(pose):
        return pose
    p0 = np.asarray(pose, dtype=float).ravel()
    rate = np.zeros_like(p0) if pose_rate is None else np.asarray(pose_rate, dtype=float).ravel()

    def at(t_rel):
        return p0 + np.asarray(t_rel, dtype=float)[..., None] * rate

    return at


# --- trajectories and video -------------------------------------------------------------------


def workspace_trajectory3d(rig, seed: int = 0, n_terms: int = 3, fraction: float = 0.9):
    """A smooth seeded trajectory inside the rig's workspace box: pose(t_s) → (..., n_pose),
    internal units; each coordinate is the box centre plus sinusoids whose amplitudes sum to
    ``fraction`` of the half range."""
    L = MarkerLayout.from_rig(rig)
    k = L.workspace_centre.size
    rng = np.random.default_rng([int(seed), 0x7A3])
    freq = rng.uniform(0.05, 0.35, (k, n_terms))
    phase = rng.uniform(0, 2 * np.pi, (k, n_terms))
    amp = rng.dirichlet(np.ones(n_terms), k) * (L.workspace_half * fraction)[:, None]
    centre = L.workspace_centre

    def pose(t_s):
        t = np.asarray(t_s, dtype=float)[..., None, None]
        return centre + (amp * np.sin(2 * np.pi * freq * t + phase)).sum(axis=-1)

    return pose


def render_video3d(camera: SpatialSyntheticCamera, path, times_s, pose_at: PoseSource, *, fourcc: str = "MJPG",
                   fps: float | None = None, truth_path=None, progress=None, mjpeg_quality: int = 95):
    """Render frames at ``times_s`` of ``pose_at(t_s)`` into a video file (OpenCV writer), a
    truth JSON (default ``PATH.truth.json``, :func:`load_truth3d`) and ``PATH.timestamps.csv``."""
    path = Path(path)
    times = np.asarray(times_s, dtype=float)
    truths, fps = write_frames(camera, path, times, pose_at, fourcc=fourcc, fps=fps, progress=progress,
                               mjpeg_quality=mjpeg_quality)
    L = camera.layout
    edge = L.to_edge(np.array([tr.pose for tr in truths])) if truths else np.zeros((0, len(L.edge_names)))
    doc = {
        "format": TRUTH_FORMAT,
        "video": path.name,
        "fps": fps,
        "seed": camera.seed,
        "markers": list(L.names),
        "camera": camera.camera.to_dict(),
        "effects": camera.effects.to_dict(),
        "frames": {
            "t_s": [tr.t_s for tr in truths],
            **{name: edge[:, k].tolist() for k, name in enumerate(L.edge_names)},
            "markers_px": [[None if np.isnan(p[0]) else p.tolist() for p in tr.markers_px] for tr in truths],
            "visible_fraction": [tr.visible_fraction.tolist() for tr in truths],
            "projected_px": [tr.projected_px.tolist() for tr in truths],
        },
    }
    truth_path = Path(truth_path) if truth_path else path.with_name(path.name + ".truth.json")
    truth_path.write_text(json.dumps(doc))
    write_timestamps(timestamps_path(path), times)
    return truths


def load_truth3d(path) -> dict:
    """A truth file of :func:`render_video3d`: ``t_s``, one array per edge pose name,
    ``markers_px`` (N, M, 2) NaN where hidden, ``visible_fraction``, ``projected_px``."""
    with truth_file_errors(path, "3-D truth JSON", (json.JSONDecodeError, AttributeError, TypeError, ValueError)):
        doc = json.loads(read_text(path, VisionError))
        if not isinstance(doc, dict) or doc.get("format") != TRUTH_FORMAT:
            raise VisionError(f"{path}: key 'format' must be {TRUTH_FORMAT!r}")
        frames = doc["frames"]
        out = {k: np.asarray(v, dtype=float) for k, v in frames.items() if k not in ("markers_px",)}
        out["markers_px"] = np.array([[[np.nan, np.nan] if p is None else p for p in fr] for fr in frames["markers_px"]], dtype=float)
        out["markers"] = doc["markers"]
    return out
