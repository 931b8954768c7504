"""Potentiometer model: the raw ADC counts of the leg potentiometers for the true lengths.

Pure and stepped by the caller (randomness only from the given generator):

    pots = PotModel(rig, rng, PotNoise())
    raw = pots.read(plant.state.lengths_mm)     # uint16[n_actuators], 0 .. 2^adc_bits - 1

Counts follow the rig's `length_to_pot` (min length → 0, full stroke → 2^bits − 1) after adding
white noise of `noise_lsb` counts and a per-actuator calibration offset drawn once; the rig's
rounding and clipping give the quantisation (10 bits: 0.0977 mm for the paper's actuators).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hil.core.rig import length_to_pot


@dataclass
class PotNoise:
    noise_lsb: float = 0.4  # ADC noise, counts rms
    offset_mm: float = 2.0  # calibration offset, standard deviation per actuator


class PotModel:
    def __init__(self, rig, rng: np.random.Generator, noise: PotNoise | None = None):
        self.rig = rig
        self.noise = noise if noise is not None else PotNoise()
        self._rng = rng
        self._resolution_mm = np.array([a.resolution_mm for a in rig.actuators])
        self.offset_mm = rng.normal(0.0, self.noise.offset_mm, len(rig.actuators))

    def read(self, lengths_mm) -> np.ndarray:
        lengths = np.asarray(lengths_mm, dtype=float)
        noisy = lengths + self.offset_mm + self._rng.normal(0.0, self.noise.noise_lsb, lengths.shape) * self._resolution_mm
        return length_to_pot(self.rig, noisy).astype(np.uint16)
