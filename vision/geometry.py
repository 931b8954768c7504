"""What the vision pipeline needs from the rig: the platform triangle, the base joints,
the marker size and the workspace, read from ``hil.core.rig`` (the one source of geometry)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vision.errors import VisionError
from vision.lazy import lazy_module

cv2 = lazy_module("cv2")  # OpenCV takes ~0.3 s to import: loaded at its first use


@dataclass(frozen=True)
class RigGeometry:
    platform_joints_mm: np.ndarray  # (3, 2) joints in the platform frame {2}
    base_joints_mm: np.ndarray  # (3, 2) joints in the base frame {1}
    marker_diameter_mm: float
    workspace: dict  # x_mm, y_mm, gamma_deg ranges (may be empty)

    @classmethod
    def from_rig(cls, rig) -> "RigGeometry":
        if isinstance(rig, RigGeometry):
            return rig
        mech = getattr(rig, "mechanism", None)
        platform = getattr(mech, "platform_joints_mm", None)
        base = getattr(mech, "base_joints_mm", None)
        if platform is None or base is None:
            raise VisionError(
                f"rig {getattr(rig, 'rig_id', '?')!r}: mechanism kind {getattr(mech, 'kind', '?')!r} "
                "has no planar platform/base joints; the red-marker pipeline needs three platform joints"
            )
        camera = getattr(rig, "camera", None)
        diameter = float(getattr(camera, "marker_diameter_mm", 6.0))
        return cls(
            np.asarray(platform, dtype=float).reshape(3, 2),
            np.asarray(base, dtype=float).reshape(3, 2),
            diameter,
            dict(getattr(rig, "workspace", {}) or {}),
        )

    def joints_mm(self, pose) -> np.ndarray:
        """Platform joints in {1} for poses (..., 3) = (x_mm, y_mm, gamma_deg) → (..., 3, 2)."""
        pose = np.asarray(pose, dtype=float)
        g = np.radians(pose[..., 2])
        c, s = np.cos(g)[..., None], np.sin(g)[..., None]
        b = self.platform_joints_mm
        x = pose[..., 0, None] + c * b[:, 0] - s * b[:, 1]
        y = pose[..., 1, None] + s * b[:, 0] + c * b[:, 1]
        return np.stack([x, y], axis=-1)

    def plate_outline_mm(self, pose, margin_mm: float) -> np.ndarray:
        """Outline of the platform plate: the joints' triangle grown by ``margin_mm``."""
        joints = self.joints_mm(pose)
        a = np.linspace(0, 2 * math.pi, 24, endpoint=False)
        ring = np.column_stack([np.cos(a), np.sin(a)]) * margin_mm
        pts = (joints[:, None, :] + ring[None]).reshape(-1, 2)
        hull = cv2.convexHull(pts.astype(np.float32)).reshape(-1, 2)
        return hull.astype(float)
