"""Display decimation keeps every pixel column's extremes of every series: no peak is hidden."""

import numpy as np

from hil.core.evaluation.decimate import display_columns, envelope_rows


def test_the_kept_rows_give_each_column_the_same_min_and_max_of_every_series():
    rng = np.random.default_rng(4)
    n, k, columns = 200_000, 5, 300
    t = np.sort(rng.uniform(0, 100.0, n))
    series = np.cumsum(rng.normal(size=(n, k)), axis=0)
    spikes = rng.integers(0, n, 25)
    series[spikes, rng.integers(0, k, 25)] += 1e3  # single-sample peaks
    series[rng.integers(0, n, 500), 2] = np.nan
    col = display_columns(t, 100.0, columns)
    rows = envelope_rows(col, series)
    assert rows.size < 2 * k * columns + columns
    for c in range(columns):
        everything = series[col == c]
        kept = series[rows][col[rows] == c]
        assert np.array_equal(np.nanmin(everything, axis=0), np.nanmin(kept, axis=0))
        assert np.array_equal(np.nanmax(everything, axis=0), np.nanmax(kept, axis=0))
    assert set(spikes) <= set(rows.tolist())


def test_columns_span_the_session_and_clip_at_its_end():
    col = display_columns(np.array([0.0, 4.99, 5.0, 10.0, 12.0]), 10.0, 10)
    assert col.tolist() == [0, 4, 5, 9, 9]
