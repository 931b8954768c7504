"""A session against a device that misbehaves, a disk that fills up and signals: the host
watchdog, the device's sample count across reboots, recording errors from every thread, and
what a SIGKILL leaves behind."""

import errno
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from firmware_proto import decode_capture
from firmware_proto.samples import is_sample
from hil.devices.emulator.device import EmulatedDevice, EmulatorConfig
from hil.devices.emulator.faults import FaultConfig
from hil.host.recording import Recorder, RecordingError
from hil.core.rig import resolve_rig
from hil.host.session import SessionConfig, SessionError, SessionRunner
from hil.host.session_frames import FrameHandler
from hil.core.trajectory import sine_trajectory
from hil.devices.urls.devices import local_device_url
from tests.mcap_topics import read_topics

SPEED = 3.0


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("planar_3rpr_paper")


@pytest.fixture
def thread_exceptions(monkeypatch):
    caught = []
    monkeypatch.setattr(threading, "excepthook", lambda args: caught.append(
        f"{args.thread.name}: {args.exc_type.__name__}: {args.exc_value}"))
    return caught


class _ResetLosingDevice(EmulatedDevice):
    """Counts the samples still in its TX buffer when it resets: they are lost with the reset."""

    lost_at_reset = 0

    def _boot(self, at_us):
        frames, _ = decode_capture(b"".join(getattr(self, "_out", [])))
        self.lost_at_reset += sum(is_sample(f.msg) for f in frames)
        super()._boot(at_us)


def _runner(rig, out, duration_s, faults=FaultConfig(), **kw):
    devices = []

    def factory(rig_, config):
        dev = _ResetLosingDevice(rig_, config)
        dev.keep_sent = True
        devices.append(dev)
        return dev

    cfg = SessionConfig(rig=rig, trajectory=sine_trajectory(rig, duration_s), out=out, rate_hz=200.0,
                        port=local_device_url(rig, EmulatorConfig(faults=faults), speed=SPEED, factory=factory),
                        live_estimates=False, **kw)
    return SessionRunner(cfg, progress=False), devices


def _summary(path) -> dict:
    with open(path, "rb") as fh:
        for record in make_reader(fh).iter_metadata():
            if record.name == "summary":
                return {k: json.loads(v) if k != "error" else v for k, v in record.metadata.items() if k != "sha256"}
    raise AssertionError("no summary metadata")


# --- the host watchdog ---------------------------------------------------------------------

@pytest.mark.parametrize("mute_at_s", [0.0, 1.0])
def test_a_device_that_answers_ping_but_sends_no_samples_ends_the_session(rig, tmp_path, mute_at_s,
                                                                          thread_exceptions):
    out = tmp_path / "mute.mcap"
    runner, devices = _runner(rig, out, 30.0, FaultConfig(mute_samples_at_s=mute_at_s))
    when = "after START" if mute_at_s == 0 else r"after \d+ samples"
    with pytest.raises(SessionError, match=(
            rf"device stopped streaming: no sample for 1.0 s, 20 sample periods and at least 1 s {when}, "
            rf"although it still answers; the recording {out} holds everything up to now")):
        runner.run()
    dev = devices[0]
    topics = read_topics(out)
    samples = topics.get("/device/sample", [])
    # every sample the device sent before it went quiet is recorded, none after
    assert [s["t_us"] for s in samples] == [s.t_us for s in dev.sent_samples]
    assert all(s["t_us"] < mute_at_s * 1e6 for s in samples)
    assert (len(samples) > 0) == (mute_at_s > 0)
    # it kept answering the heartbeat all along, and it was told to stop
    assert runner.stats.link["heartbeats"] >= 5
    assert topics["/device/command"][-1]["name"] == "STOP" and not dev.streaming
    assert thread_exceptions == []


# --- the device's sample count across a reboot and a disconnect ----------------------------

