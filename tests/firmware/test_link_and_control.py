"""UART0 link, commands, scheduler, watchdog and the length controller of the firmware, on the
virtual board with the emulator's plant."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_proto import FLAG_ACK_REQUESTED, decode_capture, encode_frame
from firmware_proto import messages as m
from hil.core.kinematics import planar_3rpr

pytestmark = pytest.mark.firmware

UCSR0A, UCSR0B, UBRR0L, UBRR0H = 0xC0, 0xC1, 0xC4, 0xC5


def test_uart0_runs_at_1_mbaud_interrupt_driven(make_board):
    session = make_board()
    b = session.board
    assert b.read_data(UCSR0A) & 0x02  # U2X0
    assert b.read_data(UBRR0L) | (b.read_data(UBRR0H) << 8) == 1  # 16 MHz / (8 · 2) = 1 Mbaud
    assert b.read_data(UCSR0B) & 0x98 == 0x98  # RXCIE0, RXEN0, TXEN0


def test_samples_never_outrun_the_1_mbaud_wire(make_board):
    """Free-running row 1 sends frames back to back: consecutive SAMPLE_POTS frames cannot be
    closer than their wire time at 1 Mbaud (10 bits per byte), and the firmware waits rather
    than drops."""
    session = make_board()
    frames = session.stream(mode=1, period_us=100, duration_us=50_000, sensor_mask=0x100)
    samples = session.of(m.SamplePots, frames)
    wire_us = 10 * len(encode_frame(samples[0], 0))
    t = np.array([s.t_us for s in samples], dtype=np.int64)
    assert len(t) > 20
    # The 256-byte TX ring absorbs a burst; beyond it frames cannot leave faster than the
    # wire: over any run of frames j..k, (k - j) wire times minus the elapsed time stays
    # within the ring's capacity (plus the frame being written). A producer faster than
    # the wire fills the ring over many frames, so no fixed count of "buffered" frames works.
    ring_us = 10 * 256
    backlog_us = np.arange(len(t)) * wire_us - t
    assert (backlog_us - np.minimum.accumulate(backlog_us)).max() <= ring_us + wire_us
    status = session.query(m.GetStatus(), m.Status)
    assert status.tx_frames_skipped == 0


def test_ping_echoes_and_ack_only_when_requested(make_board):
    session = make_board()
    session.send(m.Ping(host_time_us=0xDEADBEEF))
    seq = session.send(m.Ping(host_time_us=7), FLAG_ACK_REQUESTED)
    frames = session.run_us(10_000)
    pongs = session.of(m.Pong, frames)
    acks = session.of(m.Ack, frames)
    assert [p.host_time_us for p in pongs] == [0xDEADBEEF, 7]
    assert 0 < pongs[0].device_time_us <= session.board.now_us
    assert [(a.acked_id, a.acked_seq) for a in acks] == [(m.Ping.MSG_ID, seq)]


def test_bad_commands_are_refused_with_the_reason(make_board):
    session = make_board()
    session.send(m.Configure(period_us=50, sensor_mask=0x10F, work_mode=4, watchdog_ms=0))  # below min period
    session.send(m.Configure(period_us=5000, sensor_mask=0x10F, work_mode=0x5D, watchdog_ms=0))  # no such row
    session.send(m.SetTargets(length_um=(150_000, 200_000, 200_000)))  # shorter than the stroke
    session.send(m.Configure(period_us=5000, sensor_mask=0x10F, work_mode=4, watchdog_ms=0))
    session.send(m.Start())
    session.send(m.Configure(period_us=5000, sensor_mask=0x10F, work_mode=4, watchdog_ms=0))  # while streaming
    frames = session.run_us(20_000)
    reasons = [(n.acked_id, n.reason) for n in session.of(m.Nack, frames)]
    assert reasons == [(m.Configure.MSG_ID, 3), (m.Configure.MSG_ID, 3), (m.SetTargets.MSG_ID, 3),
                       (m.Configure.MSG_ID, 4)]


def test_corrupt_frames_are_counted_and_the_link_recovers(make_board):
    session = make_board()
    good = encode_frame(m.Ping(host_time_us=0x01020304), 0)
    bad_crc = bytearray(good)
    bad_crc[-3] ^= 0x10  # a payload byte: the CRC no longer matches
    wire = bytes(bad_crc) + b"\x07\x07\x00" + b"\x01" * 300 + b"\x00" + good
    session.send_raw(wire)
    frames = session.run_us(20_000)
    assert [p.host_time_us for p in session.of(m.Pong, frames)] == [0x01020304]
    # the host's decoder is the reference for what each corruption counts as
    _, expected = decode_capture(wire)
    assert expected.crc == 1 and expected.frames == 1
    status = session.query(m.GetStatus(), m.Status)
    assert status.rx_crc_errors == expected.crc
    assert status.rx_framing_errors == expected.errors - expected.crc


def test_scheduler_keeps_the_period_and_flags_overruns(make_board):
    session = make_board()
    frames = session.stream(mode=4, period_us=5000, duration_us=100_000)
    t = np.array([s.t_us for s in session.of(m.Sample, frames)], dtype=np.int64)
    assert len(t) >= 18
    assert np.all(np.abs(np.diff(t) - 5000) <= 20)  # polling granularity of the main loop
    assert not any(s.state & 0x200 for s in session.of(m.Sample, frames))
    # a period shorter than the work: every sample overruns, and STATUS counts them
    frames = session.stream(mode=0x6C, period_us=200, duration_us=50_000)
    samples = session.of(m.Sample, frames)
    assert len(samples) >= 5 and all(s.state & 0x200 for s in samples[1:])
    status = session.query(m.GetStatus(), m.Status)
    assert status.loop_overruns >= len(samples) - 1
    assert status.samples_sent == len(session.of(m.Sample))


def reachable_targets(board, offset) -> np.ndarray:
    """Leg lengths of the current pose moved by `offset` (mm, mm, deg): assemblable lengths."""
    pose = board.plant.state.pose + np.array([offset[0], offset[1], np.radians(offset[2])])
    return planar_3rpr.inverse(board.truth_geometry, pose)[0]


def test_length_controller_drives_legs_to_their_targets(make_board, rig):
    session = make_board()
    # the controller closes the loop on the potentiometers, which read the true length with
    # their calibration error (offset, gain, play)
    measured_start = session.board.pots.reading_mm(session.board.plant.state.lengths_mm)
    # every leg more than 2 mm from its target, whatever the potentiometers' errors
    targets = reachable_targets(session.board, (-6.0, 3.0, 4.0))
    assert np.all(np.abs(targets - measured_start) > 2.0)
    session.send(m.SetTargets(length_um=tuple(int(round(t * 1000)) for t in targets)))
    frames = session.stream(mode=3, period_us=2000, duration_us=1_000_000)
    samples = session.of(m.SamplePots, frames)
    first = np.array(samples[0].drive)
    assert np.array_equal(first, 127 * np.sign(targets - measured_start))  # full drive beyond 2 mm of error
    measured_end = session.board.pots.reading_mm(session.board.plant.state.lengths_mm)
    resolution = rig.actuators[0].resolution_mm
    assert np.all(np.abs(measured_end - targets) < 0.05 + 3 * resolution)
    assert session.board.plant.jams == 0
    speeds = np.abs(session.board.plant.state.length_rate_mm_s)
    assert np.all(speeds <= np.array([a.max_speed_mm_s for a in rig.actuators]) + 1e-9)


@pytest.mark.parametrize("mode, mask, kind", [
    (1, 0x100, m.SamplePots), (3, 0x10F, m.SamplePots), (7, 0x100, m.SamplePots), (2, 0x100, m.SamplePots),
    (4, 0x10F, m.Sample), (2, 0x0F, m.Sample),
], ids=["row1", "row3-mask-with-imus", "row7", "row2-mask-without-imus", "row4", "row2"])
def test_streams_that_read_no_imu_send_sample_pots(make_board, mode, mask, kind):
    """Rows that read no IMU (the mode reads none, or the mask enables none) send the 24-byte
    SAMPLE_POTS instead of the 72-byte SAMPLE, for every sample, counted as samples sent."""
    session = make_board()
    frames = session.stream(mode=mode, period_us=5000, duration_us=80_000, sensor_mask=mask)
    other = m.Sample if kind is m.SamplePots else m.SamplePots
    samples = session.of(kind, frames)
    assert len(samples) >= 10 and not session.of(other, frames)
    assert len(encode_frame(samples[0], 0)) == (24 if kind is m.SamplePots else 72)
    if kind is m.SamplePots:
        assert all(s.state & 0x0F == 0 for s in samples)
    status = session.query(m.GetStatus(), m.Status)
    assert status.samples_sent == len(samples)


def test_rows_without_control_leave_the_actuators_stopped(make_board):
    session = make_board()
    start = session.board.plant.state.lengths_mm.copy()
    session.send(m.SetTargets(length_um=tuple(int(round((v + 10.0) * 1000)) for v in start)))
    frames = session.stream(mode=2, period_us=2000, duration_us=200_000, sensor_mask=0x0F)
    assert all(s.drive == (0, 0, 0) for s in session.of(m.Sample, frames))
    assert np.allclose(session.board.plant.state.lengths_mm, start, atol=1e-9)


def test_watchdog_stops_the_actuators_when_the_host_goes_silent(make_board):
    session = make_board()
    targets = reachable_targets(session.board, (-5.0, 3.0, 2.0))
    session.send(m.SetTargets(length_um=tuple(int(round(t * 1000)) for t in targets)))
    session.send(m.Configure(period_us=5000, sensor_mask=0x10F, work_mode=4, watchdog_ms=100))
    session.send(m.Start())
    frames = session.run_us(300_000)  # silent host from here on
    samples = session.of(m.Sample, frames)
    tripped = [s for s in samples if s.state & 0x100]
    running = [s for s in samples if not s.state & 0x100]
    assert running and tripped and all(s.drive == (0, 0, 0) for s in tripped)
    # the last host frame (START) arrived one period before the first sample; sample
    # timestamps sit on the period grid only to within the loop's jitter (a few µs)
    jitter_us = 50
    assert 100_000 - 5000 - jitter_us <= tripped[0].t_us - running[0].t_us <= 100_000 + 2 * 5000
    moved_at_trip = session.board.plant.state.lengths_mm.copy()
    session.run_us(200_000)
    # stopped: the motors coast down within a few motor time constants, then stay put
    assert np.all(np.abs(session.board.plant.state.lengths_mm - moved_at_trip) < 2.0)
    status = session.query(m.GetStatus(), m.Status)
    assert status.watchdog_trips == 1
    # any valid frame feeds the watchdog again and the controller resumes
    frames = session.run_us(20_000)
    assert any(s.drive != (0, 0, 0) for s in session.of(m.Sample, frames))


def test_hardware_watchdog_is_armed_and_the_loop_keeps_feeding_it(make_board):
    session = make_board()
    wdtcsr = session.board.read_data(0x60)
    assert wdtcsr & 0x08  # WDE: a stalled main loop resets the MCU, which stops the motors
    assert wdtcsr & 0x27 == 0x04  # WDP = 0100: 250 ms
    for mode, mask in ((7, 0x100), (0x6C, 0x10F)):  # the longest loop iterations
        session.stream(mode=mode, period_us=100, duration_us=300_000, sensor_mask=mask)
    session.run_us(400_000)  # idle, longer than the timeout
    assert [log.text for log in session.of(m.Log)] == [b"boot"]
