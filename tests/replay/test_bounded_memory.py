"""A streamed replay's memory does not grow with the recording: the peak of Python and numpy
allocations (tracemalloc) replaying a recording four times longer stays within 1.3× (the
issue's figure for 60 against 1 minute, measured as whole processes by `hil perf longreplay`).
Small blocks, overlap, exact limit and display width make the blocks' share visible in a test
of a few thousand samples."""

import tracemalloc

import pytest

from hil.core.rig import resolve_rig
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
