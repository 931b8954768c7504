"""Synthetic calibration boards: a checkerboard lying on the plane z = 0 of {1}, seen by any
:class:`~vision.camera.CameraModel` (a tilted, turned or distant camera gives the varied views
that ``cv2.calibrateCamera`` needs: the board stays put and the camera moves, which is the
same relative geometry).

Corner detectors resolve hundredths of a pixel, finer than a drawing primitive's edges
(cv2.fillPoly's anti-aliasing grows shapes by ~0.7 px), so each pixel is the mean of n×n
samples of the board pattern mapped back onto the plane.
"""

from __future__ import annotations

import numpy as np

from vision.camera import CameraModel, apply_homography
from vision.lazy import lazy_module

cv2 = lazy_module("cv2")  # OpenCV takes ~0.3 s to import: loaded at its first use

BACKGROUND_BGR = (178.0, 182.0, 186.0)
BLACK_DN, WHITE_DN = 25.0, 235.0


def board_corners_mm(origin_mm, square_mm: float, inner_corners: tuple[int, int]) -> np.ndarray:
    """Inner corners (N, 2) on the plane, row-major along base +x then +y (OpenCV's order for
    a board whose first inner corner sits at ``origin_mm`` + (square, square))."""
    nx, ny = inner_corners
    ox, oy = origin_mm
    xs = ox + square_mm * (1 + np.arange(nx))
    ys = oy + square_mm * (1 + np.arange(ny))
    return np.array([[x, y] for y in ys for x in xs])


def render_board(
    camera: CameraModel,
    origin_mm,
    square_mm: float,
    inner_corners: tuple[int, int],
    *,
    illumination=None,
    optical_blur_px: float = 0.0,
    read_noise_dn: float = 0.0,
    seed: int = 0,
    samples: int = 4,
):
    """A BGR uint8 frame of the board and its inner corners (N, 2) mm in OpenCV's order.

    ``illumination``: optional (h, w, 3) float32 gain image; the blur and noise are the
    camera's optical blur σ (px) and read noise σ (8-bit units)."""
    nx, ny = inner_corners
    w, h = camera.image_size
    img = np.empty((h, w, 3), np.float32)
    img[:] = BACKGROUND_BGR
    ox, oy = origin_mm
    size_mm = np.array([(nx + 1) * square_mm, (ny + 1) * square_mm])
    outline = np.array([[0, 0], [size_mm[0], 0], size_mm, [0, size_mm[1]]]) + (ox, oy)
    edge = np.linspace(0.0, 1.0, 24, endpoint=False)[:, None]
    ring = np.vstack([a + (b - a) * edge for a, b in zip(outline, np.roll(outline, -1, axis=0))])
    px = camera.project_plane(ring)
    c0, r0 = np.maximum(np.floor(px.min(axis=0)).astype(int) - 1, 0)
    c1, r1 = np.minimum(np.ceil(px.max(axis=0)).astype(int) + 2, (w, h))
    if c1 > c0 and r1 > r0:
        n = int(samples)
        offsets = (np.arange(n) + 0.5) / n - 0.5
        # Undistortion is iterative and smooth: solved at the pixel centres only, and carried
        # to the sub-pixel samples by its local derivative (the error is second order in a
        # half pixel, ~1e-6 px); undistorted pixels map to the plane by an exact homography.
        U, V = np.meshgrid(np.arange(c0 - 1, c1 + 1, dtype=float), np.arange(r0 - 1, r1 + 1, dtype=float))
        und = camera.undistort(np.stack([U, V], axis=-1))
        d_du = (und[1:-1, 2:] - und[1:-1, :-2]) / 2
        d_dv = (und[2:, 1:-1] - und[:-2, 1:-1]) / 2
        centre = und[1:-1, 1:-1]
        H_inv = np.linalg.inv(camera.plane_to_undistorted)

        def cells(points_und):
            plane = apply_homography(H_inv, points_und)
            i = np.floor((plane[..., 0] - ox) / square_mm)
            j = np.floor((plane[..., 1] - oy) / square_mm)
            on_board = (i >= 0) & (i <= nx) & (j >= 0) & (j <= ny)
            return np.where(on_board, (i + j) % 2, -1.0)  # 0 black, 1 white, -1 off the board

        code = cells(centre)
        # Only pixels next to an edge of the pattern need sub-pixel samples (a few per cent).
        pad = np.pad(code, 1, mode="edge")
        edge = np.zeros(code.shape, bool)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                edge |= pad[1 + dr : pad.shape[0] - 1 + dr, 1 + dc : pad.shape[1] - 1 + dc] != code
        value = np.where(code == 0, BLACK_DN, WHITE_DN)
        share = (code >= 0).astype(float)
        rr, cc = np.nonzero(edge)
        if rr.size:
            sub = (centre[rr, cc][:, None, None, :] + offsets[None, :, None, None] * d_dv[rr, cc][:, None, None, :]
                   + offsets[None, None, :, None] * d_du[rr, cc][:, None, None, :])
            c = cells(sub).reshape(rr.size, -1)
            on = c >= 0
            share[rr, cc] = on.mean(axis=1)
            value[rr, cc] = np.where(c == 0, BLACK_DN, np.where(on, WHITE_DN, 0.0)).mean(axis=1)
        board = np.where(code >= 0, value, 0.0)
        board[rr, cc] = value[rr, cc]
        block = img[r0:r1, c0:c1]
        block *= (1.0 - share)[..., None].astype(np.float32)
        block += board[..., None].astype(np.float32)
    if illumination is not None:
        img = cv2.multiply(img, illumination)
    if optical_blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), optical_blur_px)
    rng = np.random.default_rng([int(seed), 0xCA1])
    if read_noise_dn > 0:
        img += read_noise_dn * rng.standard_normal(img.shape, dtype=np.float32)
    out = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    return out, board_corners_mm(origin_mm, square_mm, inner_corners)


