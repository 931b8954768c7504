"""A session in a row of Table 2 that reads no IMU (row 3: lengths + length control): the device
streams SAMPLE_POTS; the session records it as samples without valid IMUs, and replay measures
rate and loss from it and estimates the pose from the lengths (NR) alone."""

import json
from pathlib import Path

import numpy as np
import pytest

from firmware_proto import decode_capture
from firmware_proto import messages as m
from hil.devices.emulator.device import EmulatorConfig
from hil.devices.emulator.faults import FaultConfig
from hil.host.recorded import read_recording
from hil.host.recorded_samples import decode_samples, session_sampling
from hil.host.replay import replay_session
from hil.core.rig import resolve_rig
from hil.host.session import SessionConfig, SessionRunner
from hil.core.trajectory import trajectory_from_spec
from hil.devices.urls.devices import local_device_url
from tests.mcap_topics import read_topics, recorded_rx

RATE_HZ = 500.0


def _record(out, faults=FaultConfig()):
    rig = resolve_rig("planar_3rpr_paper")
    config = SessionConfig(rig=rig, trajectory=trajectory_from_spec(rig, "random", 3.0, 3), out=Path(out),
                           rate_hz=RATE_HZ,
                           port=local_device_url(rig, EmulatorConfig(seed=3, faults=faults), speed=4.0),
                           work_mode=3, trajectory_spec="random")
    stats = SessionRunner(config, progress=False).run()
    return out, stats


@pytest.fixture(scope="module")
def pots_session(tmp_path_factory):
    return _record(tmp_path_factory.mktemp("pots") / "pots.mcap")




def test_pots_only_stream_is_recorded_as_samples_without_imus(pots_session):
    path, stats = pots_session
    topics = read_topics(path)
    rx = recorded_rx(topics)
    frames, counters = decode_capture(rx)
    sent = [f.msg for f in frames if isinstance(f.msg, m.SamplePots)]
    # a clean link; the recording may end inside the frame that was arriving when it closed
    assert counters.errors == counters.truncated <= 1 and not any(isinstance(f.msg, m.Sample) for f in frames)
    recorded = topics["/device/sample"]
    assert len(recorded) == len(sent) == stats.samples >= 2.5 * RATE_HZ
    assert [r["pot"] for r in recorded] == [list(s.pot) for s in sent]
    assert [r["drive"] for r in recorded] == [list(s.drive) for s in sent]
    assert all(r["imu"] == [0] * 24 and r["state"] & 0x0F == 0 for r in recorded)
    assert stats.invalid_imu_samples == stats.samples
    assert not any(t.startswith("/imu/") for t in topics)  # no IMU was read: no IMU messages
    assert len(topics["/actuator/leg1"]) == len(topics["/actuator/leg3"]) == len(recorded)
    assert stats.achieved_rate_hz == pytest.approx(RATE_HZ, rel=1e-3)
    nr = [e for e in topics["/estimate/live"] if e["method"] == "nr"]
    assert len(nr) == len(recorded) and all(e["x_mm"] is not None for e in nr)


def test_replay_of_a_pots_only_session(pots_session):
    path, stats = pots_session
    result = replay_session(path)
    samples = result.samples
    assert samples.t_us.size == stats.samples and np.all(np.diff(samples.t_us) > 0)
    assert not samples.imu_raw.any()
    sampling = result.session.metrics["sampling"]
    assert sampling["rate_hz"] == pytest.approx(RATE_HZ, rel=1e-3) and sampling["lost"] == 0
    assert result.live_check["unmatched"] == 0 and result.live_check["max_abs_diff"] < 1e-9
    nr = result.session.metrics["pose"]["nr"]
    assert nr["x_mm"]["n"] == samples.t_us.size
    # without IMU data there is no orientation: the angles are NaN, not zeros
    assert np.isnan(result.session.angles_deg["kalman"]).all()


def test_lost_sample_pots_are_counted(tmp_path):
    path, _ = _record(tmp_path / "lossy.mcap", FaultConfig(tx_corrupt_rate=1e-3))
    rec = read_recording(path, with_frames=False)
    sampling = session_sampling(decode_samples(rec.rx_bytes)).to_dict()
    device = json.loads(rec.metadata["summary"]["device_status"])
    assert sampling["crc_errors"] > 0 and sampling["lost"] > 0
    # received + lost = sent, but for losses after the last received sample, which no gap shows
    # (each sample frame is lost with ~2 % probability here, so three at the very end is 1e-5)
    unseen = device["samples_sent"] - (sampling["samples"] + sampling["lost"])
    assert 0 <= unseen <= 2, (sampling, device)
    assert sampling["rate_hz"] == pytest.approx(RATE_HZ, rel=2e-3)
