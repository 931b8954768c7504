import numpy as np
import pytest

from hil.core.rig import resolve_rig
from vision.camera import CameraModel


@pytest.fixture(scope="session")
def rig():
    return resolve_rig("planar_3rpr_paper")


@pytest.fixture(scope="session")
def workspace_camera(rig):
    """Factory: the rig's camera cropped to the part of the plane the markers sweep."""

    def make(width_px=640, height_px=400, mm_per_px=None, **kw):
        return CameraModel.looking_at_plane(
            width_px,
            height_px,
            rig.camera.mm_per_px if mm_per_px is None else mm_per_px,
            look_at_base_mm=(221.0, 182.0),
            distance_mm=rig.camera.distance_mm,
            **kw,
        )

    return make


@pytest.fixture(scope="session")
def pose_error():
    """Factory: estimate − truth with the angle wrapped to ±180°."""

    def error(estimate, truth):
        err = np.asarray(estimate, float) - np.asarray(truth, float)
        err[..., 2] = (err[..., 2] + 180.0) % 360.0 - 180.0
        return err

    return error
