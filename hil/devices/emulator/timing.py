"""Device timing: when each sample starts, how long the selected work mode takes, overruns.

Pure and stepped by the caller (no clocks): `SampleScheduler.next_sample()` returns the device
time of the next sample and whether the previous loop overran, as the firmware's timer-driven
loop would. The loop body costs `work_cost_us(mode)`; when that exceeds the period the next
sample starts as soon as the work is done (the grid slip a timer-polling loop shows), and the
overrun is counted and flagged in SAMPLE.state's OVERRUN bit.

Work modes are the rows of the paper's Table 2. The emulated device is, by default,
`DEFAULT_SPEEDUP` times faster than the paper's Arduino Mega in every row, i.e. each mode costs
the paper's mean period divided by that factor (its measured rates: 399.71 Hz for row 1 ...).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hil.core.table2 import DEFAULT_WORK_MODE, PAPER_RATE_HZ, WORK_MODES  # noqa: F401 - the emulator's names for them

DEFAULT_SPEEDUP = 20.0


def work_cost_us(mode: int, speedup: float = DEFAULT_SPEEDUP) -> float:
    """Loop cost of a work mode on the emulated device, in µs."""
    if mode not in PAPER_RATE_HZ:
        raise ValueError(f"work mode {mode:#x} is not a row of Table 2")
    if speedup <= 0:
        raise ValueError(f"device speedup must be positive, got {speedup}")
    return 1e6 / PAPER_RATE_HZ[mode] / speedup


@dataclass
class SampleScheduler:
    """Sample start times on a `period_us` grid with Gaussian jitter, slipping on overrun."""

    period_us: int
    cost_us: float
    jitter_us: float
    rng: np.random.Generator
    start_us: float = 0.0
    overruns: int = 0

    def __post_init__(self) -> None:
        self._grid_us = float(self.start_us)
        self._busy_until_us = float(self.start_us)
        self._first = True
        self._jitter: list[float] = []

    def _draw_jitter(self) -> float:
        # drawn in batches: one generator call per 256 draws instead of one per draw
        if not self._jitter:
            self._jitter = np.abs(self.rng.normal(0.0, self.jitter_us, 256)).tolist()
        return self._jitter.pop()

    def next_sample(self) -> tuple[float, bool]:
        """(device time of the next sample start in µs, previous period overran)."""
        if self._first:
            self._first = False
            t = self._grid_us
        else:
            self._grid_us += self.period_us
            t = self._grid_us
        overran = self._busy_until_us > t
        if overran:
            self.overruns += 1
            t = self._busy_until_us
            self._grid_us = t  # the timer is re-armed from now, as a polling loop does
        cost = self.cost_us
        if self.jitter_us > 0:
            t += self._draw_jitter()
            cost += self._draw_jitter()
        self._busy_until_us = t + cost
        return t, overran

    def block_until(self, t_us: float) -> None:
        """The loop cannot run before t_us (a stall); the next sample reports an overrun."""
        self._busy_until_us = max(self._busy_until_us, float(t_us))

    def peek_us(self) -> float:
        """Earliest time the next sample can start (for the caller's pacing)."""
        return max(self._grid_us + (0 if self._first else self.period_us), self._busy_until_us)
