"""A session whose device-to-host bytes are corrupted: counted, never raised, rate intact."""

import json
from pathlib import Path

import pytest

from hil.devices.emulator.device import EmulatorConfig
from hil.devices.emulator.faults import FaultConfig
from hil.host.recorded import ReplayError, read_recording
from hil.host.recorded_samples import decode_samples, session_sampling
from hil.host.replay import replay_session
from hil.core.rig import resolve_rig
from hil.host.session import SessionConfig, SessionRunner
from hil.core.trajectory import trajectory_from_spec
from hil.devices.urls.devices import local_device_url


def _record(out, sim_truth: bool):
    rig = resolve_rig("planar_3rpr_paper")
    emulator = EmulatorConfig(seed=2, sim_truth=sim_truth, faults=FaultConfig(tx_corrupt_rate=3e-4))
    SessionRunner(SessionConfig(rig=rig, trajectory=trajectory_from_spec(rig, "random", 4.0, 2), out=Path(out),
                                rate_hz=57.85,
                                port=local_device_url(rig, emulator, speed=4.0), trajectory_spec="random"),
                  progress=False).run()
    return out


@pytest.fixture(scope="module", params=[True, False], ids=["with-sim-truth", "hardware-like"])
def corrupted_session(request, tmp_path_factory):
    return _record(tmp_path_factory.mktemp("corrupt") / "corrupt.mcap", request.param), request.param


def test_corruption_is_counted_and_lost_samples_do_not_bias_the_rate(corrupted_session):
    path, _sim_truth = corrupted_session
    rec = read_recording(path, with_frames=False)
    sampling = session_sampling(decode_samples(rec.rx_bytes)).to_dict()
    live_decoder = json.loads(rec.metadata["summary"]["link"])["decoder"]
    device = json.loads(rec.metadata["summary"]["device_status"])
    # the bulk decoder over the recorded bytes sees exactly what the live decoder saw
    assert sampling["crc_errors"] == live_decoder["crc"] > 0
    # received + lost = what the device says it sent
    assert sampling["samples"] + sampling["lost"] == device["samples_sent"]
    assert sampling["lost"] > 0
    assert sampling["rate_hz"] == pytest.approx(57.85, rel=2e-3)


def test_replay_of_a_corrupted_session(corrupted_session):
    path, sim_truth = corrupted_session
    if not sim_truth:
        # a hardware-like recording has no truth of its own: replay says so and what to give
        with pytest.raises(ReplayError, match="no simulation truth recorded"):
            replay_session(path)
        return
    result = replay_session(path)
    assert result.live_check["unmatched"] == 0 and result.live_check["max_abs_diff"] < 1e-9
    assert result.session.metrics["sampling"]["crc_errors"] > 0
