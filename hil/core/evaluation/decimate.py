"""Decimation for display of long sessions: min/max envelopes per pixel column.

A time series of a million samples drawn into a thousand pixel columns shows, in each column,
the span from its lowest to its highest value. Keeping, in each column, the samples that hold
the minimum or the maximum of any plotted series therefore draws exactly the same envelope
(a line through a column's kept rows reaches that column's extremes of every series and never
goes beyond them), so no peak is hidden, with at most 2 × n_series rows per column.
"""

from __future__ import annotations

import numpy as np


def display_columns(t_s: np.ndarray, duration_s: float, columns: int) -> np.ndarray:
    """The pixel column (0 .. columns − 1) of each instant of a session `duration_s` long."""
    scale = columns / duration_s if duration_s > 0 else 0.0
    return np.clip(np.floor(np.asarray(t_s, dtype=float) * scale), 0, columns - 1).astype(np.int64)


def envelope_rows(column: np.ndarray, series: np.ndarray) -> np.ndarray:
    """Sorted row indices holding, in each pixel column, each series' minimum and maximum.

    `column` (N,) non-decreasing pixel columns; `series` (N, K) values (NaN ignored; a column
    where a series is all NaN keeps nothing for it)."""
    values = np.asarray(series, dtype=float).reshape(len(column), -1)
    n = len(column)
    if n == 0:
        return np.empty(0, dtype=np.int64)
    bounds = np.flatnonzero(np.diff(column)) + 1
    starts = np.concatenate([[0], bounds])
    stops = np.concatenate([bounds, [n]])
    finite = np.isfinite(values)
    lo = np.where(finite, values, np.inf)
    hi = np.where(finite, values, -np.inf)
    keep = []
    for a, b in zip(starts.tolist(), stops.tolist()):
        seg = finite[a:b].any(axis=0)
        keep.append(a + np.argmin(lo[a:b], axis=0)[seg])
        keep.append(a + np.argmax(hi[a:b], axis=0)[seg])
        keep.append(np.array([a], dtype=np.int64))  # the column's time, where every series is NaN
    return np.unique(np.concatenate(keep))
