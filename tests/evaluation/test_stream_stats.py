"""Statistics accumulated block by block: exact (bit for bit `compute_stats`) up to the limit,
then within the KLL sketch's documented rank error, in memory that does not grow."""

import numpy as np
import pytest

from hil.core.evaluation.stats import compute_stats
from hil.core.evaluation.stream_stats import SKETCH_K, StatsAccumulator, rank_error

QUANTILES = {"p0_35": 0.0035, "p25": 0.25, "median": 0.5, "p75": 0.75, "p99_65": 0.9965}


def _blocks(values, sizes):
    out, a = [], 0
    for n in sizes:
        out.append(values[a:a + n])
        a += n
    return out


def test_below_the_limit_the_blocks_give_exactly_the_one_pass_statistics():
    rng = np.random.default_rng(1)
    values = rng.standard_t(3, 5000)
    values[rng.integers(0, 5000, 40)] = np.nan  # samples without ground truth
    acc = StatsAccumulator()
    for block in _blocks(values, [1, 999, 2500, 1500]):
        acc.add(block)
    assert acc.exact and acc.result() == compute_stats(values)


def test_an_empty_series_is_none_as_one_pass():
    acc = StatsAccumulator()
    acc.add(np.array([np.nan, np.inf]))
    assert acc.result() == compute_stats(np.array([]))


def test_beyond_the_limit_percentiles_are_within_the_sketch_rank_error_and_moments_exact():
    rng = np.random.default_rng(2)
    n = 400_000
    # a skewed, heavy-tailed error with a drift: what an hour of a real estimator looks like
    values = rng.lognormal(0.0, 1.0, n) - 1.5 + np.linspace(0, 2, n)
    acc = StatsAccumulator(exact_limit=20_000)
    for block in np.array_split(values, 37):
        acc.add(block)
    assert not acc.exact
    got, ref = acc.result(), compute_stats(values)
    bound = rank_error(SKETCH_K)
    assert 0.005 < bound < 0.01  # the documented 0.68 %
    ordered = np.sort(values)
    for name, q in QUANTILES.items():
        rank = np.searchsorted(ordered, getattr(got, name), side="right") / n
        assert abs(rank - q) <= bound, (name, rank, q)
    assert got.n == ref.n
    assert got.max_abs == ref.max_abs
    assert got.rmse == pytest.approx(ref.rmse, rel=1e-12)
    assert got.variance == pytest.approx(ref.variance, rel=1e-10)


def test_memory_stays_bounded_beyond_the_limit():
    acc = StatsAccumulator(exact_limit=1000)
    rng = np.random.default_rng(3)
    sizes = []
    for _ in range(200):
        acc.add(rng.normal(size=5000))
        sizes.append(len(acc._sketch.serialize()))
    # a KLL sketch grows with log(n/k) only: 1M values in a few thousand doubles
    assert acc._blocks is None and max(sizes) < 16 * 8 * SKETCH_K
    assert sizes[-1] < 1.5 * sizes[20]
