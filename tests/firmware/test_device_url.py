"""A session over a vboard:// URL: the firmware on simavr, named by its URL like any port."""

import json

import pytest
from mcap.reader import make_reader

from hil.host.session import SessionConfig, run_session
from hil.core.trajectory import sine_trajectory
from hil.devices.urls import device_url
from hil.devices.virtual_board import DEFAULT_FIRMWARE
from tests.mcap_topics import read_topics

pytestmark = pytest.mark.firmware

DEVICE_SPEED = 0.25  # as tests/firmware/test_session.py: simavr runs at about real time on one core


def test_session_over_a_vboard_url_records_the_firmwares_samples(built, rig, tmp_path):
    out = tmp_path / "vboard.mcap"
    url = device_url("vboard", "planar_3rpr_paper", elf=DEFAULT_FIRMWARE, speed=DEVICE_SPEED, seed=4)
    assert url.startswith("vboard://planar_3rpr_paper?elf=")
    config = SessionConfig(rig=rig, trajectory=sine_trajectory(rig, 1.0), out=out, port=url, rate_hz=100.0,
                           live_estimates=False)
    stats = run_session(config, progress=False)
    assert stats.samples >= 90 and stats.link["frames_lost"] == 0 and stats.link["decoder"]["crc"] == 0
    topics = read_topics(out)
    assert len(topics["/device/sample"]) == stats.samples
    assert topics["/device/info"][0]["fields"]["boot_id"] is not None
    with open(out, "rb") as fh:
        session = next(r.metadata for r in make_reader(fh).iter_metadata() if r.name == "session")
    assert json.loads(session["configuration"])["port"] == url
