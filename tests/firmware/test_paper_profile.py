"""The paper profile (make PROFILE=paper): built from the same sources, it streams Table 2's
displayed data as text lines at 115200 baud, reads its IMUs on a 100 kHz bus, and runs row 7's
Newton-Raphson for exactly three iterations. Checked against independent counts (the UART's
10-bit frames at the Arduino core's 117647 baud, the MPU-9250 burst reads' bits at 10 µs), the
host's kinematics and the lines' own dt fields; kept short (a few dozen samples a row)."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from firmware_proto import StreamDecoder, encode_frame, messages as m
from hil.core.rig import length_to_pot, pot_to_length_mm
from hil.devices.virtual_board import VirtualBoard
from hil.perf.firmware_paper import DISPLAYED, PAPER_FIRMWARE, measure_row
from hil.perf.firmware_rows import rows_for_rig

PRINT_RESOLUTION = 0.005 + 1e-4  # two decimals, as Serial.print(float), plus float32 rounding
ARDUINO_115200_BAUD = 16e6 / (8 * (16 + 1))  # U2X, UBRR 16: what Serial.begin(115200) sets
# one MPU-9250 burst read: START, SLA+W, register, repeated START, SLA+R, 14 data bytes, STOP
BURST_BITS = 9 * (1 + 1 + 1 + 14) + 3


@pytest.fixture(scope="module")
def paper_rows(built, rig):
    assert PAPER_FIRMWARE.exists(), "plain `make` builds the paper profile into build/paper/"
    return {row.label: row for row in rows_for_rig(rig)}


class FixedPots:
    """The potentiometers held at given counts (the sensor model's noise and drift out of the way)."""

    def __init__(self, raw):
        self.raw = np.asarray(raw)

    def read(self, lengths_mm):
        return self.raw


def _lines(board, row, n_lines, sensor_mask):
    decoder = StreamDecoder()
    decoder.feed(b"".join(board.advance(40_000.0)))
    board.receive(encode_frame(m.Configure(period_us=100, sensor_mask=sensor_mask, work_mode=row.mode, watchdog_ms=0), 1))
    board.receive(encode_frame(m.Start(), 2))
    data = b""
    while data.count(b"\r\n") < n_lines:
        data += board.advance_raw(board.now_us + 20_000.0)
    return [line.split(b"\t") for line in data.split(b"\r\n")[:n_lines]]


def test_uart_bound_row_1_sends_its_text_at_the_arduino_cores_115200_baud(paper_rows, rig):
    rate = measure_row(rig, PAPER_FIRMWARE, paper_rows["1"], samples=100, seed=1)
    assert rate.displayed == DISPLAYED["1"] == 4
    # row 1's work is far below a line's UART time, so the ring stays full: bytes leave at the
    # baud rate, 10 bits each (8N1), exactly as the binary frames do
    assert rate.rate_hz * rate.bytes_per_line == pytest.approx(ARDUINO_115200_BAUD / 10, rel=3e-3)
    # the line arrival and the firmware's own dt fields measure the same loop
    assert rate.printed_dt_rate_hz == pytest.approx(rate.rate_hz, rel=5e-3)


def test_imu_rows_read_their_bursts_on_a_100_khz_bus(paper_rows, rig):
    rate = measure_row(rig, PAPER_FIRMWARE, paper_rows["2"], samples=20, seed=1)
    assert rate.displayed == 16
    bus_us = len(rig.imus) * BURST_BITS * 10.0  # 10 µs a bit at 100 kHz
    # (the snapshots fall between rounds: within a part of one round in 20)
    assert rate.i2c_bus_us_per_sample == pytest.approx(bus_us, rel=0.02)
    # the bus is timed as the firmware clocks it (TWBR 72), not at simavr's 1 µs a bit
    assert 1e6 / rate.rate_hz > bus_us


def test_row_1_prints_the_float_lengths_of_its_counts_and_row_7_exactly_three_nr_iterations(paper_rows, rig):
    mech = rig.mechanism
    # far enough from the firmware's cold guess that 2, 3 and 4 iterations print different poses
    pose = np.array([190.0, 160.0, np.radians(10.0)])
    raw = np.rint(length_to_pot(rig, mech.inverse(pose).actuators)).astype(int)
    lengths = pot_to_length_mm(rig, raw)

    board = VirtualBoard(rig, PAPER_FIRMWARE, real_bus_timing=True)
    try:
        board.pots = FixedPots(raw)
        lines = _lines(board, paper_rows["1"], 5, int(m.SensorMask.POTS))
    finally:
        board.close()
    printed = np.array([[float(v) for v in f[:3]] for f in lines])
    assert np.abs(printed - lengths).max() < PRINT_RESOLUTION

    board = VirtualBoard(rig, PAPER_FIRMWARE, real_bus_timing=True)
    try:
        board.pots = FixedPots(raw)
        lines = _lines(board, paper_rows["7"], 4, int(m.SensorMask.POTS))
    finally:
        board.close()
    assert {len(f) for f in lines} == {DISPLAYED["7"]}
    printed = np.array([[float(v) for v in f[:3]] for f in lines])

    guess = np.array([230.0, 150.0, np.radians(45.0)])  # the rig's estimator default (rig_config.h)
    def nr(iterations):
        p = mech.forward_nr(lengths, guess, iterations=iterations, tol_mm=1e-12).pose
        return np.array([p[0], p[1], np.degrees(p[2])])

    three = nr(3)
    # not converged after three steps from the cold guess: the first line is that iterate
    three_rad = np.array([three[0], three[1], np.radians(three[2])])
    assert np.abs(mech.inverse(three_rad).actuators - lengths).max() > 1e-3
    assert np.abs(printed[0] - three).max() < PRINT_RESOLUTION
    for other in (2, 4):
        assert np.abs(nr(other) - three).max() > 100 * PRINT_RESOLUTION  # the check tells them apart
    # the later lines follow the host's warm-start rule (hil.core.estimation.chain._nr_track_step):
    # an unconverged iterate within nr.reuse_limit_mm of closing the loops is the next guess
    track, expected = guess, []
    for _ in lines:
        q = mech.forward_nr(lengths, track, iterations=3, tol_mm=1e-12).pose
        expected.append([q[0], q[1], np.degrees(q[2])])
        if np.abs(mech.inverse(q).actuators - lengths).max() < 1.0:
            track = q
    assert np.abs(printed - np.array(expected)).max() < PRINT_RESOLUTION


def _symbol_address(elf, name: str) -> int:
    """A static variable's data-space address (avr-nm lists it at 0x800000 + address)."""
    out = subprocess.run(["avr-nm", str(elf)], capture_output=True, text=True, check=True).stdout
    hits = [int(line.split()[0], 16) for line in out.splitlines() if line.split()[-1] == name]
    assert len(hits) == 1, f"{name} in {elf}: {hits}"
    return hits[0] - 0x800000


def test_row_7_pose_is_the_hosts_three_iteration_nr_in_single_precision(paper_rows, rig):
    """Where three iterations from the cold guess converge (two do not: 3.3e-3 mm left), the
    converged pose becomes the firmware's next guess; read from its RAM in full float32, it is the
    host's three-iteration NR within single precision."""
    mech = rig.mechanism
    raw = np.rint(length_to_pot(rig, mech.inverse(np.array([240.0, 145.0, np.radians(46.0)])).actuators)).astype(int)
    lengths = pot_to_length_mm(rig, raw)
    guess = np.array([230.0, 150.0, np.radians(45.0)])
    three = mech.forward_nr(lengths, guess, iterations=3, tol_mm=1e-12).pose
    two = mech.forward_nr(lengths, guess, iterations=2, tol_mm=1e-12).pose

    board = VirtualBoard(rig, PAPER_FIRMWARE, real_bus_timing=True)
    try:
        board.pots = FixedPots(raw)
        lines = _lines(board, paper_rows["7"], 2, int(m.SensorMask.POTS))
        address = _symbol_address(PAPER_FIRMWARE, "nr_track")
        stored = np.frombuffer(bytes(board.read_data(address + i) for i in range(12)), dtype="<f4").astype(float)
        cold = board.read_data(address + 12)
    finally:
        board.close()
    assert len(lines) == 2 and cold == 0
    # float32 carries ~7 digits of 240 mm: 2e-4 mm after three iterations; 1e-5 rad
    assert np.abs(stored[:2] - three[:2]).max() < 2e-4
    assert abs(stored[2] - three[2]) < 1e-5
    assert np.abs(two[:2] - three[:2]).max() > 10 * 2e-4  # two iterations would not pass
