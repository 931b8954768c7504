"""12-bit potentiometer readings from the Mega's 10-bit ADC (pots.c, AVR121 oversampling and
decimation, for rigs whose adc_bits is 11 or 12): the tripod gimbal's image reads 16 conversions
a reading and shifts the sum right by 2. With the converter's noise at each conversion (the
virtual board's analog inputs, ADC_NOISE_LSB) the readings resolve the 12-bit count; without
noise every conversion returns the same code and the readings only take every fourth value.
Rows 1-4 stream on the tripod's image; 10-bit rigs keep one conversion a reading."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from firmware_proto import messages as m
from firmware_proto.samples import is_sample
from hil.core.rig import length_to_pot, resolve_rig
from hil.devices.emulator.pot_model import PotNoise
from hil.devices.virtual_board import VirtualBoard

from .conftest import BOOT_US, BoardSession, FIRMWARE_DIR, build_rig_image

pytestmark = pytest.mark.firmware

RIG = "tripod_gimbal"
QUIET_POTS = PotNoise(noise_lsb=0.0, offset_mm=0.0, gain_error=0.0, backlash_mm=0.0)


@pytest.fixture(scope="module")
def firmware(built, tmp_path_factory):
    return build_rig_image(RIG, tmp_path_factory.mktemp("tripod_pots"))


def _readings(firmware, adc_noise_lsb: float, duration_us: float = 300_000.0):
    """Row 1 at rest (no targets): the readings and the pot model's 12-bit counts of the lengths."""
    rig = resolve_rig(RIG)
    with VirtualBoard(rig, firmware, seed=4, pot_noise=QUIET_POTS, adc_noise_lsb=adc_noise_lsb) as board:
        session = BoardSession(board)
        session.run_us(BOOT_US)
        frames = session.stream(mode=int(m.WorkMode.LENGTHS), period_us=10_000, duration_us=duration_us,
                                sensor_mask=int(m.SensorMask.POTS))
        truth = length_to_pot(rig, board.plant.state.lengths_mm)
    pots = np.array([f.msg.pot for f in frames if is_sample(f.msg)])[2:]  # after the first complete rounds
    assert len(pots) >= 15
    return pots, truth


def test_oversampled_readings_resolve_the_12_bit_count_with_adc_noise(firmware):
    pots, truth = _readings(firmware, adc_noise_lsb=0.5)
    # 16 conversions of 0.5 LSB noise: a reading's noise is ~0.5 of a 12-bit count, its mean the count
    assert np.abs(pots.mean(axis=0) - truth).max() < 0.75
    assert len(set((pots % 4).ravel().tolist())) == 4  # every 12-bit value occurs, not only 10-bit steps


def test_without_noise_oversampling_gives_10_bit_steps(firmware):
    pots, truth = _readings(firmware, adc_noise_lsb=0.0, duration_us=200_000.0)
    # every conversion of a reading returns the same code k: (16 k + 8 + 2) >> 2 = 4 k + 2
    assert np.all(pots % 4 == 2)
    assert np.all(np.ptp(pots, axis=0) == 0)
    assert np.abs(pots[0] - truth).max() <= 2  # the 10-bit code's resolution, 4 counts


def test_rows_1_to_4_stream_on_the_tripod_image(firmware):
    rig = resolve_rig(RIG)
    with VirtualBoard(rig, firmware, seed=1) as board:
        session = BoardSession(board)
        session.run_us(BOOT_US)
        lengths = board.plant.state.lengths_mm
        session.send(m.SetTargets(length_um=tuple(int(round(v * 1000)) for v in lengths)))
        for mode, mask in ((m.WorkMode.LENGTHS, 0x100), (m.WorkMode.IMUS, 0x001),
                           (m.WorkMode.LENGTHS_CONTROL, 0x100), (m.WorkMode.LENGTHS_IMUS_CONTROL, 0x101)):
            frames = session.stream(mode=int(mode), period_us=20_000, duration_us=100_000, sensor_mask=mask)
            samples = [f.msg for f in frames if is_sample(f.msg)]
            assert len(samples) >= 3 and not session.of(m.Nack, frames), mode
            assert all(len(s.pot) == len(rig.actuators) for s in samples)


def test_the_header_oversamples_only_above_10_bits():
    sys.path.insert(0, str(FIRMWARE_DIR))
    try:
        import gen_rig_config
    finally:
        sys.path.remove(str(FIRMWARE_DIR))
    assert "#define RIG_POT_OVERSAMPLE_BITS 2u" in gen_rig_config._oversampling(resolve_rig(RIG))
    assert gen_rig_config._oversampling(resolve_rig("planar_3rpr_paper")) == []
    assert gen_rig_config._oversampling(resolve_rig("stewart_6ups_bench")) == []
