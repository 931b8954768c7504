"""Where NR was lost (issue 15, item 8): on a 3-RPR trajectory whose NR track is put, for known
stretches, in another real assembly mode of the same lengths (from the sextic) or marked
unconverged, the per-sample status, the counts and the time ranges recover those stretches
although forward_all is solved at only a few samples."""

import numpy as np
import pytest

from hil.core.evaluation.nr_track import (NR_NO_TRUTH, NR_NOT_CONVERGED, NR_OK, NR_WRONG_MODE, nr_status,
                                          nr_status_metrics, nr_status_note, time_ranges)
from hil.core.rig import resolve_rig

PERIOD_S = 1 / 57.85


@pytest.fixture(scope="module")
def track():
    mech = resolve_rig("planar_3rpr_paper").mechanism
    n = 240
    t = np.arange(n) * PERIOD_S
    truth = np.column_stack([212 + 8 * np.sin(0.8 * t), 152 + 5 * np.sin(1.3 * t), np.radians(28 + 6 * np.sin(0.5 * t))])
    lengths = mech.inverse(truth).actuators
    nr = truth.copy()
    wrong = np.arange(100, 160)  # NR jumps to the other mode of the same lengths and follows it
    for i in wrong:
        modes = mech.forward_all(lengths[i]).pose
        far = np.argmax(np.linalg.norm(modes[:, :2] - truth[i, :2], axis=1))
        nr[i] = modes[far]
    assert np.min(np.linalg.norm(nr[wrong, :2] - truth[wrong, :2], axis=1)) > 20  # really another mode
    converged = np.ones(n, dtype=bool)
    converged[200:205] = False
    return mech, t, lengths, nr, truth, converged, wrong


def test_wrong_mode_and_unconverged_stretches_are_found_with_sparse_checks(track):
    mech, t, lengths, nr, truth, converged, wrong = track
    status, checked = nr_status(mech, t, lengths, nr, truth, converged, check_interval_s=50 * PERIOD_S)
    expected = np.full(len(t), NR_OK)
    expected[wrong] = NR_WRONG_MODE
    expected[200:205] = NR_NOT_CONVERGED
    np.testing.assert_array_equal(status, expected)
    assert checked.sum() < 12  # the jumps and one check per 50 samples' time: a handful of forward_all solves
    m = nr_status_metrics(t, status, checked)
    assert m["wrong_mode"]["samples"] == 60 and m["not_converged"]["samples"] == 5
    assert m["wrong_mode"]["ranges_s"] == [[pytest.approx(t[100]), pytest.approx(t[159])]]
    assert m["not_converged"]["ranges_s"] == [[pytest.approx(t[200]), pytest.approx(t[204])]]
    note = nr_status_note(m)
    assert note.startswith(f"NR over {len(t)} samples: did not converge in 5 (")
    assert "; in a wrong assembly mode in 60 (" in note
    assert f"{t[100]:.2f}–{t[159]:.2f} s" in note


def test_a_track_in_the_true_mode_is_all_ok_and_samples_without_truth_are_unjudged(track):
    mech, t, lengths, _, truth, _, _ = track
    noisy = truth + np.array([1.5, -1.0, np.radians(0.8)])  # sensor errors, same mode
    no_truth = truth.copy()
    no_truth[:20] = np.nan
    status, _ = nr_status(mech, t, lengths, noisy, no_truth, np.ones(len(t), dtype=bool), check_interval_s=30 * PERIOD_S)
    assert np.all(status[:20] == NR_NO_TRUTH) and np.all(status[20:] == NR_OK)


def test_time_ranges_are_the_first_and_last_time_of_each_run():
    t = np.arange(10) * 0.5
    assert time_ranges(t, [0, 1, 1, 0, 0, 1, 0, 0, 1, 1]) == [[0.5, 1.0], [2.5, 2.5], [4.0, 4.5]]
    assert time_ranges(t, np.zeros(10, dtype=bool)) == []
