"""Bench sessions against the emulator over a real pty: zero loss, corruption, disconnect, kill."""

import base64
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from firmware_proto import decode_capture
from firmware_proto import messages as m
from hil.host.device import DeviceClient, IncompatibleDevice
from hil.devices.emulator.device import EmulatedDevice, EmulatorConfig
from hil.devices.emulator.faults import FaultConfig
from hil.devices.emulator.pty import PtyLink
from hil.core.rig import resolve_rig
from hil.host.session import SessionConfig, SessionError, SessionRunner
from hil.core.trajectory import random_trajectory, sine_trajectory
from hil.devices.urls.devices import local_device_url
from tests.mcap_topics import read_topics, recorded_rx

SPEED = 3.0  # device clock 3x wall clock: every timing relation kept, a 14 s run takes ~5 s


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("planar_3rpr_paper")


def _runner(rig, out, trajectory, faults=FaultConfig(), **kw):
    devices = []

    def factory(rig_, config):
        dev = EmulatedDevice(rig_, config)
        dev.keep_sent = True
        devices.append(dev)
        return dev

    cfg = SessionConfig(rig=rig, trajectory=trajectory, out=out, rate_hz=200.0,
                        port=local_device_url(rig, EmulatorConfig(faults=faults), speed=SPEED, factory=factory), **kw)
    return SessionRunner(cfg, progress=False), devices






def test_paper_like_14_s_session_at_200_hz_has_zero_loss(rig, tmp_path):
    out = tmp_path / "paper.mcap"
    runner, devices = _runner(rig, out, random_trajectory(rig, 14.0, seed=0))
    stats = runner.run()
    dev = devices[0]
    assert stats.samples >= 14 * 200
    assert stats.link["frames_lost"] == 0 and stats.link["decoder"]["crc"] == 0
    assert stats.achieved_rate_hz == pytest.approx(200.0, rel=1e-3)
    topics = read_topics(out)
    recorded = topics["/device/sample"]
    sent = {s.t_us: s for s in dev.sent_samples}
    assert len(recorded) == stats.samples
    assert all(sent[r["t_us"]].imu == tuple(r["imu"]) and sent[r["t_us"]].pot == tuple(r["pot"]) for r in recorded)
    assert np.all(np.diff([r["seq"] for r in recorded]) >= 2)  # each SAMPLE is followed by its SIM_TRUTH
    assert len(topics["/imu/platform"]) == len(topics["/actuator/leg3"]) == len(topics["/sim/truth"]) == len(recorded)
    assert len(topics["/estimate/live"]) == 3 * len(recorded)  # LLS {1,3}, LLS {1,2,3}, NR
    # the raw bytes alone reproduce every sample (what replay decodes)
    frames, counters = decode_capture(recorded_rx(topics))
    assert counters.errors == 0
    assert [f.msg.t_us for f in frames if isinstance(f.msg, m.Sample)] == [r["t_us"] for r in recorded]
    # the platform followed the trajectory within the paper's workspace
    truth = topics["/sim/truth"]
    xs = [t["x_mm"] for t in truth]
    assert 180 < min(xs) and max(xs) < 245
    assert dev.plant.jams == 0


def test_byte_corruption_is_counted_and_never_reaches_the_recording(rig, tmp_path):
    out = tmp_path / "noisy.mcap"
    faults = FaultConfig(tx_corrupt_rate=1e-3, rx_corrupt_rate=1e-3)
    runner, devices = _runner(rig, out, sine_trajectory(rig, 8.0), faults=faults)
    stats = runner.run()
    dev = devices[0]
    tx = dev.tx_faults.counters
    # the injection itself is what was asked for (5 sigma)
    expected = tx.bytes_in * 1e-3
    assert abs(tx.corrupted - expected) < 5 * math.sqrt(expected)
    # every hit frame is lost to the host; a hit delimiter can take its neighbour with it
    lost = stats.link["frames_lost"]
    skipped = dev.counters.tx_frames_skipped  # a full TX buffer on a very busy host (normally 0)
    assert tx.frames_hit <= lost <= tx.frames_hit + tx.corrupted + skipped
    dec = stats.link["decoder"]
    assert dec["crc"] + dec["cobs"] + dec["length"] + dec["unknown_id"] + dec["oversize"] >= tx.frames_hit * 0.9
    # host -> device corruption is counted by the device the same way
    rx = dev.rx_faults.counters
    assert dev.counters.rx_crc_errors + dev.counters.rx_framing_errors >= rx.frames_hit * 0.9
    # nothing corrupted reached the recording: each recorded sample is one the device sent
    recorded = read_topics(out)["/device/sample"]
    sent = {s.t_us: s for s in dev.sent_samples}
    for r in recorded:
        s = sent[r["t_device_us"]]
        assert (tuple(r["imu"]), tuple(r["pot"]), tuple(r["drive"]), r["state"]) == (s.imu, s.pot, s.drive, s.state)
    assert len(recorded) < len(dev.sent_samples)
    assert len(recorded) > 0.85 * len(dev.sent_samples)


