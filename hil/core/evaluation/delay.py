"""Time delay of an estimate behind its reference, by cross-correlation.

Filtering always delays (the paper's Section 3.2: one sample for the complementary
filter, 2.5 samples for the Kalman filter). The delay is the lag that maximises the
normalised cross-correlation of estimate and reference, refined to a fraction of a
sample by fitting a parabola through the peak and its two neighbours.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from vision.peaks import peak_offset  # one parabola refinement, for delays and for clock offsets


@dataclass(frozen=True)
class Delay:
    """Delay of the estimate behind the reference: positive means the estimate lags."""

    samples: float | None
    ms: float | None

    def to_dict(self) -> dict:
        return asdict(self)


def _lag_correlation(estimate: np.ndarray, reference: np.ndarray, lag: int) -> float:
    # Pairs estimate[n] with reference[n - lag]: a lagging estimate peaks at lag > 0.
    if lag >= 0:
        a, b = estimate[lag:], reference[: reference.size - lag]
    else:
        a, b = estimate[: estimate.size + lag], reference[-lag:]
    keep = np.isfinite(a) & np.isfinite(b)
    if keep.sum() < 3:
        return float("nan")
    a = a[keep] - a[keep].mean()
    b = b[keep] - b[keep].mean()
    denom = np.sqrt(np.dot(a, a) * np.dot(b, b))
    return float(np.dot(a, b) / denom) if denom > 0 else float("nan")


def estimate_delay(estimate, reference, period_s: float, max_lag_samples: int = 20) -> Delay:
    """Delay of `estimate` behind `reference`, both sampled at the same instants.

    Each lag's correlation is the Pearson coefficient over the overlapping finite pairs,
    so samples missing from either series and the shrinking overlap do not bias the peak.
    Returns Delay(None, None) when the series are constant or too short.
    """
    est = np.asarray(estimate, dtype=float).ravel()
    ref = np.asarray(reference, dtype=float).ravel()
    if est.shape != ref.shape:
        raise ValueError(f"estimate has {est.size} samples, reference {ref.size}")
    max_lag = int(min(max_lag_samples, max(est.size // 4, 1)))
    lags = np.arange(-max_lag, max_lag + 1)
    corr = np.array([_lag_correlation(est, ref, int(lag)) for lag in lags])
    if not np.isfinite(corr).any():
        return Delay(None, None)
    best = int(np.nanargmax(corr))
    samples = float(lags[best] + peak_offset(corr, best))
    return Delay(samples=samples, ms=samples * period_s * 1000.0)
