"""A session whose device-to-host bytes are corrupted: counted, never raised, rate intact."""

import json
from pathlib import Path

import pytest

from hil.emulator.device import EmulatorConfig
from hil.emulator.faults import FaultConfig
from hil.replay import read_recording, replay_session
from hil.rig import resolve_rig
from hil.session import SessionConfig, SessionRunner
from hil.trajectory import trajectory_from_spec


@pytest.fixture(scope="module")
def corrupted_session(tmp_path_factory):
    rig = resolve_rig("planar_3rpr_paper")
    out = tmp_path_factory.mktemp("corrupt") / "corrupt.mcap"
    SessionRunner(SessionConfig(rig=rig, trajectory=trajectory_from_spec(rig, "random", 4.0, 2), out=Path(out),
                                rate_hz=57.85, emulator=EmulatorConfig(seed=2, faults=FaultConfig(tx_corrupt_rate=3e-4)),
                                emulator_speed=4.0, trajectory_spec="random"), progress=False).run()
    return out


def test_corruption_is_counted_and_lost_samples_do_not_bias_the_rate(corrupted_session):
    result = replay_session(corrupted_session)
    sampling = result.session.metrics["sampling"]
    summary = read_recording(corrupted_session, with_frames=False).metadata["summary"]
    live_decoder = json.loads(summary["link"])["decoder"]
    device = json.loads(summary["device_status"])
    # the bulk decoder over the recorded bytes sees exactly what the live decoder saw
    assert sampling["crc_errors"] == live_decoder["crc"] > 0
    # received + lost = what the device says it sent
    assert sampling["samples"] + sampling["lost"] == device["samples_sent"]
    assert sampling["lost"] > 0
    assert sampling["rate_hz"] == pytest.approx(57.85, rel=2e-3)
    assert result.live_check["unmatched"] == 0
