"""Exact area coverage of pixels by an ellipse (the image of a round marker).

A drawing primitive's anti-aliasing (``cv2.circle(..., LINE_AA)``) approximates the
edge with a few grey levels and biases sub-pixel centroids by hundredths of a pixel,
which is the size of the effect the detector tests must resolve. Here each pixel's
value is the exact fraction of its square inside the ellipse: the ellipse is mapped
affinely onto the unit disc, each pixel square becomes a parallelogram, and the area of
disc ∩ convex polygon is the signed sum, over the polygon's edges, of the area of
disc ∩ triangle(centre, edge) (a closed form of sectors and triangles).
"""

from __future__ import annotations

import numpy as np


def _disc_triangle_area(ax, ay, bx, by):
    """Signed area of unit disc ∩ triangle (origin, a, b), elementwise."""
    dx, dy = bx - ax, by - ay
    A = dx * dx + dy * dy
    B = ax * dx + ay * dy
    C = ax * ax + ay * ay - 1.0
    disc = B * B - A * C
    safe_A = np.where(A > 0, A, 1.0)
    root = np.sqrt(np.maximum(disc, 0.0))
    hit = (disc > 0) & (A > 0)
    # Segment parameters where it enters and leaves the disc, clipped to the segment.
    t1 = np.where(hit, np.clip((-B - root) / safe_A, 0.0, 1.0), 0.0)
    t2 = np.where(hit, np.clip((-B + root) / safe_A, 0.0, 1.0), 0.0)
    p1x, p1y = ax + t1 * dx, ay + t1 * dy
    p2x, p2y = ax + t2 * dx, ay + t2 * dy

    def sector(ux, uy, vx, vy):
        return 0.5 * np.arctan2(ux * vy - uy * vx, ux * vx + uy * vy)

    inside = 0.5 * (p1x * p2y - p1y * p2x)
    return sector(ax, ay, p1x, p1y) + inside + sector(p2x, p2y, bx, by)


def ellipse_bounds(centre_px, Q, margin_px: float = 1.0):
    """Pixel block (row0, col0, rows, cols) holding the ellipse plus a margin."""
    c = np.asarray(centre_px, dtype=float)
    Qinv = np.linalg.inv(np.asarray(Q, dtype=float))
    half = np.sqrt(np.maximum(np.diag(Qinv), 0.0))  # half extents along u and v
    col0 = int(np.floor(c[0] - half[0] - margin_px))
    col1 = int(np.ceil(c[0] + half[0] + margin_px))
    row0 = int(np.floor(c[1] - half[1] - margin_px))
    row1 = int(np.ceil(c[1] + half[1] + margin_px))
    return row0, col0, row1 - row0 + 1, col1 - col0 + 1


def coverage_block(centres_px, Qs, row0: int, col0: int, shape) -> np.ndarray:
    """Coverage of a pixel block by each of n ellipses: (n, rows, cols).

    ``centres_px`` (n, 2) and ``Qs`` (n, 2, 2) describe (x − c)ᵀ Q (x − c) ≤ 1.
    """
    c = np.asarray(centres_px, dtype=float).reshape(-1, 2)
    Q = np.asarray(Qs, dtype=float).reshape(-1, 2, 2)
    rows, cols = shape
    # Q = L Lᵀ, y = Lᵀ (x − c) maps each ellipse onto the unit disc; areas scale by det(Lᵀ).
    M = np.swapaxes(np.linalg.cholesky(Q), 1, 2)
    det = np.abs(np.linalg.det(M))
    u = (np.arange(col0, col0 + cols, dtype=float)[None, :] - c[:, 0, None])[:, None, :]
    v = (np.arange(row0, row0 + rows, dtype=float)[None, :] - c[:, 1, None])[:, :, None]
    m00, m01 = M[:, 0, 0, None, None], M[:, 0, 1, None, None]
    m10, m11 = M[:, 1, 0, None, None], M[:, 1, 1, None, None]
    corners = ((-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5))  # counter-clockwise in (u, v)
    ys = []
    for du, dv in corners:
        x = u + du
        y = v + dv
        ys.append((m00 * x + m01 * y, m10 * x + m11 * y))
    area = np.zeros((c.shape[0], rows, cols))
    for k in range(4):
        ax, ay = ys[k]
        bx, by = ys[(k + 1) % 4]
        area += _disc_triangle_area(ax, ay, bx, by)
    # The mapped polygon's orientation may flip, so take the magnitude.
    return np.clip(np.abs(area) / det[:, None, None], 0.0, 1.0)


def ellipse_coverage(centre_px, Q, margin_px: float = 1.0):
    """Fraction of each pixel inside the ellipse (x − c)ᵀ Q (x − c) ≤ 1.

    Returns ``(row0, col0, coverage)`` where ``coverage[i, j]`` belongs to pixel
    (row0 + i, col0 + j); the block covers the ellipse's bounding box plus margin.
    """
    row0, col0, rows, cols = ellipse_bounds(centre_px, Q, margin_px)
    return row0, col0, coverage_block(centre_px, Q, row0, col0, (rows, cols))[0]


def disc_image_ellipse(H, centre_mm, radius_mm):
    """Image (through homography H, plane → pixels) of a disc: centre and matrix Q.

    The image of a circle under a homography is a conic, C_img = H⁻ᵀ C_plane H⁻¹;
    its centre is the ellipse's area centroid (not the image of the disc centre,
    which differs under perspective). ``centre_mm`` (2,) or (n, 2) gives (2,), (2, 2)
    or (n, 2), (n, 2, 2).
    """
    c = np.asarray(centre_mm, dtype=float)
    single = c.ndim == 1
    c = c.reshape(-1, 2)
    r = float(radius_mm)
    n = len(c)
    Cp = np.zeros((n, 3, 3))
    Cp[:, 0, 0] = Cp[:, 1, 1] = 1.0
    Cp[:, 0, 2] = Cp[:, 2, 0] = -c[:, 0]
    Cp[:, 1, 2] = Cp[:, 2, 1] = -c[:, 1]
    Cp[:, 2, 2] = c[:, 0] ** 2 + c[:, 1] ** 2 - r * r
    Hi = np.linalg.inv(H)
    C = Hi.T @ Cp @ Hi
    A = C[:, :2, :2]
    b = C[:, :2, 2]
    if np.any(np.linalg.det(A) <= 0):
        raise ValueError("disc does not image to an ellipse (camera plane cuts it)")
    sign = np.where(A[:, 0, 0] < 0, -1.0, 1.0)
    C = C * sign[:, None, None]
    A, b = C[:, :2, :2], C[:, :2, 2]
    centre = -np.linalg.solve(A, b[..., None])[..., 0]
    k = np.einsum("ni,nij,nj->n", centre, A, centre) - C[:, 2, 2]
    Q = A / k[:, None, None]
    return (centre[0], Q[0]) if single else (centre, Q)