def test_disconnect_mid_session_leaves_a_readable_recording_and_a_clear_error(rig, tmp_path):
    out = tmp_path / "cut.mcap"
    runner, devices = _runner(rig, out, sine_trajectory(rig, 10.0), faults=FaultConfig(disconnect_at_s=4.0))
    with pytest.raises(SessionError, match="link lost after .* samples.*holds everything received up to the fault"):
        runner.run()
    assert out.exists() and not Path(str(out) + ".part").exists()
    topics = read_topics(out)
    recorded = topics["/device/sample"]
    dev = devices[0]
    # bytes in flight when the link vanished are gone; everything the host received is recorded,
    # and it is exactly the device's stream up to that point
    assert len(recorded) > 300 and dev.sent_samples[-1].t_us <= 4_000_000 + 5_000
    assert [r["t_us"] for r in recorded] == [s.t_us for s in dev.sent_samples[: len(recorded)]]
    frames, _ = decode_capture(recorded_rx(topics))
    assert sum(isinstance(f.msg, m.Sample) for f in frames) == len(recorded)


def test_incompatible_device_is_refused_at_handshake(rig):
    class OtherSchema(EmulatedDevice):
        def info(self):
            info = super().info()
            info.schema_hash ^= 0x5A5A
            return info

    with PtyLink(OtherSchema(rig)) as link:
        client = DeviceClient(link.path)
        with pytest.raises(IncompatibleDevice, match="schema hash"):
            client.open()


def test_commands_are_retried_when_the_host_to_device_line_drops_bytes(rig):
    dev = EmulatedDevice(rig, EmulatorConfig(faults=FaultConfig(rx_drop_rate=0.03)))
    with PtyLink(dev) as link:
        client = DeviceClient(link.path, command_timeout_s=0.1, retries=6)
        client.open()
        for _ in range(30):
            client.ping()
        client.configure(period_us=5000)
        assert client.counters.command_retries > 0
        client.close()


def _hil(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "hil", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, **kw)


def _wait_for(path, min_bytes=0, timeout=60.0):
    t0 = time.monotonic()
    while not path.exists() or path.stat().st_size <= min_bytes:
        assert time.monotonic() - t0 < timeout, f"{path} never appeared with more than {min_bytes} bytes"
        time.sleep(0.05)


def _run_args(out):
    return ["run", "--emulate", "--rig", "planar_3rpr_paper", "--trajectory", "sine", "--duration", "60",
            "--rate", "200", "--speed", "2", "--out", str(out), "--no-progress"]