def calibration_views(
    width_px: int,
    height_px: int,
    focal_px: float,
    dist_coeffs,
    board_centre_mm,
    n_views: int,
    *,
    distance_mm: float = 1000.0,
    max_tilt_deg: float = 30.0,
    seed: int = 0,
    principal_offset_px=(0.0, 0.0),
) -> list[CameraModel]:
    """``n_views`` cameras of one intrinsics (f, distortion) looking at a board centre from
    seeded tilts, turns and distances: the views a person waving a board would take."""
    rng = np.random.default_rng([int(seed), 0xB0D])
    cams = []
    for k in range(int(n_views)):
        d = distance_mm * rng.uniform(0.85, 1.15)
        cams.append(
            CameraModel.looking_at_plane(
                width_px, height_px, d / focal_px,
                look_at_base_mm=np.asarray(board_centre_mm, float) + rng.uniform(-30, 30, 2),
                distance_mm=d,
                roll_deg=rng.uniform(-20, 20),
                tilt_x_deg=rng.uniform(-max_tilt_deg, max_tilt_deg),
                tilt_y_deg=rng.uniform(-max_tilt_deg, max_tilt_deg),
                dist_coeffs=dist_coeffs,
                principal_offset_px=principal_offset_px,
            )
        )
    return cams


def corner_reaching_views(
    width_px: int,
    height_px: int,
    focal_px: float,
    dist_coeffs,
    board_size_mm,
    board_centre_mm,
    n_views: int,
    *,
    fill: float = 0.55,
    max_tilt_deg: float = 40.0,
    seed: int = 0,
) -> list[CameraModel]:
    """Views that put a whole board (``fill`` of the image width) into the image's corners and
    edges in turn, at tilts up to ``max_tilt_deg``: the strongest lens field a whole-board
    detector can be shown. Some tilted views clip the board (the detector then skips them)."""
    rng = np.random.default_rng([int(seed), 0xC0F])
    size = np.asarray(board_size_mm, dtype=float)
    places = [(-1, -1), (1, -1), (-1, 1), (1, 1), (0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)]
    d0 = focal_px * size[0] / (fill * width_px)
    cams = []
    for k in range(int(n_views)):
        d = d0 * rng.uniform(0.9, 1.1)
        half_view = np.array([width_px, height_px]) / 2 * d / focal_px
        # the board's centre moves towards an image corner until its edge nearly meets the frame
        shift = np.array(places[k % len(places)]) * (half_view - size / 2 * 1.05) * rng.uniform(0.85, 1.0)
        cams.append(CameraModel.looking_at_plane(
            width_px, height_px, d / focal_px, look_at_base_mm=np.asarray(board_centre_mm, float) - shift * [1, -1],
            distance_mm=d, roll_deg=rng.uniform(-10, 10), tilt_x_deg=rng.uniform(-max_tilt_deg, max_tilt_deg),
            tilt_y_deg=rng.uniform(-max_tilt_deg, max_tilt_deg), dist_coeffs=dist_coeffs))
    return cams
