"""The emulator's harness integration tests, against the firmware on the virtual board: a
paper-like session at 200 Hz with zero loss, link corruption injected at the board's UART that is
counted and never reaches the recording, and a disconnect that leaves a readable recording."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from firmware_proto import decode_capture
from firmware_proto import messages as m
from hil.devices.emulator.device import EmulatorConfig
from hil.devices.emulator.faults import FaultConfig
from hil.host.session import SessionConfig, SessionError, SessionRunner
from hil.core.trajectory import random_trajectory, sine_trajectory
from hil.devices.urls.devices import local_device_url
from hil.devices.virtual_board import DEFAULT_FIRMWARE, virtual_board_factory
from tests.mcap_topics import read_topics, recorded_rx

pytestmark = pytest.mark.firmware

# as in test_session.py: simavr plus the lockstep models keep up at a quarter of real time on a
# shared two-core machine, so the host's command timeouts stay meaningful
DEVICE_SPEED = 0.25


def _runner(rig, out, trajectory, faults=FaultConfig(), **board_options):
    boards = []
    make = virtual_board_factory(DEFAULT_FIRMWARE, **board_options)

    def factory(rig_, config):
        boards.append(make(rig_, config))
        return boards[-1]

    config = SessionConfig(rig=rig, trajectory=trajectory, out=out, rate_hz=200.0, work_mode=4, watchdog_ms=500,
                           port=local_device_url(rig, EmulatorConfig(faults=faults), speed=DEVICE_SPEED,
                                                 factory=factory))
    return SessionRunner(config, progress=False), boards






def test_paper_like_14_s_session_at_200_hz_has_zero_loss_on_the_board(built, rig, tmp_path):
    out = tmp_path / "paper.mcap"
    runner, boards = _runner(rig, out, random_trajectory(rig, 14.0, seed=0))
    try:
        stats = runner.run()
    finally:
        for board in boards:
            board.close()
    assert stats.samples >= 14 * 200
    assert stats.link["frames_lost"] == 0 and stats.link["decoder"]["crc"] == 0
    assert stats.achieved_rate_hz == pytest.approx(200.0, rel=1e-3)  # on the device clock
    topics = read_topics(out)
    recorded = topics["/device/sample"]
    assert len(recorded) == stats.samples
    # the raw bytes alone reproduce every recorded sample (what replay decodes)
    frames, counters = decode_capture(recorded_rx(topics))
    assert counters.errors == 0
    decoded = [f.msg for f in frames if isinstance(f.msg, m.Sample)]
    assert [s.t_us for s in decoded] == [r["t_us"] for r in recorded]
    assert all(s.imu == tuple(r["imu"]) and s.pot == tuple(r["pot"]) for s, r in zip(decoded, recorded))
    assert np.median(np.diff([r["t_us"] for r in recorded])) == pytest.approx(5_000, abs=10)


def _sent_samples(board) -> list:
    """The samples the firmware's UART emitted, decoded from the bytes before any link fault."""
    frames, counters = decode_capture(b"".join(board.sent_frames))
    assert counters.errors == 0
    return [f.msg for f in frames if isinstance(f.msg, m.Sample)]


def test_uart_corruption_is_counted_and_never_reaches_the_recording(built, rig, tmp_path):
    out = tmp_path / "noisy.mcap"
    runner, boards = _runner(rig, out, sine_trajectory(rig, 6.0), faults=FaultConfig(tx_corrupt_rate=1e-3),
                             keep_sent=True)
    try:
        stats = runner.run()
        uart_dropped = boards[0].uart_bytes_dropped()
    finally:
        for board in boards:
            board.close()
    board = boards[0]
    tx = board.tx_faults.counters
    # the injection itself is what was asked for (5 sigma)
    expected = tx.bytes_in * 1e-3
    assert expected > 50
    assert abs(tx.corrupted - expected) < 5 * math.sqrt(expected)
    # every hit frame is lost to the host; a hit delimiter can take its neighbour with it
    lost = stats.link["frames_lost"]
    assert uart_dropped == 0  # the firmware's own TX queue never overflowed
    assert tx.frames_hit <= lost <= tx.frames_hit + tx.corrupted + board.tx_skipped_by_link
    dec = stats.link["decoder"]
    errors = dec["crc"] + dec["cobs"] + dec["length"] + dec["unknown_id"] + dec["oversize"]
    # each hit frame is one decoder error, give or take a delimiter merging or splitting frames
    assert tx.frames_hit * 0.9 <= errors <= tx.frames_hit + tx.corrupted
    # nothing corrupted reached the recording: each recorded sample is one the firmware sent
    sent = {s.t_us: s for s in _sent_samples(board)}
    recorded = read_topics(out)["/device/sample"]
    for r in recorded:
        s = sent[r["t_us"]]
        assert (tuple(r["imu"]), tuple(r["pot"]), tuple(r["drive"]), r["state"]) == (s.imu, s.pot, s.drive, s.state)
    assert 0.85 * len(sent) < len(recorded) < len(sent)


