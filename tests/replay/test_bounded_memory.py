"""A streamed replay's memory does not grow with the recording: the peak of Python and numpy
allocations (tracemalloc) replaying a recording four times longer stays within 1.3× (the
issue's figure for 60 against 1 minute, measured as whole processes by `hil perf longreplay`).
Small blocks, overlap, exact limit and display width make the blocks' share visible in a test
of a few thousand samples."""

import os
import sys
import tracemalloc

import pytest

from hil.core.rig import resolve_rig
from hil.host import replay_stream
from hil.host.heap import release_free_heap
from hil.host.replay import replay_session
from hil.host.replay_stream import StreamSettings
from hil.perf.longreplay import make_recording

SETTINGS = StreamSettings(block_bytes=1 << 15, warmup=200, display_columns=50, exact_limit=500, delay_window=500)


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    rig = resolve_rig("planar_3rpr_paper")
    folder = tmp_path_factory.mktemp("long")
    out = {}
    for minutes in (0.04, 0.16):
        path = folder / f"{minutes:g}.mcap"
        out[minutes] = (path, make_recording(rig, minutes, 500.0, path))
    return out


def _peak(path, out):
    tracemalloc.start()
    try:
        result = replay_session(path, stream=True, stream_settings=SETTINGS, out_dir=out)
        return tracemalloc.get_traced_memory()[1], result
    finally:
        tracemalloc.stop()


def test_peak_memory_of_a_four_times_longer_recording_stays_within_1_3x(recordings, tmp_path):
    (short, n_short), (long, n_long) = recordings[0.04], recordings[0.16]
    assert n_long >= 4 * n_short - 10
    replay_session(short, stream=True, stream_settings=SETTINGS, out_dir=tmp_path / "w")  # imports: not measured
    peak_short, _ = _peak(short, tmp_path / "a")
    peak_long, result = _peak(long, tmp_path / "b")
    assert result.session.metrics["sampling"]["samples"] == n_long
    assert result.session.metrics["source"]["statistics"]["percentiles"] == "kll"
    assert peak_long < 1.3 * peak_short, (peak_short, peak_long)


def _rss_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


@pytest.mark.skipif(not sys.platform.startswith("linux") or not release_free_heap(),
                    reason="glibc's malloc_trim and /proc/self/statm")
def test_freed_blocks_pinned_by_survivors_are_returned_to_the_system():
    """The growth the whole-process benchmark saw: a block's malloc'd objects (bytes above
    Python's 512 B small-object limit, like the overlay's message texts) freed while every 32nd
    lives on stay resident (glibc returns only its heap's top); release_free_heap gives the
    pages between the survivors back."""
    release_free_heap()
    block = [bytes(2000) + bytes([i & 0xFF]) for i in range(24_000)]  # ~46 MiB, one heap region
    survivors = block[::32]
    freed_mib = 2001 * (len(block) - len(survivors)) / 2**20
    del block
    before = _rss_mib()
    release_free_heap()
    after = _rss_mib()
    assert before - after > 0.5 * freed_mib, (before, after, freed_mib)
    assert len(survivors) == 750


def test_the_streamed_replay_releases_the_heap_after_every_block(recordings, tmp_path, monkeypatch):
    calls, blocks = [], []
    evaluate = replay_stream.StreamingReplay._evaluate
    monkeypatch.setattr(replay_stream, "release_free_heap", lambda: calls.append(len(blocks)) or True)
    monkeypatch.setattr(replay_stream.StreamingReplay, "_evaluate",
                        lambda self, samples: (blocks.append(samples.t_us.size), evaluate(self, samples))[1])
    path, n = recordings[0.04]
    result = replay_session(path, stream=True, stream_settings=SETTINGS, out_dir=tmp_path / "o")
    assert result.session.metrics["sampling"]["samples"] == n == sum(blocks)
    assert len(blocks) >= 2
    assert calls == list(range(1, len(blocks) + 1))  # once after each block, none before the first


@pytest.mark.parametrize("out", [True, False])
def test_the_log_times_kept_are_a_few_blocks_with_or_without_outputs(recordings, tmp_path, monkeypatch, out):
    """hil report replays without outputs: the /device/sample times, pruned only as the overlay
    is written, were kept for every sample of the recording (150 MiB an hour at 500 Hz)."""
    seen = []
    finish = replay_stream.StreamingReplay._finish
    monkeypatch.setattr(replay_stream.StreamingReplay, "_finish",
                        lambda self: (seen.append(len(self.log_times)), finish(self))[1])
    path, n = recordings[0.16]
    replay_session(path, stream=True, stream_settings=SETTINGS, out_dir=tmp_path / "o" if out else None)
    assert seen and seen[0] < n // 4, (seen, n)