def test_hil_recover_restores_a_killed_sessions_file(tmp_path):
    out = tmp_path / "killed.mcap"
    part = tmp_path / "killed.mcap.part"
    proc = _hil(*_run_args(out))
    _wait_for(part, min_bytes=200_000)  # a few flushed chunks of streaming
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    assert part.exists() and not out.exists()
    done = subprocess.run([sys.executable, "-m", "hil", "recover", str(part)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "/device/sample" in done.stdout
    topics = read_topics(out)
    samples = topics["/device/sample"]
    assert len(samples) > 200
    assert np.all(np.diff([s["t_us"] for s in samples]) > 0)
    frames, counters = decode_capture(recorded_rx(topics))
    assert sum(isinstance(f.msg, m.Sample) for f in frames) >= len(samples)


@pytest.mark.parametrize("sig, name", [(signal.SIGTERM, "SIGTERM"), (signal.SIGINT, "Ctrl-C"),
                                       (signal.SIGHUP, "SIGHUP")])
def test_sigterm_sighup_and_ctrl_c_finish_and_rename_the_recording(tmp_path, sig, name):
    out = tmp_path / "term.mcap"
    proc = _hil(*_run_args(out))
    _wait_for(Path(str(out) + ".part"), min_bytes=100_000)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 2 and f"interrupted ({name})" in err
    assert out.exists() and not Path(str(out) + ".part").exists()
    topics = read_topics(out)
    assert len(topics["/device/sample"]) > 100
    assert topics["/device/command"][-1]["name"] == "STOP"  # the device was told to stop


def test_synthetic_camera_frames_are_recorded_on_the_device_clock(rig, tmp_path):
    import base64

    import cv2

    out = tmp_path / "camera.mcap"
    runner, _ = _runner(rig, out, sine_trajectory(rig, 0.25), camera="synthetic")
    stats = runner.run()
    topics = read_topics(out)
    images, truths = topics["/camera/image"], topics["/camera/truth"]
    fps = rig.camera.fps
    assert len(images) == len(truths) == stats.camera_frames
    assert abs(len(images) - fps * stats.device_elapsed_s) <= 2
    t = np.array([i["timestamp"]["sec"] + i["timestamp"]["nsec"] * 1e-9 for i in images])
    np.testing.assert_allclose(np.diff(t), 1 / fps, atol=2e-6)
    assert t[0] * 1e6 >= topics["/device/sample"][0]["t_us"] - 1e6 / 200
    frame = cv2.imdecode(np.frombuffer(base64.b64decode(images[0]["data"]), np.uint8), cv2.IMREAD_COLOR)
    assert frame.shape == (rig.camera.resolution_px[1], rig.camera.resolution_px[0], 3)
    assert images[0]["format"] == "jpeg"


def test_camera_needs_the_emulator(rig, tmp_path):
    cfg = SessionConfig(rig=rig, trajectory=sine_trajectory(rig, 1.0), out=tmp_path / "x.mcap", port="loop://",
                        camera="synthetic")
    with pytest.raises(SessionError, match="--emulate"):
        SessionRunner(cfg, progress=False).run()


def test_a_device_reboot_is_counted_and_the_session_carries_on(rig, tmp_path):
    out = tmp_path / "reboot.mcap"
    runner, devices = _runner(rig, out, sine_trajectory(rig, 6.0), faults=FaultConfig(reboot_at_s=3.0))
    stats = runner.run()
    assert stats.reboots == 1 and devices[0].boots == 2
    topics = read_topics(out)
    boot_ids = {i["fields"]["boot_id"] for i in topics["/device/info"]}
    assert len(boot_ids) == 2
    assert any("rebooted" in log["text"] for log in topics["/device/log"])
    # the session ran its full length of device time across the two boots
    assert stats.device_elapsed_s >= 6.0 and stats.samples >= 0.9 * 6.0 * 200


def test_a_stall_and_a_dead_imu_are_reported_while_the_session_completes(rig, tmp_path):
    out = tmp_path / "stall.mcap"
    faults = FaultConfig(stall_at_s=2.0, stall_s=0.4, imu_dead=1, imu_dead_at_s=1.0)
    runner, devices = _runner(rig, out, sine_trajectory(rig, 4.0), faults=faults)
    stats = runner.run()
    assert stats.overruns_flagged >= 1 and stats.link["frames_lost"] == 0
    samples = read_topics(out)["/device/sample"]
    gaps = np.diff([s["t_us"] for s in samples])
    assert gaps.max() >= 400_000  # the stall, seen as a gap in device time
    dead = [s for s in samples if s["t_us"] >= 1_000_000]
    assert dead and all(not s["state"] & 0x02 for s in dead) and stats.invalid_imu_samples == len(dead)
    assert stats.device_status["i2c_errors"] == devices[0].counters.i2c_errors > 0


def test_setpoints_are_recorded_as_the_host_sent_them(rig, tmp_path):
    """/setpoint holds every streaming SET_TARGETS the host wrote, decoded from /wire/tx
    independently, and each equals the trajectory's lengths at its device time."""
    out = tmp_path / "setpoints.mcap"
    trajectory = sine_trajectory(rig, 2.0)
    runner, _ = _runner(rig, out, trajectory)
    stats = runner.run()
    topics = read_topics(out)
    recorded = topics["/setpoint"]
    assert len(recorded) == stats.setpoints > 50
    tx = b"".join(base64.b64decode(w["data_b64"]) for w in topics["/wire/tx"])
    frames, counters = decode_capture(tx)
    sent = [f.msg for f in frames if isinstance(f.msg, m.SetTargets)]
    # the first SET_TARGETS is the start position, sent as a command before streaming
    assert len(sent) == len(recorded) + 1
    for msg, rec in zip(sent[1:], recorded):
        assert [v / 1000.0 for v in msg.length_um] == pytest.approx(rec["target_mm"], abs=1e-3)
    t0 = topics["/device/sample"][0]["t_us"]
    for rec in recorded[::10]:
        expected = trajectory.lengths_at((rec["t_us"] - t0) * 1e-6)
        assert rec["target_mm"] == pytest.approx(list(expected), abs=1e-9)
