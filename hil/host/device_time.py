"""Device time: the u32 µs counter of SAMPLE (wrapping every 71.6 minutes) unwrapped to int64 µs.

One rule, in two forms that give the same numbers (tests/harness/test_device_time.py): a step
between consecutive timestamps is taken modulo 2^32, and a step of half the range or more is a
backward step (a device clock never jumps 36 minutes forward between two samples; a reboot or a
reordered frame may step back a little).
"""

from __future__ import annotations

import numpy as np

_RANGE = 1 << 32
_HALF = 1 << 31


def unwrap_u32(t_us) -> np.ndarray:
    """The reference: a whole stream of u32 timestamps → int64 µs (the first one is kept as is)."""
    t = np.asarray(t_us, dtype=np.int64).ravel()
    if t.size == 0:
        return t
    steps = np.diff(t) % _RANGE
    steps = np.where(steps >= _HALF, steps - _RANGE, steps)
    return np.concatenate([[t[0]], t[0] + np.cumsum(steps)])


class U32Unwrap:
    """The streaming form of `unwrap_u32`, one timestamp at a time in plain ints (the live session)."""

    def __init__(self) -> None:
        self._last_raw: int | None = None
        self._last = 0

    def __call__(self, raw: int) -> int:
        if self._last_raw is None:
            self._last = int(raw)
        else:
            step = (int(raw) - self._last_raw) % _RANGE
            self._last += step - _RANGE if step >= _HALF else step
        self._last_raw = int(raw)
        return self._last

    def peek(self, raw: int) -> int:
        """What `raw` unwraps to after the last timestamp, without taking it (a SIM_TRUTH or an
        on-board output carries the time of a sample; it does not advance the stream)."""
        if self._last_raw is None:
            return int(raw)
        step = (int(raw) - self._last_raw) % _RANGE
        return self._last + (step - _RANGE if step >= _HALF else step)
