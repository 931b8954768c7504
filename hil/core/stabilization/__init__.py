"""Stabilisation of a camera platform on a vibrating base (issue 13 item 4): the harmonic
estimator and its prediction (`harmonics`), the base and platform attitude and the levelling
pose (`attitude`), the device's length loop and the setpoint limits (`length_loop`), and the
controller that joins them (`controller`). Pure: no clocks, no I/O."""

from hil.core.stabilization.controller import HarmonicStabilizer, StabilizerConfig
from hil.core.stabilization.length_loop import LengthLoop, limit_setpoint

__all__ = ["HarmonicStabilizer", "StabilizerConfig", "LengthLoop", "limit_setpoint"]
