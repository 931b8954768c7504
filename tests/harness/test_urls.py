"""Devices chosen by URL: emu:// reaches the same device `hil emulate`'s flags build, through a real
pty, and a session over an emu:// port records it (with the synthetic camera filming SIM_TRUTH)."""

import argparse
import json

import pytest
import serial
from mcap.reader import make_reader

from hil.devices.emulator.options import add_emulator_arguments, emulator_config_from_args
from hil.core.rig import resolve_rig
from hil.host.session import SessionConfig, SessionRunner
from hil.core.trajectory import sine_trajectory
from hil.devices.urls import device_url, is_simulated
from hil.devices.urls.devices import local_device_url, parse_options, url_from_args
from tests.mcap_topics import read_topics

FLAGS = ["--seed", "5", "--speed", "4", "--noise-scale", "0.25", "--joint-error-mm", "1.5",
         "--fault-tx-drop", "0.001", "--fault-reboot-at", "2.5", "--no-sim-truth", "--jitter-us", "3.5"]


def _cli(argv):
    parser = argparse.ArgumentParser()
    add_emulator_arguments(parser)
    return parser.parse_args(argv)


def test_url_parameters_give_the_device_the_flags_give():
    url = ("emu://planar_3rpr_paper?seed=5&speed=4&noise-scale=0.25&joint-error-mm=1.5&fault-tx-drop=0.001"
           "&fault-reboot-at=2.5&no-sim-truth=1&jitter-us=3.5")
    scheme, rig, args = parse_options(url)
    assert (scheme, rig) == ("emu", "planar_3rpr_paper")
    assert emulator_config_from_args(args) == emulator_config_from_args(_cli(FLAGS))
    assert args.speed == 4.0


def test_hil_run_emulate_names_its_device_by_a_url_that_parses_back_to_the_same_options():
    cli = _cli(FLAGS)
    url = url_from_args("emu", "planar_3rpr_paper", cli)
    assert url.startswith("emu://planar_3rpr_paper?")
    _, _, back = parse_options(url)
    assert emulator_config_from_args(back) == emulator_config_from_args(cli) and back.speed == cli.speed
    # defaults are left out: the short form of a default device is the bare rig
    assert url_from_args("emu", "planar_3rpr_paper", _cli([])) == "emu://planar_3rpr_paper"


def test_a_rig_path_survives_the_url():
    path = resolve_rig("planar_3rpr_paper").source_path
    url = device_url("emu", str(path), seed=2)
    _, rig, args = parse_options(url)
    assert rig == str(path) and args.seed == 2


def test_only_emulated_devices_count_as_simulated():
    assert is_simulated("emu://x") and is_simulated("VBOARD://x?elf=a")
    assert not any(is_simulated(p) for p in ("/dev/ttyACM0", "socket://h:1", "loop://", "spy:///dev/x"))


def test_an_emu_port_is_a_serial_port_on_a_pty_and_closing_it_stops_the_device():
    port = serial.serial_for_url("emu://planar_3rpr_paper?speed=2", timeout=0.1)
    try:
        assert isinstance(port, serial.Serial) and port.link.path.startswith("/dev/")
        assert not port.link.started  # the device's clock starts with the host's first byte
        port.write(b"\x00")
        assert port.link.started
    finally:
        port.close()
    assert port.link.closed


def test_a_local_device_url_opens_once():
    rig = resolve_rig("planar_3rpr_paper")
    url = local_device_url(rig, speed=2.0)
    serial.serial_for_url(url).close()
    with pytest.raises(Exception, match="opened once"):
        serial.serial_for_url(url)


def test_session_over_an_emu_url_records_the_device_and_films_its_truth(tmp_path):
    rig = resolve_rig("planar_3rpr_paper")
    url = "emu://planar_3rpr_paper?seed=3&speed=4"
    out = tmp_path / "s.mcap"
    cfg = SessionConfig(rig=rig, trajectory=sine_trajectory(rig, 1.0), out=out, port=url, rate_hz=100.0,
                        camera="synthetic", live_estimates=False)
    runner = SessionRunner(cfg, progress=False)
    stats = runner.run()
    assert runner.link is not None and runner.link.closed  # the in-process device ended with the session
    assert stats.samples >= 95 and stats.link["frames_lost"] == 0
    topics = read_topics(out)
    assert len(topics["/sim/truth"]) == stats.sim_truth >= stats.samples
    assert stats.camera_frames > 0 and len(topics["/camera/image"]) == stats.camera_frames
    # the URL named the device; the session's configuration records it as its port
    with open(out, "rb") as fh:
        session = next(r.metadata for r in make_reader(fh).iter_metadata() if r.name == "session")
    assert json.loads(session["configuration"])["port"] == url
