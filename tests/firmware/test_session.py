"""The harness against the firmware: a session over a real pty to the virtual board records a
valid MCAP, and `hil emulate --firmware` serves the board on a pty like hardware."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest
import serial

from firmware_proto import StreamDecoder, encode_frame
from firmware_proto import messages as m
from hil.host.recorded import read_recording
from hil.host.recorded_samples import decode_samples
from hil.host.session import SessionConfig, run_session
from hil.core.trajectory import trajectory_from_spec
from hil.devices.urls.devices import local_device_url
from hil.devices.virtual_board import DEFAULT_FIRMWARE, REPO_ROOT, virtual_board_factory

pytestmark = pytest.mark.firmware

# simavr plus the lockstep plant and sensor models run at about real time on one core; a
# slower device clock keeps the host's command timeouts meaningful on a shared machine.
DEVICE_SPEED = 0.25


def test_session_against_the_firmware_records_a_valid_mcap(built, rig, tmp_path):
    from mcap.reader import make_reader

    out = tmp_path / "vboard.mcap"
    boards = []
    make = virtual_board_factory(DEFAULT_FIRMWARE)

    def factory(rig_, config):
        boards.append(make(rig_, config))
        return boards[-1]

    config = SessionConfig(rig=rig, trajectory=trajectory_from_spec(rig, "sine", 1.5), out=out, rate_hz=100.0,
                           port=local_device_url(rig, speed=DEVICE_SPEED, factory=factory),
                           work_mode=4, watchdog_ms=500)
    stats = run_session(config, progress=False)
    assert out.is_file()
    with open(out, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        topics = {ch.topic for ch in summary.channels.values()}
        counts = {summary.channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()}
    assert {"/wire/rx", "/wire/tx", "/device/sample", "/device/info", "/imu/leg1", "/actuator/leg3"} <= topics
    recorded = read_recording(out, with_frames=False)
    assert json.loads(recorded.metadata["device"]["device_kind"]) == 2  # the virtual board, not the emulator
    samples = decode_samples(recorded.rx_bytes)
    n = len(samples.t_us)
    assert n == counts["/device/sample"] >= 100
    assert samples.counters.errors == 0
    dt = np.diff(samples.t_us)
    assert np.median(dt) == pytest.approx(10_000, abs=20)  # the configured 100 Hz, on the device clock
    assert np.all(samples.state[:, None] & 0x0F == 0x0F)
    assert np.any(samples.drive != 0)  # the session's setpoints moved the legs
    assert stats.link["frames_lost"] == 0


def test_hil_emulate_firmware_serves_the_board_on_a_pty(built, tmp_path):
    link = tmp_path / "ttyVBOARD"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hil", "emulate", "--rig", "planar_3rpr_paper", "--firmware", str(DEFAULT_FIRMWARE),
         "--link", str(link), "--duration", "20", "--speed", str(DEVICE_SPEED)],
        cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 15
        while not link.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert link.exists(), proc.stderr.read() if proc.poll() is not None else "no pty link"
        with serial.serial_for_url(str(link), baudrate=1_000_000, timeout=0.2) as port:
            decoder = StreamDecoder()
            port.write(encode_frame(m.GetInfo(), 0))
            info = None
            deadline = time.monotonic() + 10
            while info is None and time.monotonic() < deadline:
                for frame in decoder.feed(port.read(4096)):
                    if isinstance(frame.msg, m.Info):
                        info = frame.msg
                if info is None:
                    port.write(encode_frame(m.GetInfo(), 1))
            assert info is not None and info.device_kind == 2
    finally:
        proc.terminate()
        proc.wait(timeout=10)
