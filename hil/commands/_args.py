"""Validated argparse types for the numbers `hil` commands take.

Each factory returns a `type=` callable that accepts a value only if it is finite and in its
range, and otherwise raises argparse.ArgumentTypeError with the range and the unit, so the user
reads `argument --duration: must be a finite number of seconds > 0, got 'nan'` at parse time,
before any file is opened or any session started. (The leading underscore keeps this module out
of command discovery.)
"""

from __future__ import annotations

import argparse
import math


def _fmt(value) -> str:
    if isinstance(value, int):
        return "2^64 - 1" if value == 2**64 - 1 else str(value)
    return f"{value:g}"


def _range_text(lo, hi, lo_open: bool, hi_open: bool) -> str:
    if lo is not None and hi is not None:
        if not lo_open and not hi_open:
            return f"in [{_fmt(lo)}, {_fmt(hi)}]"
        return f"in {'(' if lo_open else '['}{_fmt(lo)}, {_fmt(hi)}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '≥'} {_fmt(lo)}"
    if hi is not None:
        return f"{'<' if hi_open else '≤'} {_fmt(hi)}"
    return ""


def _with_unit(noun: str, unit: str) -> str:
    return f"{noun} of {unit}" if unit else noun


def number(unit: str = "", lo: float | None = None, hi: float | None = None, *,
           lo_open: bool = False, hi_open: bool = False):
    """A finite float in [lo, hi] (ends open where asked); `unit` is a plural noun ("seconds",
    "mm", "Hz") that goes into the message."""
    rule = " ".join(p for p in (_with_unit("a finite number", unit), _range_text(lo, hi, lo_open, hi_open)) if p)

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {rule}, got {text!r}") from None
        if (not math.isfinite(value)
                or (lo is not None and (value < lo or (lo_open and value == lo)))
                or (hi is not None and (value > hi or (hi_open and value == hi)))):
            raise argparse.ArgumentTypeError(f"must be {rule}, got {text!r}")
        return value

    parse.__name__ = f"number of {unit}" if unit else "number"  # argparse names the type in some errors
    return parse


def integer(unit: str = "", lo: int | None = None, hi: int | None = None, *, base: int = 10):
    """An integer in [lo, hi]; `base=0` also takes 0x.. literals."""
    rule = " ".join(p for p in (_with_unit("an integer", unit), _range_text(lo, hi, False, False)) if p)

    def parse(text: str) -> int:
        try:
            value = int(text, base)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {rule}, got {text!r}") from None
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"must be {rule}, got {text!r}")
        return value

    parse.__name__ = "integer"
    return parse


def choice_int(values, *, base: int = 0, what: str = "one of"):
    """An integer out of a fixed set, written in decimal or 0x hex."""
    allowed = tuple(values)
    listed = ", ".join(f"0x{v:X}" if v > 9 else str(v) for v in allowed)

    def parse(text: str) -> int:
        try:
            value = int(text, base)
        except ValueError:
            value = None
        if value not in allowed:
            raise argparse.ArgumentTypeError(f"must be {what} {listed}, got {text!r}")
        return value

    parse.__name__ = "integer"
    return parse


# --- the quantities several commands share -----------------------------------------------

# A session waits one period per sample: below 1 Hz it would look hung; the devices (emulator,
# firmware) refuse periods under INFO.min_period_us = 100 µs, i.e. above 10 kHz.
MIN_RATE_HZ, MAX_RATE_HZ = 1.0, 10_000.0
# A trajectory is kept in memory on a 5 ms grid (hil.core.trajectory.GRID_S): 4 h is ~3M poses; below
# two grid steps it cannot leave the centre.
MIN_TRAJECTORY_S, MAX_TRAJECTORY_S = 0.01, 4 * 3600.0
SEED_MAX = 2**64 - 1  # numpy's SeedSequence takes any non-negative integer; keep it to 64 bits

seed = integer("", 0, SEED_MAX)
count = integer("", 1, 10**9)
rate_hz = number("Hz", MIN_RATE_HZ, MAX_RATE_HZ)
trajectory_s = number("seconds", MIN_TRAJECTORY_S, MAX_TRAJECTORY_S)
wall_s = number("seconds", 0.0, 7 * 86400.0, lo_open=True)
length_mm = number("mm", -1e6, 1e6)
angle_deg = number("degrees", -1e6, 1e6)
