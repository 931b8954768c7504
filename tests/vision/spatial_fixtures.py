"""Small synthetic scenes of the 6-UPS bench for the 3-D optical tests: a 640×480 camera at
the rig's place (f = 1500 px, 1 m above the platform), so frames render fast."""

from __future__ import annotations

import functools

import numpy as np

from hil.core.rig import resolve_rig
from vision.camera import CameraModel

W, H = 640, 480
MM_PER_PX = 0.8  # on the base plate: f = 1200 mm / 0.8 = 1500 px


@functools.cache
def rig():
    return resolve_rig("stewart_6ups_bench")


def camera(dist_coeffs=(0.0, 0.0, 0.0, 0.0, 0.0), **kw) -> CameraModel:
    return CameraModel.from_rig(rig(), width_px=W, height_px=H, mm_per_px=MM_PER_PX, dist_coeffs=dist_coeffs, **kw)


def random_poses(n: int, seed: int) -> np.ndarray:
    """n poses (mm, rad) drawn in the rig's workspace box."""
    r = rig()
    names = ("x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg")
    lo = np.array([r.workspace[k][0] for k in names])
    hi = np.array([r.workspace[k][1] for k in names])
    p = np.random.default_rng(seed).uniform(lo, hi, (n, 6))
    p[:, 3:] = np.radians(p[:, 3:])
    return p
