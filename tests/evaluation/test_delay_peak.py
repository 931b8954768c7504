"""The sub-sample peak refinement of the camera clock alignment (vision.peaks)."""

import numpy as np

from vision.peaks import peak_offset


def test_peak_offset_finds_the_vertex_of_a_sampled_parabola():
    true_vertex = 4.3
    x = np.arange(10.0)
    scores = 1.0 - 0.1 * (x - true_vertex) ** 2
    k = int(np.argmax(scores))
    assert abs(k + peak_offset(scores, k) - true_vertex) < 1e-12


def test_peak_offset_is_zero_at_the_ends_beside_missing_neighbours_and_on_flat_runs():
    scores = np.array([0.1, 0.5, 0.9])
    assert peak_offset(scores, 2) == 0.0
    assert peak_offset(np.array([-np.inf, 0.9, 0.3]), 1) == 0.0
    assert peak_offset(np.array([0.5, 0.5, 0.5]), 1) == 0.0
