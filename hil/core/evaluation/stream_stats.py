"""The STATS of an error series that arrives in blocks, in bounded memory.

Up to ``EXACT_LIMIT`` finite values the values themselves are kept and the result is
`compute_stats` of all of them, in arrival order: bit for bit what one pass over the whole
series gives (every recording up to 100,000 samples: 8 min at 200 Hz, 3 min at 500 Hz).

Beyond it the values are dropped and the series is summarised by
- n, the mean and the sum of squared deviations, merged block by block (Chan et al.'s
  parallel update), for the variance and, with the sum of squares, the RMSE: exact up to
  rounding;
- the maximum |error|: exact;
- the percentiles (median, quartiles, whiskers) from a KLL quantile sketch (Karnin, Lang and
  Liberty 2016; Apache DataSketches' ``kll_doubles_sketch``) with ``SKETCH_K`` = 400: a few
  thousand doubles whatever the length. Its documented error bound is in rank:
  ``RANK_ERROR`` = 0.68 % (99 % confidence), i.e. the value reported as the q-th quantile lies
  between the true (q − 0.0068)-th and (q + 0.0068)-th quantiles. The result says it is
  approximate (``quantiles`` = "kll").
"""

from __future__ import annotations

import math

import numpy as np

from hil.core.evaluation.stats import WHISKER_HIGH_PCT, WHISKER_LOW_PCT, Stats, compute_stats

EXACT_LIMIT = 100_000
SKETCH_K = 400
_QUANTILES = (WHISKER_LOW_PCT / 100, 0.25, 0.5, 0.75, WHISKER_HIGH_PCT / 100)


def _kll():
    from datasketches import kll_doubles_sketch  # compiled extension: only long recordings load it

    return kll_doubles_sketch


def rank_error(k: int = SKETCH_K) -> float:
    """The sketch's normalised rank error (99 % confidence) for a single quantile."""
    return float(_kll().get_normalized_rank_error(k, False))


class StatsAccumulator:
    """`add` blocks of errors (NaN / inf skipped, as compute_stats does); `result` the STATS."""

    __slots__ = ("exact_limit", "_blocks", "_n", "_mean", "_m2", "_sumsq", "_max_abs", "_sketch")

    def __init__(self, exact_limit: int = EXACT_LIMIT):
        self.exact_limit = int(exact_limit)
        self._blocks: list[np.ndarray] | None = []
        self._n = 0
        self._mean = 0.0
        self._m2 = 0.0
        self._sumsq = 0.0
        self._max_abs = 0.0
        self._sketch = None

    @property
    def exact(self) -> bool:
        return self._blocks is not None

    @property
    def n(self) -> int:
        return self._n

    def add(self, errors) -> None:
        values = np.asarray(errors, dtype=float).ravel()
        values = values[np.isfinite(values)]
        if values.size == 0:
            return
        if self._blocks is not None:
            # exact: the kept values are the statistics; the moments are merged only once they go
            self._blocks.append(values)
            self._n += values.size
            if self._n <= self.exact_limit:
                return
            self._sketch = _kll()(SKETCH_K)
            kept, self._n = self._blocks, 0
            for block in kept:
                self._moments(block)
                self._sketch.update(block)
            self._blocks = None
            return
        self._moments(values)
        self._sketch.update(values)

    def _moments(self, values: np.ndarray) -> None:
        n_b = values.size
        mean_b = float(np.mean(values))
        m2_b = float(np.sum((values - mean_b) ** 2))
        n = self._n + n_b
        delta = mean_b - self._mean
        # Chan, Golub and LeVeque's pairwise update of the mean and the squared deviations
        self._mean += delta * n_b / n
        self._m2 += m2_b + delta * delta * self._n * n_b / n
        # einsum, not np.dot: a BLAS dot of a block costs 70 times more on a busy machine (its
        # threads wait for a core), and this runs for every error series of every block
        self._sumsq += float(np.einsum("i,i->", values, values))
        self._max_abs = max(self._max_abs, float(np.max(np.abs(values))))
        self._n = n

    def result(self) -> Stats:
        if self._blocks is not None:
            return compute_stats(np.concatenate(self._blocks) if self._blocks else np.empty(0))
        p0_35, p25, median, p75, p99_65 = (float(v) for v in self._sketch.get_quantiles(list(_QUANTILES)))
        return Stats(median=median, p25=p25, p75=p75, p0_35=p0_35, p99_65=p99_65,
                     rmse=math.sqrt(self._sumsq / self._n), max_abs=self._max_abs,
                     variance=self._m2 / self._n, n=self._n)
