import numpy as np
import pytest

from hil.core.evaluation import sampling_stats
from hil.core.evaluation.sampling import lost_samples_before, unwrap_seq


def test_rate_is_inverse_mean_period_over_1000_samples():
    rng = np.random.default_rng(2)
    period_us = 17286.0  # Table 2 row 4: 57.85 Hz
    t = np.cumsum(rng.normal(period_us, 300.0, 2500)).astype(np.int64)
    s = sampling_stats(t)
    expected = (t[1000] - t[0]) / 1000
    assert s.window == 1000
    assert s.mean_period_us == pytest.approx(expected)
    assert s.rate_hz == pytest.approx(1e6 / expected)
    assert s.samples == 2500 and s.lost == 0 and s.crc_errors == 0


def test_lost_samples_do_not_shorten_the_period():
    period_us = 2502
    k = np.arange(1200)
    keep = np.ones(k.size, bool)
    keep[[10, 11, 12, 600, 1100]] = False
    t = k[keep] * period_us
    lost_before = np.zeros(keep.sum(), dtype=int)
    lost_before[10] = 3  # the received sample after the run 10-12
    lost_before[600 - 3] = 1
    lost_before[1100 - 4] = 1
    s = sampling_stats(t, lost_before, crc_errors=4)
    assert s.lost == 5 and s.samples == keep.sum() and s.crc_errors == 4
    assert s.mean_period_us == pytest.approx(period_us)
    assert s.window == 1000


def test_lost_samples_from_sequence_gaps_without_truth_frames():
    seq = np.arange(65530, 65530 + 40) % 65536
    keep = np.ones(40, bool)
    keep[[3, 4, 20]] = False  # 20 is after the wrap
    lost = lost_samples_before(seq[keep], np.ones(keep.sum(), bool))
    assert lost.sum() == 3
    assert lost[3] == 2 and lost[18] == 1


def test_lost_samples_when_each_sample_is_followed_by_its_truth_frame():
    # frames S T S T ... with an ACK (A) between two pairs; seq numbers count every frame
    kinds = []
    for k in range(12):
        kinds += ["S", "T"] + (["A"] if k == 4 else [])
    kinds = np.array(kinds)
    seq = np.arange(kinds.size)
    # lose: S of pair 1 (seq 2) alone; T of pair 2 (5) alone; the ACK (10) alone;
    # the whole pair 6 (13, 14); T of pair 8 (18) with S of pair 9 (19)
    lost_frames = {2, 5, 10, 13, 14, 18, 19}
    keep = np.array([s not in lost_frames for s in seq])
    lost = lost_samples_before(seq[keep], kinds[keep] == "S", kinds[keep] == "T")
    assert lost.sum() == 3  # samples of pairs 1, 6 and 9; truth frames and the ACK are no samples
    per_sample = dict(zip(seq[keep][kinds[keep] == "S"].tolist(), lost.tolist()))
    assert per_sample[4] == 1  # after the lost S of pair 1 (its T arrived)
    assert per_sample[15] == 1  # pair 7, after the lost pair 6
    assert per_sample[11] == 0  # after the lost ACK
    assert per_sample[21] == 1  # pair 10, after the lost S of pair 9


def test_unwrap_seq_is_monotonic_across_wrap():
    assert list(unwrap_seq([65534, 65535, 0, 1, 3])) == [65534, 65535, 65536, 65537, 65539]


def test_short_session_has_no_rate():
    s = sampling_stats([5])
    assert s.rate_hz is None and s.samples == 1


def test_sample_times_tell_a_lost_ack_from_a_lost_sample():
    # S S A S S S with the ACK (seq 2) and the sample seq 4 lost; no truth frames
    seq = np.array([0, 1, 3, 5])
    is_sample = np.array([True, True, True, True])
    period = 17286
    t = np.array([0, 1, 2, 4]) * period  # the sample after seq 3 came two periods later
    by_seq = lost_samples_before(seq, is_sample)
    assert by_seq.tolist() == [0, 0, 1, 1]  # sequence numbers alone cannot tell the ACK
    assert lost_samples_before(seq, is_sample, sample_t_us=t).tolist() == [0, 0, 0, 1]


def test_every_other_sample_lost_is_counted_with_the_configured_period():
    # An emulator stream, SAMPLE then SIM_TRUTH, 10 ms apart; every other pair's SAMPLE lost.
    n = 200
    seq = np.arange(2 * n)
    is_sample = seq % 2 == 0
    t_all = (seq // 2) * 10_000
    keep = ~(is_sample & ((seq // 2) % 2 == 1))
    frame_seq, kinds, truth = seq[keep], is_sample[keep], ~is_sample[keep]
    t_samples = t_all[keep][kinds[: keep.sum()]]
    lost = lost_samples_before(frame_seq, kinds, truth, t_samples, period_us=10_000)
    assert int(lost.sum()) == n // 2 - 1  # every lost one between two received ones
    stats = sampling_stats(t_samples, lost)
    assert stats.lost == n // 2 - 1 and stats.mean_period_us == pytest.approx(10_000)
    # the median gap alone (two periods) cannot tell this stream from one at half the rate
    assert int(lost_samples_before(frame_seq, kinds, truth, t_samples).sum()) == 0
