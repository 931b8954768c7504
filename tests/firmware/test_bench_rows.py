"""`hil bench firmware` for rigs other than the paper's (hil/perf/firmware.py, firmware_rows.py):
the rows describe the rig, the I2C limit beside each row is the rig's bus traffic on a real
400 kHz bus, and rows the rig's firmware does not implement are refused by the firmware itself."""

from __future__ import annotations

import pytest

from hil.core.rig import resolve_rig
from hil.devices.virtual_board import firmware_for_rig
from hil.perf.firmware import measure_mode, sensor_mask
from hil.perf.firmware_rows import rows_for_rig

pytestmark = pytest.mark.firmware

# One MPU-9250 burst read (imu.c): START, SLA+W, the register address, repeated START, SLA+R, 14
# data bytes, STOP: 17 bytes of 9 bits and 3 conditions of one bit, at 2.5 us per bit (400 kHz).
BURST_BUS_US = (17 * 9 + 3) * 2.5


def _row(rig, label):
    return next(r for r in rows_for_rig(rig) if r.label == label)


@pytest.mark.parametrize("name", ["stewart_6ups_bench", "rps3_bench", "rrs3_bench"])
def test_row4_reads_every_imu_and_its_i2c_limit_is_the_bus_time_of_their_bursts(built, name):
    rig = resolve_rig(name)
    row = _row(rig, "4")
    assert sensor_mask(rig, row) == (1 << len(rig.imus)) - 1 | 0x100
    assert f"{len(rig.imus)} IMUs" in _row(rig, "2").work and f"{len(rig.actuators)} pots" in _row(rig, "1").work
    rate = measure_mode(rig, firmware_for_rig(rig), row, samples=200, seed=1)
    assert rate.sample_message == "SAMPLE" and rate.paper_rate_hz is None
    # (the snapshots bracket whole samples only approximately: within 1 % over 200 samples)
    assert rate.i2c_bus_us_per_sample == pytest.approx(len(rig.imus) * BURST_BUS_US, rel=1e-2)
    assert rate.i2c_limit_hz == pytest.approx(1e6 / rate.i2c_bus_us_per_sample)
    # the loop does more than the bus: slower than the bus alone, and the correction only slows it
    assert rate.bus_corrected_rate_hz < rate.i2c_limit_hz and rate.bus_corrected_rate_hz < rate.rate_hz


def test_a_row_without_imus_has_no_bus_limit(built):
    rig = resolve_rig("stewart_6ups_bench")
    rate = measure_mode(rig, firmware_for_rig(rig), _row(rig, "1"), samples=20, seed=1)
    assert rate.sample_message == "SAMPLE_POTS" and rate.i2c_limit_hz is None and rate.i2c_bus_us_per_sample == 0.0


def test_the_on_board_rows_run_for_the_3rps(built):
    # estimators_rs3.c (onboard.h); a rig without on-board estimators refuses them
    # (tests/firmware/test_onboard_vs_host_rs3.py)
    rig = resolve_rig("rps3_bench")
    rate = measure_mode(rig, firmware_for_rig(rig), _row(rig, "6a"), samples=5, seed=1)
    assert rate.sample_message == "SAMPLE" and rate.onboard_compute_us > 0


def test_the_paper_rig_keeps_the_papers_rows_and_figures():
    rows = rows_for_rig(resolve_rig("planar_3rpr_paper"))
    assert [r.label for r in rows] == ["1", "2", "3", "4", "5a", "5b", "5c", "6a", "6b", "6c", "7"]
    assert rows[0].paper_rate_hz == 399.71 and rows[-1].paper_rate_hz == 3.82
