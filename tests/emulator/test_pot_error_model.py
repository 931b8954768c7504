"""The potentiometers' physical error sources (issue 15): calibration offset and gain drawn per
actuator, and backlash that follows the direction of motion."""

from __future__ import annotations

import numpy as np
import pytest

from hil.core.rig import pot_to_length_mm, resolve_rig
from hil.devices.emulator.pot_model import PotModel, PotNoise


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("planar_3rpr_paper")


def test_reading_is_the_length_with_offset_gain_and_half_the_play_ahead(rig):
    pots = PotModel(rig, np.random.default_rng(3), PotNoise(noise_lsb=0.0, offset_mm=0.5, gain_error=0.01,
                                                            backlash_mm=0.4))
    up = np.linspace(180.0, 250.0, 200)
    down = np.linspace(250.0, 190.0, 150)[1:]
    lengths = np.repeat(np.concatenate([up, down])[:, None], 3, axis=1)
    read = pot_to_length_mm(rig, pots.read(lengths))
    # written out: L + o + g·(L − L_min) ± b/2, the sign the direction the rod moves
    side = np.concatenate([np.ones(up.size), -np.ones(down.size)])[:, None]
    expected = lengths + pots.offset_mm + pots.gain_error * (lengths - 168.0) + 0.2 * side
    np.testing.assert_allclose(read, expected, atol=0.5 * rig.actuators[0].resolution_mm + 1e-9)
    # reversing the rod jumps the reading by the whole play
    jump = (read[up.size] - read[up.size - 1]) - (lengths[up.size] - lengths[up.size - 1]) * (1 + pots.gain_error)
    np.testing.assert_allclose(jump, -0.4, atol=rig.actuators[0].resolution_mm + 1e-9)


def test_play_keeps_its_side_while_the_rod_stands_and_across_reads(rig):
    pots = PotModel(rig, np.random.default_rng(0), PotNoise(noise_lsb=0.0, offset_mm=0.0, gain_error=0.0,
                                                            backlash_mm=1.0))
    pots.read(np.array([[220.0, 220.0, 220.0], [219.0, 221.0, 220.0]]))  # legs 1 down, 2 up, 3 still
    still = pots.reading_mm(np.array([219.0, 221.0, 220.0]))
    np.testing.assert_allclose(still - np.array([219.0, 221.0, 220.0]), [-0.5, 0.5, 0.5])


def test_offsets_and_gains_are_drawn_per_actuator_with_their_spread(rig):
    offsets, gains = [], []
    for seed in range(400):
        pots = PotModel(rig, np.random.default_rng(seed), PotNoise())
        offsets.append(pots.offset_mm)
        gains.append(pots.gain_error)
    assert np.std(offsets) == pytest.approx(PotNoise().offset_mm, rel=0.1)
    assert np.std(gains) == pytest.approx(PotNoise().gain_error, rel=0.1)
    assert abs(np.corrcoef(np.ravel(offsets), np.ravel(gains))[0, 1]) < 0.1

