"""Errors of the vision pipeline, naming the file or frame at fault.

vision is a package of its own (it imports nothing from hil), so its base is a plain exception;
the `hil` CLI counts it among the user errors it prints as one line (hil.errors.INPUT_ERRORS).
"""


class VisionError(Exception):
    """A vision input (video, calibration file, rig) that cannot be used."""


class CalibrationError(VisionError):
    """A calibration that cannot be computed or read."""
