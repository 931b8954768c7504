"""NR's status scanned block by block (issue 15, item 8): `nr_status_step` over any cut of a
recording, with the state each block leaves, gives the codes and checks of one pass, and
`NrStatusCounts` the metrics.json section `nr_status_metrics` gives over the whole; a track that
jumps between assembly modes at every sample spends at most MAX_CHECKS_PER_WINDOW forward_all
solves per window and says which samples its budget left unchecked."""

import math

import numpy as np
import pytest

from hil.core.evaluation.nr_track import (MAX_CHECKS_PER_WINDOW, NR_NO_TRUTH, NR_NOT_CONVERGED, NR_OK,
                                          NR_UNCHECKED, NR_WRONG_MODE, WINDOW_S, NrStatusCounts, nr_status,
                                          nr_status_metrics, nr_status_note, nr_status_step)
from hil.core.rig import resolve_rig


def _trajectory(n, period_s):
    t = np.arange(n) * period_s
    truth = np.column_stack([212 + 8 * np.sin(0.8 * t), 152 + 5 * np.sin(1.3 * t), np.radians(28 + 6 * np.sin(0.5 * t))])
    return t, truth


def _other_mode(mech, lengths, truth):
    modes = mech.forward_all(lengths).pose
    return modes[np.argmax(np.linalg.norm(modes[:, :2] - truth[:2], axis=1))]


@pytest.fixture(scope="module")
def track():
    """300 samples at 57.85 Hz: a wrong-mode stretch (jumps in and out), unconverged samples
    inside it and outside, a stretch without truth."""
    mech = resolve_rig("planar_3rpr_paper").mechanism
    t, truth = _trajectory(300, 1 / 57.85)
    lengths = mech.inverse(truth).actuators
    nr = truth + np.array([0.3, -0.2, 0.002])
    for i in range(90, 170):
        nr[i] = _other_mode(mech, lengths[i], truth[i])
    converged = np.ones(300, dtype=bool)
    converged[[40, 41, 120, 230]] = False
    nr[~converged] = np.nan
    truth = truth.copy()
    truth[250:262] = np.nan
    return mech, t, lengths, nr, truth, converged


def _blockwise(mech, t, lengths, nr, truth, converged, cuts):
    state, codes, checks, counts = None, [], [], NrStatusCounts()
    edges = [0, *cuts, len(t)]
    for a, b in zip(edges[:-1], edges[1:]):
        s, c, state = nr_status_step(mech, t[a:b], lengths[a:b], nr[a:b], truth[a:b], converged[a:b], state)
        codes.append(s)
        checks.append(c)
        counts.add(t[a:b], s, c)
    return np.concatenate(codes), np.concatenate(checks), counts.section()


@pytest.mark.parametrize("cuts", [[1], [90, 91, 120, 121, 170], [37, 64, 128, 200, 255, 299], list(range(7, 300, 7))])
def test_any_cut_gives_the_codes_checks_and_section_of_one_pass(track, cuts):
    mech, t, lengths, nr, truth, converged = track
    whole, checked = nr_status(mech, t, lengths, nr, truth, converged)
    expected = np.full(300, NR_OK)
    expected[90:170] = NR_WRONG_MODE
    expected[~converged] = NR_NOT_CONVERGED
    expected[250:262] = NR_NO_TRUTH
    np.testing.assert_array_equal(whole, expected)
    codes, checks, section = _blockwise(mech, t, lengths, nr, truth, converged, cuts)
    np.testing.assert_array_equal(codes, whole)
    np.testing.assert_array_equal(checks, checked)
    assert section == nr_status_metrics(t, whole, checked)
    # the wrong stretch is one range, whatever the cuts inside it
    assert section["wrong_mode"]["ranges_s"] == [[t[90], t[119]], [t[121], t[169]]]


def test_a_track_jumping_at_every_sample_keeps_to_its_budget_and_flags_the_rest():
    mech = resolve_rig("planar_3rpr_paper").mechanism
    t, truth = _trajectory(240, 0.1)  # 24 s: three budget windows
    lengths = mech.inverse(truth).actuators
    nr = truth.copy()
    odd = np.arange(1, 240, 2)
    for i in odd:
        nr[i] = _other_mode(mech, lengths[i], truth[i])
    status, checked = nr_status(mech, t, lengths, nr, truth, np.ones(240, dtype=bool))
    window = np.floor(t / WINDOW_S).astype(int)
    per_window = np.bincount(window[checked])
    assert np.all(per_window == MAX_CHECKS_PER_WINDOW)
    truly = np.where(np.isin(np.arange(240), odd), NR_WRONG_MODE, NR_OK)
    np.testing.assert_array_equal(status[checked], truly[checked])  # every check sees the mode NR is in
    np.testing.assert_array_equal(status[~checked], NR_UNCHECKED)  # every later jump: no verdict
    section = nr_status_metrics(t, status, checked)
    assert section["unchecked"]["samples"] == 240 - 3 * MAX_CHECKS_PER_WINDOW
    assert f"; {240 - 3 * MAX_CHECKS_PER_WINDOW} after a jump left unchecked" in nr_status_note(section)
    codes, checks, blocks = _blockwise(mech, t, lengths, nr, truth, np.ones(240, dtype=bool), [5, 99, 100, 150])
    np.testing.assert_array_equal(codes, status)
    assert blocks == section


def test_a_track_that_never_jumps_is_checked_once_per_interval(track):
    mech, t, lengths, _, truth, _ = track
    nr = truth + np.array([0.3, -0.2, 0.002])
    nr[250:262] = truth[250:262] = truth[249]  # finite everywhere: one unbroken track
    status, checked = nr_status(mech, t, lengths, nr, truth, np.ones(300, dtype=bool), check_interval_s=1.0)
    assert np.all(status == NR_OK)
    assert checked.sum() == math.ceil(t[-1] / 1.0)  # t = 0, 1, 2, ... s (first sample at or after each)
