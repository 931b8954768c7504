"""Red spheres at fixed base-frame places seen by a camera (markers on the base, for the
extrinsics from base markers): each pixel is the Lambert-shaded coverage of n×n rays, with
the camera's exact lens model (rays through the undistorted pixel), on a grey plate."""

from __future__ import annotations

import numpy as np

from vision.camera import CameraModel
from vision.lazy import lazy_module

cv2 = lazy_module("cv2")  # OpenCV takes ~0.3 s to import: loaded at its first use

PLATE_BGR = (150.0, 150.0, 150.0)
SPHERE_BGR = (40.0, 40.0, 220.0)
AMBIENT = 0.35


def render_spheres(camera: CameraModel, centres_base_mm, diameter_mm: float, *, samples: int = 4,
                   read_noise_dn: float = 0.0, seed: int = 0):
    """A BGR uint8 frame of the spheres, and their true image centroids (M, 2) px."""
    w, h = camera.image_size
    img = np.empty((h, w, 3), np.float32)
    img[:] = PLATE_BGR
    C = camera.to_camera(np.asarray(centres_base_mm, dtype=float).reshape(-1, 3))
    r = diameter_mm / 2
    f = camera.camera_matrix[0, 0]
    offsets = (np.arange(samples) + 0.5) / samples - 0.5
    centroids = np.full((len(C), 2), np.nan)
    for j in np.argsort(-C[:, 2]):  # far to near: a nearer sphere paints over
        c = C[j]
        if c[2] <= r:
            continue
        u, v = camera.project_points(camera.R_cam_base.T @ (c - camera.t_cam_base_mm))
        half = f * r / (c[2] - r) * 1.2 + 3
        c0, c1 = max(int(u - half), 0), min(int(u + half) + 2, w)
        r0, r1 = max(int(v - half), 0), min(int(v + half) + 2, h)
        if c1 <= c0 or r1 <= r0:
            continue
        U, V = np.meshgrid(np.arange(c0, c1, dtype=float), np.arange(r0, r1, dtype=float))
        sub = np.stack(np.broadcast_arrays(U[:, None, :, None] + offsets[None, None, None, :],
                                           V[:, None, :, None] + offsets[None, :, None, None]), axis=-1)
        d = camera.rays(sub)
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        b = np.einsum("...k,k->...", d, c)
        disc = b * b - (c @ c - r * r)
        hit = disc >= 0
        t = b - np.sqrt(np.where(hit, disc, 0.0))
        normal = (d * t[..., None] - c) / r
        lambert = np.clip(-np.einsum("...k,...k->...", normal, d), 0.0, 1.0)
        cover = hit.mean(axis=(1, 3)).astype(np.float32)
        shade = np.where(hit, AMBIENT + (1 - AMBIENT) * lambert, 0.0).mean(axis=(1, 3)).astype(np.float32)
        block = img[r0:r1, c0:c1]
        block *= (1.0 - cover)[..., None]
        block += shade[..., None] * np.asarray(SPHERE_BGR, np.float32)
        if cover.sum() > 0:
            centroids[j] = ((cover * U).sum() / cover.sum(), (cover * V).sum() / cover.sum())
    if read_noise_dn > 0:
        img += read_noise_dn * np.random.default_rng([int(seed), 0x5BE]).standard_normal(img.shape, dtype=np.float32)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8), centroids
