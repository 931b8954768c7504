"""Summary statistics of an error series (the STATS object of metrics.json).

The box of the paper's boxplots (Figs. 6 and 9) spans p25-p75 and its whiskers span the
middle 99.3 % of the errors, i.e. the 0.35th to the 99.65th percentile.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from hil.core.kinematics.interface import wrap_deg  # noqa: F401 - hil.core.evaluation.wrap_deg is the bench's one wrap

# Whisker percentiles: the middle 99.3 % of the paper's boxplots.
WHISKER_LOW_PCT = 0.35
WHISKER_HIGH_PCT = 99.65


@dataclass(frozen=True)
class Stats:
    """Statistics of the finite values of an error series; all None when there are none."""

    median: float | None
    p25: float | None
    p75: float | None
    p0_35: float | None
    p99_65: float | None
    rmse: float | None
    max_abs: float | None
    variance: float | None
    n: int

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "Stats":
        return cls(**{name: data[name] for name in cls.__dataclass_fields__})


def compute_stats(errors) -> Stats:
    """STATS of an error array; NaN and inf (samples without ground truth) are skipped.

    The variance is the population variance (ddof=0) about the mean, as reported in the
    paper's Section 3.2; percentiles use linear interpolation between order statistics.
    """
    values = np.asarray(errors, dtype=float).ravel()
    values = values[np.isfinite(values)]
    n = int(values.size)
    if n == 0:
        return Stats(None, None, None, None, None, None, None, None, 0)
    p0_35, p25, median, p75, p99_65 = np.percentile(
        values, [WHISKER_LOW_PCT, 25.0, 50.0, 75.0, WHISKER_HIGH_PCT]
    )
    return Stats(
        median=float(median),
        p25=float(p25),
        p75=float(p75),
        p0_35=float(p0_35),
        p99_65=float(p99_65),
        rmse=float(math.sqrt(np.mean(values * values))),
        max_abs=float(np.max(np.abs(values))),
        variance=float(np.var(values)),
        n=n,
    )