@pytest.mark.parametrize("drop_rate", [0.0, 3e-4])
def test_samples_sent_is_summed_over_the_boots_of_a_rebooting_device(rig, tmp_path, drop_rate):
    out = tmp_path / "reboot.mcap"
    runner, devices = _runner(rig, out, 5.0, FaultConfig(reboot_at_s=2.5, tx_drop_rate=drop_rate))
    stats = runner.run()
    dev = devices[0]
    assert stats.reboots == 1 and dev.boots == 2
    received = len(read_topics(out)["/device/sample"])
    summary = _summary(out)
    sent = summary["device_samples_sent"]
    assert summary["samples"] == received == stats.samples
    # the device's own counter restarted at the reboot; the session's count covers both boots
    assert dev.counters.samples_sent < received
    # what left the device: samples still in its TX buffer at the reset never did
    true_sent = len(dev.sent_samples) - dev.lost_at_reset
    if drop_rate == 0:
        assert sent == true_sent == received
    else:
        # samples lost after the last STATUS of the first boot are beyond anyone's count
        assert received < sent <= true_sent
    rows = dict(stats.rows())
    assert rows["samples"] == f"{received} received of {sent} sent"
    assert rows["samples lost"] == str(sent - received)



def test_a_lagging_host_counts_the_queued_samples_of_the_old_boot(rig, tmp_path, monkeypatch):
    """The reader flags a reboot at the new boot's first frame while the session loop may still
    have old-boot samples queued (a host behind the device); those belong to the old boot."""
    handle = FrameHandler.handle_sample

    def slow(self, frame):
        time.sleep(0.002)  # 500 samples/s at most, against the device's 600 (200 Hz at 3x)
        handle(self, frame)
    monkeypatch.setattr(FrameHandler, "handle_sample", slow)
    out = tmp_path / "lag.mcap"
    runner, devices = _runner(rig, out, 5.0, FaultConfig(reboot_at_s=2.5))
    stats = runner.run()
    dev = devices[0]
    assert stats.reboots == 1
    received = len(read_topics(out)["/device/sample"])
    assert _summary(out)["device_samples_sent"] == len(dev.sent_samples) - dev.lost_at_reset == received

def test_after_a_disconnect_the_sent_count_is_the_last_known_one(rig, tmp_path):
    out = tmp_path / "cut.mcap"
    runner, devices = _runner(rig, out, 6.0, FaultConfig(disconnect_at_s=2.5))
    with pytest.raises(SessionError, match="link lost"):
        runner.run()
    stats = runner.stats
    received = len(read_topics(out)["/device/sample"])
    assert received == stats.samples <= stats.device_samples_sent <= len(devices[0].sent_samples)
    assert dict(stats.rows())["samples"] == (
        f"{received} received of {stats.device_samples_sent} sent "
        "(the device's count as last known: the link was lost)")


# --- a recording that cannot be written ----------------------------------------------------

def _fail_writes_after(monkeypatch, topic: str, n: int, thread_name: str | None = None):
    """Recorder.write_json raises RecordingError once `topic` was written n times (from the thread
    named, if given), and then on every write, as the recorder does after a full disk."""
    real_write_json, real_metadata = Recorder.write_json, Recorder.metadata
    state = {"count": 0, "failed": None}

    def failure(rec):
        return RecordingError(f"{rec.part_path}: cannot write the recording: No space left on device (ENOSPC); "
                              f"salvage it with `hil recover {rec.part_path}`")

    def write_json(self, topic_, data, log_time_ns, publish_time_ns=None):
        if state["failed"] is None and topic_ == topic and (
                thread_name is None or threading.current_thread().name == thread_name):
            state["count"] += 1
            if state["count"] > n:
                state["failed"] = threading.current_thread().name
        if state["failed"] is not None:
            raise failure(self)
        real_write_json(self, topic_, data, log_time_ns, publish_time_ns)

    def metadata(self, name, values):
        if state["failed"] is not None:
            raise failure(self)
        real_metadata(self, name, values)

    monkeypatch.setattr(Recorder, "write_json", write_json)
    monkeypatch.setattr(Recorder, "metadata", metadata)
    return state


@pytest.mark.parametrize("topic, n, thread, camera", [
    ("/wire/rx", 50, "device-reader", False),
    ("/wire/tx", 5, "device-heartbeat", False),
    ("/device/sample", 300, None, False),
    ("/camera/image", 3, "synthetic-camera", True),
])
def test_a_full_disk_in_any_thread_stops_the_session_with_one_error(rig, tmp_path, monkeypatch,
                                                                    thread_exceptions, topic, n, thread, camera):
    out = tmp_path / "full.mcap"
    state = _fail_writes_after(monkeypatch, topic, n, thread)
    runner, devices = _runner(rig, out, 30.0, camera="synthetic" if camera else None)
    with pytest.raises(SessionError) as info:
        runner.run()
    message = str(info.value)
    assert state["failed"] == (thread or "MainThread")
    assert "\n" not in message
    assert message.startswith(f"session stopped after {runner.stats.samples} samples: {out}.part: "
                              "cannot write the recording: No space left on device")
    assert f"hil recover {out}.part" in message
    dev = devices[0]
    assert not dev.streaming  # told to STOP
    assert runner.stats.samples < 30 * 200  # stopped long before the trajectory's end
    assert runner.link.closed and not runner.client._reader.is_alive() and not runner.client._heartbeat.is_alive()
    assert thread_exceptions == []


