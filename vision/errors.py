"""Errors of the vision pipeline; all are user-facing HilErrors naming the file or frame at fault."""

from hil.errors import HilError


class VisionError(HilError):
    """A vision input (video, calibration file, rig) that cannot be used."""


class CalibrationError(VisionError):
    """A calibration that cannot be computed or read."""
