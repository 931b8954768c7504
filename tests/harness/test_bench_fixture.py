"""The pytest plugin's `bench` fixture, as a user's bench test would use it, and its teardown
when the bench cannot be reached."""

import os
import threading

import pytest

from firmware_proto import messages as m
from hil.host.device import info_rig_id
from hil.devices.emulator.device import EmulatedDevice

pytest_plugins = ["pytester"]


def test_bench_fixture_streams_samples_from_the_emulator(bench):
    assert bench.emulated
    assert info_rig_id(bench.client.info) == bench.rig.rig_id
    bench.client.configure(period_us=5000, watchdog_ms=0)
    bench.client.start()
    samples = []
    while len(samples) < 40:
        frame = bench.client.frames.get(timeout=5)
        if isinstance(frame.msg, m.Sample):
            samples.append(frame.msg)
    bench.client.stop()
    assert all(b.t_us - a.t_us > 4000 for a, b in zip(samples, samples[1:]))
    assert bench.client.counters.frames_lost == 0


def test_bench_fixture_runs_a_recorded_session(bench):
    stats = bench.run_session("sine", duration_s=1.0, rate_hz=100.0)
    assert stats.out.exists() and stats.samples >= 100
    assert stats.link["frames_lost"] == 0


def _resources():
    """This process's live threads and open file descriptors."""
    return {t for t in threading.enumerate() if t.is_alive()}, set(os.listdir("/proc/self/fd"))


def _incompatible_info(self):
    info = _real_info(self)
    info.schema_hash ^= 0x5A5A
    return info


_real_info = EmulatedDevice.info


@pytest.mark.parametrize("how", ["incompatible emulated device", "port that never answers"])
def test_bench_fixture_tears_everything_down_when_the_handshake_fails(pytester, monkeypatch, how):
    pytester.makepyfile("def test_uses_bench(bench):\n    raise AssertionError('the fixture should have failed')\n")
    args = ["-p", "no:cacheprovider", "-p", "no:randomly"]
    if how == "port that never answers":
        args += ["--bench-port", "loop://"]  # echoes the host's own PING: never a PONG
    else:
        monkeypatch.setattr(EmulatedDevice, "info", _incompatible_info)
    threads_before, fds_before = _resources()
    result = pytester.runpytest_inprocess(*args)
    result.assert_outcomes(errors=1)
    assert ("IncompatibleDevice" if how.startswith("incompatible") else "CommandTimeout") in result.stdout.str()
    threads_after, fds_after = _resources()
    assert sorted(t.name for t in threads_after - threads_before) == []
    leaked_fds = {fd: os.readlink(f"/proc/self/fd/{fd}") for fd in fds_after - fds_before
                  if os.path.exists(f"/proc/self/fd/{fd}")}
    assert not {fd: target for fd, target in leaked_fds.items() if "pts" in target or "ptmx" in target}
