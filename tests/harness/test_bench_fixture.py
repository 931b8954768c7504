"""The pytest plugin's `bench` fixture, as a user's bench test would use it."""

from firmware_proto import messages as m
from hil.device import info_rig_id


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
