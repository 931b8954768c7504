"""The emulator's harness integration tests, against the firmware on the virtual board: a
paper-like session at 200 Hz with zero loss, link corruption injected at the board's UART that is
counted and never reaches the recording, and a disconnect that leaves a readable recording."""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from firmware_proto import decode_capture
from firmware_proto import messages as m
from hil.emulator.device import EmulatorConfig
from hil.emulator.faults import FaultConfig
from hil.session import SessionConfig, SessionError, SessionRunner
from hil.trajectory import random_trajectory, sine_trajectory
from hil.virtual_board import DEFAULT_FIRMWARE, virtual_board_factory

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
                           emulator=EmulatorConfig(faults=faults), emulator_speed=DEVICE_SPEED,
                           device_factory=factory)
    return SessionRunner(config, progress=False), boards


def _topics(path):
    out = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        for _, ch, msg in reader.iter_messages(log_time_order=False):
            out.setdefault(ch.topic, []).append(json.loads(msg.data))
    return out


def _recorded_rx(topics) -> bytes:
    return b"".join(base64.b64decode(d["data_b64"]) for d in topics["/wire/rx"])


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
    topics = _topics(out)
    recorded = topics["/device/sample"]
    assert len(recorded) == stats.samples
    # the raw bytes alone reproduce every recorded sample (what replay decodes)
    frames, counters = decode_capture(_recorded_rx(topics))
    assert counters.errors == 0
    decoded = [f.msg for f in frames if isinstance(f.msg, m.Sample)]
    assert [s.t_us for s in decoded] == [r["t_us"] for r in recorded]
    assert all(s.imu == tuple(r["imu"]) and s.pot == tuple(r["pot"]) for s, r in zip(decoded, recorded))
    assert np.median(np.diff([r["t_us"] for r in recorded])) == pytest.approx(5_000, abs=10)