def test_disconnect_at_the_uart_leaves_a_readable_recording_and_a_clear_error(built, rig, tmp_path):
    out = tmp_path / "cut.mcap"
    runner, boards = _runner(rig, out, sine_trajectory(rig, 8.0), faults=FaultConfig(disconnect_at_s=3.0),
                             keep_sent=True)
    try:
        with pytest.raises(SessionError, match="link lost after .* samples.*holds everything received up to the fault"):
            runner.run()
    finally:
        for board in boards:
            board.close()
    assert out.exists() and not Path(str(out) + ".part").exists()
    topics = read_topics(out)
    recorded = topics["/device/sample"]
    sent = _sent_samples(boards[0])
    # the board stopped at the fault; everything the host received is recorded, and it is exactly
    # the firmware's stream up to that point
    assert sent[-1].t_us <= 3_000_000
    assert len(recorded) > 200
    assert [r["t_us"] for r in recorded] == [s.t_us for s in sent[: len(recorded)]]
    frames, _ = decode_capture(recorded_rx(topics))
    assert sum(isinstance(f.msg, m.Sample) for f in frames) == len(recorded)


def test_hil_recover_restores_a_session_killed_while_recording_the_board(built, tmp_path):
    import signal
    import subprocess
    import sys
    import time

    from hil.devices.virtual_board import REPO_ROOT

    def wait_for(path, min_bytes, timeout_s, proc):
        deadline = time.monotonic() + timeout_s
        while not path.exists() or path.stat().st_size <= min_bytes:
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline, f"{path} never appeared with more than {min_bytes} bytes"
            time.sleep(0.05)

    link = tmp_path / "ttyVBOARD"
    out = tmp_path / "killed.mcap"
    part = tmp_path / "killed.mcap.part"
    board = subprocess.Popen(
        [sys.executable, "-m", "hil", "emulate", "--rig", "planar_3rpr_paper", "--firmware", str(DEFAULT_FIRMWARE),
         "--link", str(link), "--duration", "120", "--speed", str(DEVICE_SPEED)],
        cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run = None
    try:
        deadline = time.monotonic() + 15
        while not link.exists():
            assert board.poll() is None and time.monotonic() < deadline, "no pty link from hil emulate --firmware"
            time.sleep(0.05)
        run = subprocess.Popen(
            [sys.executable, "-m", "hil", "run", "--port", str(link), "--rig", "planar_3rpr_paper", "--trajectory",
             "sine", "--duration", "60", "--rate", "200", "--out", str(out), "--no-progress"],
            cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_for(part, 100_000, 90, run)  # a few flushed chunks of streaming
        run.send_signal(signal.SIGKILL)
        run.wait(timeout=10)
    finally:
        if run is not None and run.poll() is None:
            run.kill()
            run.wait(timeout=10)
        board.terminate()
        board.wait(timeout=10)
    assert part.exists() and not out.exists()
    done = subprocess.run([sys.executable, "-m", "hil", "recover", str(part)], cwd=REPO_ROOT, capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr
    assert "/device/sample" in done.stdout
    topics = read_topics(out)
    samples = topics["/device/sample"]
    assert len(samples) > 100
    # the board's 200 Hz, no sample missing: every gap is one period. Its sample times jitter by
    # tens of µs, and by up to a few hundred when host commands arrive in a burst (a loaded host),
    # so the bound is half a period, far from the two periods a missing sample would leave.
    assert np.all(np.abs(np.diff([s["t_us"] for s in samples]) - 5_000) < 2_500)
    frames, counters = decode_capture(recorded_rx(topics))
    # the kill can cut the last recorded frame short; nothing else is damaged
    assert counters.truncated <= 1 and counters.errors == counters.truncated
    assert sum(isinstance(f.msg, m.Sample) for f in frames) >= len(samples)


def test_host_to_board_corruption_is_injected_before_the_firmware_uart(make_board):
    session = make_board(faults=FaultConfig(rx_corrupt_rate=0.02))
    faults = session.board.rx_faults
    hit = set()
    for i in range(200):
        before = faults.counters.frames_hit
        session.send(m.Ping(host_time_us=i))
        if faults.counters.frames_hit > before:
            hit.add(i)
        session.run_us(1_000)
    session.run_us(10_000)
    answered = [p.host_time_us for p in session.of(m.Pong)]
    assert 10 < len(hit) < 70  # ~18 % of 10-byte frames at 2 % per byte
    # a hit frame is never answered; a hit delimiter can take the next frame with it
    assert not set(answered) & hit
    assert 200 - len(hit) - faults.counters.corrupted <= len(answered) <= 200 - len(hit)
    faults.corrupt_rate = 0.0  # a clean line for the status query
    status = session.query(m.GetStatus(), m.Status)
    assert len(hit) * 0.9 <= status.rx_crc_errors + status.rx_framing_errors <= len(hit) + faults.counters.corrupted
