"""Potentiometer model: the raw ADC counts of the leg potentiometers for the true lengths.

Pure and stepped by the caller (randomness only from the given generator):

    pots = PotModel(rig, rng, PotNoise())
    raw = pots.read(plant.state.lengths_mm)     # uint16[n_actuators], 0 .. 2^adc_bits - 1

The length a potentiometer reports differs from the actuator's true length (the rod, joint
to joint) by, per actuator:

- an offset, drawn once: what is left after the user's calibration of the zero (`offset_mm`);
- a gain error, drawn once: the potentiometer's slope against the stroke after that
  calibration (`gain_error`, relative), so the error grows along the stroke;
- backlash: the potentiometer sits on the motor side of the gear train and the rod follows it
  with play, so the reading is ahead of the rod by half the play in the direction the rod
  last moved (`backlash_mm`, the whole play) and jumps by the play when the rod reverses.
  This error is time-varying: it follows the direction of motion of each leg;
- white ADC noise of `noise_lsb` counts, then the rig's `length_to_pot` rounding and clipping
  (10 bits: 0.0977 mm for the paper's actuators).

Defaults (emulator options `--pot-offset-mm`, `--pot-gain-error`, `--backlash-mm`):
0.2 mm offset (a zero calibration against a gauge, to about two ADC counts), 0.3 % gain error
(0.3 mm over the 100 mm stroke), 0.25 mm play (the order of the Actuonix L16's gear play), 0.4
counts of noise. The reading's calibration error is `measured_mm(lengths) − lengths` without
noise; `hil calibrate` estimates the offsets and gains back from a session.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hil.core.rig import length_to_pot

# A rod that moved less than this between two reads has not moved: the play keeps its side.
_MOVED_MM = 1e-6


@dataclass
class PotNoise:
    noise_lsb: float = 0.4  # ADC noise, counts rms
    offset_mm: float = 0.2  # zero error left by the user's calibration, standard deviation per actuator
    gain_error: float = 0.003  # slope error (relative) left by the calibration, standard deviation
    backlash_mm: float = 0.25  # play between the potentiometer (motor side) and the rod


class PotModel:
    """`rng` draws the ADC noise of every read; `bench_rng` (default `rng`) the offsets and
    gains, which belong to the bench: the emulator seeds it with the true geometry's seed, so
    sessions of one bench share their potentiometers as they share their joints."""

    def __init__(self, rig, rng: np.random.Generator, noise: PotNoise | None = None,
                 bench_rng: np.random.Generator | None = None):
        self.rig = rig
        self.noise = noise if noise is not None else PotNoise()
        self._rng = rng
        bench = rng if bench_rng is None else bench_rng
        n = len(rig.actuators)
        self._resolution_mm = np.array([a.resolution_mm for a in rig.actuators])
        self._min_mm = np.array([a.min_length_mm for a in rig.actuators])
        self.offset_mm = bench.normal(0.0, self.noise.offset_mm, n)
        # drawn after the offset, so a session without gain error keeps its offset draw
        self.gain_error = bench.normal(0.0, self.noise.gain_error, n) if self.noise.gain_error > 0 else np.zeros(n)
        self._last_mm: np.ndarray | None = None
        self._direction = np.ones(n)  # +1: the rod last extended (the play starts taken up outwards)

    def _directions(self, lengths: np.ndarray) -> np.ndarray:
        """The side of the play at each read ((N, n) or (n,)): the sign of the last motion."""
        rows = np.atleast_2d(lengths)
        prev = rows[0] if self._last_mm is None else self._last_mm
        steps = np.diff(np.vstack([prev[None], rows]), axis=0)
        signs = np.where(np.abs(steps) > _MOVED_MM, np.sign(steps), 0.0)
        out = np.empty_like(rows)
        direction = self._direction
        for i, s in enumerate(signs):
            direction = np.where(s != 0.0, s, direction)
            out[i] = direction
        self._direction = direction.copy()
        self._last_mm = rows[-1].copy()
        return out if lengths.ndim == 2 else out[0]

    def measured_mm(self, lengths_mm, directions=None) -> np.ndarray:
        """The length the potentiometer reports before noise and quantisation, for true lengths
        `lengths_mm` and the side of the play `directions` (±1; default +1, the play taken up
        outwards)."""
        lengths = np.asarray(lengths_mm, dtype=float)
        side = 1.0 if directions is None else directions
        return (lengths + self.offset_mm + self.gain_error * (lengths - self._min_mm)
                + 0.5 * self.noise.backlash_mm * side)

    def reading_mm(self, lengths_mm) -> np.ndarray:
        """`measured_mm` with the play on the side the rod last moved to (what the controller
        sees now, before noise)."""
        return self.measured_mm(lengths_mm, self._direction if self.noise.backlash_mm > 0 else None)

    def read(self, lengths_mm) -> np.ndarray:
        lengths = np.asarray(lengths_mm, dtype=float)
        directions = self._directions(lengths) if self.noise.backlash_mm > 0 else None
        noisy = (self.measured_mm(lengths, directions)
                 + self._rng.normal(0.0, self.noise.noise_lsb, lengths.shape) * self._resolution_mm)
        return length_to_pot(self.rig, noisy).astype(np.uint16)
