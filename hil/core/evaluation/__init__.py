"""Evaluation core: error computation, statistics, delay and sampling metrics.

Pure functions over numpy arrays (no I/O, no clocks); `hil.host.replay` feeds them and
`hil.report` renders what they return. The metrics.json layout is documented in
docs/metrics.md.
"""

from hil.core.evaluation.stats import Stats, compute_stats, wrap_deg
from hil.core.evaluation.delay import Delay, estimate_delay
from hil.core.evaluation.sampling import SamplingStats, sampling_stats

__all__ = [
    "Stats",
    "compute_stats",
    "wrap_deg",
    "Delay",
    "estimate_delay",
    "SamplingStats",
    "sampling_stats",
]
