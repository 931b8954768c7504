"""Pinhole camera with OpenCV's lens distortion model, looking at the mechanism plane.

Coordinates: the mechanism plane is z = 0 of the base frame {1} (mm). Pixel centres
sit at integer (u, v), u to the right, v down; pixel (row i, column j) covers
[j − ½, j + ½] × [i − ½, i + ½]. A base point X maps to the camera frame by
X_cam = R_cam_base · X + t_cam_base_mm, then to pixels by K and the distortion
(k1, k2, p1, p2, k3), exactly as ``cv2.projectPoints`` does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


def _rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], dtype=float)


def _rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=float)


def _rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=float)


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics, distortion and pose of a camera over the plane z = 0 of {1}."""

    width_px: int
    height_px: int
    camera_matrix: np.ndarray  # (3, 3) K
    dist_coeffs: np.ndarray  # (5,) k1, k2, p1, p2, k3
    R_cam_base: np.ndarray  # (3, 3)
    t_cam_base_mm: np.ndarray  # (3,)
    _H: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        K = np.asarray(self.camera_matrix, dtype=float).reshape(3, 3)
        d = np.zeros(5)
        given = np.asarray(self.dist_coeffs, dtype=float).ravel()
        d[: min(5, given.size)] = given[:5]
        R = np.asarray(self.R_cam_base, dtype=float).reshape(3, 3)
        t = np.asarray(self.t_cam_base_mm, dtype=float).reshape(3)
        for name, value in (("camera_matrix", K), ("dist_coeffs", d), ("R_cam_base", R), ("t_cam_base_mm", t)):
            object.__setattr__(self, name, value)
        # Plane z = 0 to undistorted pixels: H = K [r1 r2 t] (Zhang's planar homography).
        H = K @ np.column_stack([R[:, 0], R[:, 1], t])
        object.__setattr__(self, "_H", H / H[2, 2])

    @classmethod
    def looking_at_plane(
        cls,
        width_px: int,
        height_px: int,
        mm_per_px: float,
        look_at_base_mm=(0.0, 0.0),
        distance_mm: float = 1000.0,
        roll_deg: float = 0.0,
        tilt_x_deg: float = 0.0,
        tilt_y_deg: float = 0.0,
        dist_coeffs=(0.0, 0.0, 0.0, 0.0, 0.0),
        principal_offset_px=(0.0, 0.0),
    ) -> "CameraModel":
        """A camera in front of the plane whose optical axis meets it at ``look_at_base_mm``.

        At zero roll and tilt the image u axis is base +x and image up is base +y,
        and ``mm_per_px`` holds on the plane at the optical axis. The tilts rotate the
        camera about its own x and y axes around the look-at point (keystone views).
        """
        f = distance_mm / mm_per_px
        cx = (width_px - 1) / 2.0 + principal_offset_px[0]
        cy = (height_px - 1) / 2.0 + principal_offset_px[1]
        K = np.array([[f, 0, cx], [0, f, cy], [0, 0, 1]], dtype=float)
        # Camera axes at rest: x_cam = +x_base, y_cam = −y_base, z_cam = −z_base (looking at the plane).
        R0 = np.diag([1.0, -1.0, -1.0])
        R = (
            _rot_x(math.radians(tilt_x_deg))
            @ _rot_y(math.radians(tilt_y_deg))
            @ _rot_z(math.radians(roll_deg))
            @ R0
        )
        look = np.array([look_at_base_mm[0], look_at_base_mm[1], 0.0])
        centre = look - distance_mm * R[2]  # optical centre, on the optical axis through `look`
        t = -R @ centre
        return cls(int(width_px), int(height_px), K, np.asarray(dist_coeffs, float), R, t)

    @classmethod
    def from_rig(cls, rig, **overrides) -> "CameraModel":
        """The rig's nominal camera (``[camera]`` section); keyword arguments override it."""
        cam = rig.camera
        args = dict(
            width_px=cam.resolution_px[0],
            height_px=cam.resolution_px[1],
            mm_per_px=cam.mm_per_px,
            look_at_base_mm=cam.look_at_base_mm,
            distance_mm=cam.distance_mm,
            roll_deg=cam.roll_deg,
        )
        args.update(overrides)
        return cls.looking_at_plane(**args)

    @property
    def image_size(self) -> tuple[int, int]:
        return (self.width_px, self.height_px)

    @property
    def plane_to_undistorted(self) -> np.ndarray:
        """3×3 homography from plane (x_mm, y_mm, 1) to undistorted pixels."""
        return self._H

    def to_dict(self) -> dict:
        return {
            "width_px": self.width_px,
            "height_px": self.height_px,
            "camera_matrix": self.camera_matrix.tolist(),
            "dist_coeffs": self.dist_coeffs.tolist(),
            "R_cam_base": self.R_cam_base.tolist(),
            "t_cam_base_mm": self.t_cam_base_mm.tolist(),
        }

    # --- projection ----------------------------------------------------------------

    def distort(self, undistorted_px) -> np.ndarray:
        """Undistorted pixel coordinates (..., 2) to distorted (observed) ones."""
        p = np.asarray(undistorted_px, dtype=float)
        K = self.camera_matrix
        x = (p[..., 0] - K[0, 2]) / K[0, 0]
        y = (p[..., 1] - K[1, 2]) / K[1, 1]
        k1, k2, p1, p2, k3 = self.dist_coeffs
        r2 = x * x + y * y
        radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([xd * K[0, 0] + K[0, 2], yd * K[1, 1] + K[1, 2]], axis=-1)

    def undistort(self, distorted_px) -> np.ndarray:
        """Inverse of :meth:`distort` (iterative, converged to 1e-10 px)."""
        p = np.asarray(distorted_px, dtype=float)
        if not np.any(self.dist_coeffs):
            return p.copy()
        return undistort_points(p, self.camera_matrix, self.dist_coeffs)

    def distortion_jacobian(self, undistorted_px, step_px: float = 1e-3) -> np.ndarray:
        """d(distorted)/d(undistorted) at points (..., 2) → (..., 2, 2), central differences."""
        p = np.asarray(undistorted_px, dtype=float)
        steps = np.array([[step_px, 0.0], [-step_px, 0.0], [0.0, step_px], [0.0, -step_px]])
        d = self.distort(p[None] + steps.reshape((4,) + (1,) * (p.ndim - 1) + (2,)))  # one pass for all four
        du = (d[0] - d[1]) / (2 * step_px)
        dv = (d[2] - d[3]) / (2 * step_px)
        return np.stack([du, dv], axis=-1)

    def to_camera(self, points_base_mm) -> np.ndarray:
        """Base-frame points (..., 3) mm to the camera frame (..., 3) mm."""
        return np.asarray(points_base_mm, dtype=float) @ self.R_cam_base.T + self.t_cam_base_mm

    def project_points(self, points_base_mm) -> np.ndarray:
        """Base-frame points (..., 3) mm to observed pixels (..., 2), as cv2.projectPoints."""
        c = self.to_camera(points_base_mm)
        K = self.camera_matrix
        und = np.stack([K[0, 0] * c[..., 0] / c[..., 2] + K[0, 2], K[1, 1] * c[..., 1] / c[..., 2] + K[1, 2]], axis=-1)
        return self.distort(und)

    def rays(self, px) -> np.ndarray:
        """Unit viewing rays (..., 3) in the camera frame through observed pixels (..., 2)."""
        und = self.undistort(px)
        K = self.camera_matrix
        d = np.stack([(und[..., 0] - K[0, 2]) / K[0, 0], (und[..., 1] - K[1, 2]) / K[1, 1], np.ones(und.shape[:-1])], axis=-1)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def project_plane(self, xy_mm) -> np.ndarray:
        """Plane points (..., 2) mm to observed pixels (..., 2)."""
        return self.distort(apply_homography(self._H, xy_mm))

    def unproject_to_plane(self, px) -> np.ndarray:
        """Observed pixels (..., 2) to plane points (..., 2) mm."""
        return apply_homography(np.linalg.inv(self._H), self.undistort(px))


