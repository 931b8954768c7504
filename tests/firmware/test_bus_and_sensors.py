"""The virtual board's MPU-9250s, AD0 select lines, TCA9548A mux and ADC inputs, seen through
the unmodified firmware: what the registers hold is what SAMPLE carries."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_proto import messages as m
from hil.devices.virtual_board import TCA9548A_FIRMWARE

pytestmark = pytest.mark.firmware

WHO_AM_I, PWR_MGMT_1, GYRO_CONFIG, ACCEL_CONFIG, CONFIG = 0x75, 0x6B, 0x1B, 0x1C, 0x1A


def _fixed_imus(session, values):
    """Replace the sensor model by fixed register values (int16[4][6]) for every read."""
    board = session.board

    def write(imu, now_us):
        for a in range(6):
            board._imu_buffer[a] = int(values[imu][a])
        board._lib.vboard_set_imu(board._board, imu, board._imu_buffer, -1234)

    board._write_imu = write


DISTINCT = [[(i + 1) * 1000 + a * 100 - (3000 if a % 2 else 0) for a in range(6)] for i in range(4)]
DISTINCT[2][1] = -32768  # extremes survive the big-endian split
DISTINCT[3][5] = 32767


@pytest.mark.parametrize("firmware", [None, TCA9548A_FIRMWARE], ids=["ad0", "tca9548a"])
def test_each_imu_is_woken_configured_and_read_at_its_own_select(make_board, rig, firmware):
    session = make_board(firmware)
    board = session.board
    info = session.query(m.GetInfo(), m.Info)
    assert info.sensor_mask == 0x10F  # IMUs 1-4 and the pots (SensorMask.POTS is bit 8)
    for i, imu in enumerate(rig.imus):
        assert board.imu_register(i, WHO_AM_I) == 0x71
        assert board.imu_register(i, PWR_MGMT_1) == 0x01
        assert board.imu_register(i, ACCEL_CONFIG) == {2: 0, 4: 8, 8: 16, 16: 24}[int(imu.accel_range_g)]
        assert board.imu_register(i, GYRO_CONFIG) == {250: 0, 500: 8, 1000: 16, 2000: 24}[int(imu.gyro_range_dps)]
    _fixed_imus(session, DISTINCT)
    frames = session.stream(mode=2, period_us=2000, duration_us=20_000, sensor_mask=0x0F)
    samples = session.of(m.Sample, frames)
    assert len(samples) >= 5
    for s in samples:
        assert s.state & 0x0F == 0x0F
        assert np.array_equal(np.array(s.imu).reshape(4, 6), np.array(DISTINCT))
    timing = board.i2c_timing()
    assert timing.collisions == 0  # never two MPU-9250s at 0x68 at once
    assert timing.address_nacks == 0
    assert all(n >= len(samples) for n in timing.imu_reads)


def test_ad0_lines_select_exactly_one_imu(make_board):
    session = make_board()
    porta = session.board.read_data(0x22)
    ddra = session.board.read_data(0x21)
    assert ddra & 0x0F == 0x0F  # the four AD0 lines are outputs
    # between reads at most one line is low (the IMU last read answers 0x68)
    assert bin(~porta & 0x0F).count("1") <= 1


def test_a_missing_imu_is_reported_and_counted_not_fatal(make_board):
    session = make_board(boot=False)
    session.board.set_imu_present(2, False)
    session.run_us(40_000)
    info = session.query(m.GetInfo(), m.Info)
    assert info.sensor_mask == 0x10F & ~(1 << 2)
    frames = session.stream(mode=4, period_us=5000, duration_us=30_000)
    samples = session.of(m.Sample, frames)
    assert samples and all(s.state & 0x0F == 0x0B for s in samples)
    assert all(s.imu[12:18] == (0,) * 6 for s in samples)
    status = session.query(m.GetStatus(), m.Status)
    assert status.i2c_errors >= len(samples)


@pytest.mark.parametrize("mode", [1, 4], ids=["continuous-adc", "per-sample-adc"])
def test_pot_counts_reach_sample_unchanged(make_board, mode):
    session = make_board()
    board = session.board
    counts = [0, 517, 1023]

    def write_pots():
        for k, raw in enumerate(counts):
            board._lib.vboard_set_pot_raw(board._board, k, raw)

    board._write_pots = write_pots
    write_pots()
    frames = session.stream(mode=mode, period_us=2000, duration_us=20_000)
    samples = session.of(m.SamplePots if mode == 1 else m.Sample, frames)
    assert len(samples) >= 5
    assert all(list(s.pot) == counts for s in samples[1:])


def test_adc_is_configured_for_avcc_and_125khz(make_board):
    session = make_board()
    admux, adcsra = session.board.read_data(0x7C), session.board.read_data(0x7A)
    assert admux & 0xC0 == 0x40  # REFS = AVCC
    assert adcsra & 0x87 == 0x87  # ADEN, prescaler 128


def test_bus_traffic_and_its_400_khz_time_are_accounted_per_burst(make_board):
    """Each IMU read is START, SLA+W, register, repeated START, SLA+R, 14 data bytes, STOP; the
    400 kHz time the benchmark's correction uses is 9 bits per byte and 1 per condition."""
    session = make_board()
    before = session.board.i2c_timing()
    frames = session.stream(mode=2, period_us=2000, duration_us=40_000, sensor_mask=0x0F)
    after = session.board.i2c_timing()
    bursts = sum(after.imu_reads) - sum(before.imu_reads)
    assert bursts == 4 * len(session.of(m.Sample, frames)) > 0
    assert after.starts - before.starts == 2 * bursts
    assert after.stops - before.stops == bursts
    assert after.bytes - before.bytes == 17 * bursts
    real_us = after.real_bus_us - before.real_bus_us
    assert real_us == pytest.approx(bursts * (17 * 9 + 3) * 2.5)
    # simavr 1.6 clocks one bit per µs and makes SLA+W and the conditions instantaneous:
    # register byte, SLA+R and 14 data bytes at 9 µs each, well under the real bus time
    simulated_us = after.simulated_wait_us - before.simulated_wait_us
    assert simulated_us == pytest.approx(bursts * 16 * 9, rel=0.02)