# --- signals and child processes -----------------------------------------------------------

def _hil(*args):
    return subprocess.Popen([sys.executable, "-m", "hil", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _wait_for(predicate, what, timeout=60.0):
    t0 = time.monotonic()
    while True:
        value = predicate()
        if value:
            return value
        assert time.monotonic() - t0 < timeout, f"{what} never happened"
        time.sleep(0.02)


def _children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        if int(fields[1]) == pid:
            out.append(int(entry))
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] != "Z"  # a zombie is dead, waiting for a reaper


def _is_worker(pid: int) -> bool:
    try:
        return b"multiprocessing" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


def test_render_workers_die_with_a_sigkilled_session(tmp_path):
    out = tmp_path / "cam.mcap"
    # no pipes: a surviving worker would hold them open
    proc = subprocess.Popen([sys.executable, "-m", "hil", "run", "--emulate", "--rig", "planar_3rpr_paper",
                             "--trajectory", "sine", "--duration", "60", "--camera", "synthetic", "--out", str(out),
                             "--no-progress"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    children = []
    try:
        # frames recorded: the workers are past their start-up and render (a worker still
        # starting would notice its parent's death by itself)
        _wait_for(lambda: Path(f"{out}.part").exists() and Path(f"{out}.part").stat().st_size > 2_000_000,
                  "camera frames in the recording")
        children = _children(proc.pid)
        assert sum(_is_worker(p) for p in children) >= 2
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        # the render workers, and with them multiprocessing's resource tracker
        _wait_for(lambda: not any(_alive(p) for p in children), "the children's death", timeout=10)
    finally:
        for pid in [proc.pid, *children]:  # whatever this test started, should it fail
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
        proc.wait()


def _run_args(out, *extra):
    return ["run", "--rig", "planar_3rpr_paper", "--trajectory", "sine", "--duration", "60", "--rate", "200",
            "--out", str(out), "--no-progress", *extra]


@pytest.mark.parametrize("sig, name", [(signal.SIGINT, "Ctrl-C"), (signal.SIGTERM, "SIGTERM"),
                                       (signal.SIGHUP, "SIGHUP")])
def test_a_signal_during_start_up_is_one_line_and_the_recording_is_kept(tmp_path, sig, name):
    # loop:// echoes the host's own frames, so the handshake retries until it gives up: the
    # signal always arrives during start-up
    out = tmp_path / "early.mcap"
    proc = _hil(*_run_args(out, "--port", "loop://"))
    _wait_for(lambda: Path(f"{out}.part").exists(), "the recording")
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert err.strip().splitlines()[-1] == (
        f"hil: error: session interrupted ({name}) during start-up; recording kept: {out}")
    assert "Traceback" not in err and proc.returncode == 2
    assert out.exists() and not Path(f"{out}.part").exists()
    with open(out, "rb") as fh:  # a finished recording: its summary section is there
        assert make_reader(fh).get_summary() is not None
    read_topics(out)


def test_a_disk_that_fills_up_keeps_the_part_file_and_says_how_to_recover_it(rig, tmp_path, monkeypatch,
                                                                             thread_exceptions):
    import hil.host.recording

    real_write = hil.host.recording._FlushingFile.write
    capacity = 400_000  # bytes the disk takes: a few flushed chunks of streaming

    def write(self, data):
        if self.tell() + len(data) > capacity:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(self, data)

    monkeypatch.setattr(hil.host.recording._FlushingFile, "write", write)
    out = tmp_path / "full.mcap"
    runner, devices = _runner(rig, out, 60.0)
    with pytest.raises(SessionError) as info:
        runner.run()
    message = str(info.value)
    part = Path(f"{out}.part")
    assert "\n" not in message and "No space left on device" in message and f"hil recover {part}" in message
    assert part.exists() and not out.exists() and 0 < part.stat().st_size <= capacity
    assert not devices[0].streaming and runner.stats.samples < 60 * 200
    assert thread_exceptions == []