def apply_homography(H, points) -> np.ndarray:
    """Map points (..., 2) through a 3×3 homography."""
    p = np.asarray(points, dtype=float)
    q = p @ H[:, :2].T + H[:, 2]
    return q[..., :2] / q[..., 2:3]


def undistort_points(distorted_px, camera_matrix, dist_coeffs) -> np.ndarray:
    """Observed pixels (..., 2) to undistorted pixels (same K), iterated to convergence.

    OpenCV's ``undistortPoints`` stops after a fixed few iterations (its iterative
    variant is not exposed in every build), which leaves 1e-3 px errors at the image
    corners; this fixed-point iteration of the same model runs until it converges.
    """
    p = np.asarray(distorted_px, dtype=float)
    K = np.asarray(camera_matrix, dtype=float)
    k1, k2, p1, p2, k3 = (list(np.asarray(dist_coeffs, dtype=float).ravel()) + [0.0] * 5)[:5]
    xd = (p[..., 0] - K[0, 2]) / K[0, 0]
    yd = (p[..., 1] - K[1, 2]) / K[1, 1]
    x, y = xd.copy(), yd.copy()
    for _ in range(200):
        r2 = x * x + y * y
        radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
        dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        xn = (xd - dx) / radial
        yn = (yd - dy) / radial
        step = np.max(np.abs(xn - x), initial=0.0) + np.max(np.abs(yn - y), initial=0.0)
        x, y = xn, yn
        if step < 1e-15:
            break
    return np.stack([x * K[0, 0] + K[0, 2], y * K[1, 1] + K[1, 2]], axis=-1)
