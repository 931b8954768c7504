"""The reference paper's quantitative claims, and a session's values beside them (issue 15, item 3).

The one table of those claims: the report's reproduction table, metrics.json's
`paper_comparison` and `hil bench fidelity` all read `CLAIMS` here. Each claim names the
paper's figure or section, the paper's range (what counts as inside), its unit, and how a
session's value is read from metrics.json; a pure function over that dict, no I/O.

The paper measured one bench, the planar 3-RPR (`PAPER_KIND`); other kinds get no comparison.

Verdicts are strict: a measured range is inside when both its ends are within the paper's
range. Where the paper gives one number rather than a range (the fusion cuts, the delays, the
Table 2 rates) the tolerance taken as inside is part of the claim's `paper` text.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from hil.core.estimation.config import DEFAULT_KIND
from hil.core.table2 import TABLE2

# The kind the paper measured (its Table 2 and figures are of the planar bench).
PAPER_KIND = DEFAULT_KIND
INSIDE, OUTSIDE, NOT_MEASURED = "inside", "outside", "not measured"
# The paper reports the delays as 1 and 2.5 samples and the fusion cuts as 86 % and 28 %:
# one number each, so a tolerance is needed to judge a measurement against it.
DELAY_TOLERANCE_SAMPLES = 0.5
CUT_TOLERANCE_PERCENT = 10.0
RATE_TOLERANCE = 0.10  # Table 2: a rate within 10 % of the paper's


@dataclass(frozen=True)
class Claim:
    name: str
    paper: str  # the paper's figure as text
    where: str  # the paper's figure or section
    paper_range: tuple[float, float]
    unit: str
    measure: Callable[[dict], tuple[float, float] | None]  # metrics.json -> (lo, hi), None if absent
    scalar: bool = False  # one measured number (lo == hi), not a range


def _range(stats: dict, lo: str = "p0_35", hi: str = "p99_65") -> tuple[float, float]:
    return stats[lo], stats[hi]


def _pose(method: str, axis: str, lo: str = "p0_35", hi: str = "p99_65"):
    return lambda m: _range(m["pose"][method][axis], lo, hi) if method in m.get("pose", {}) else None


def _lengths(m: dict):
    legs = m.get("lengths", {}).values()
    return (min(v["p0_35"] for v in legs), max(v["p99_65"] for v in legs)) if legs else None


def _cut(axis: str):
    def measure(m: dict):
        pose = m.get("pose", {})
        if "lls2_kalman" not in pose or "lls2_accel" not in pose:
            return None
        value = 100.0 * (1.0 - pose["lls2_kalman"][axis]["rmse"] / pose["lls2_accel"][axis]["rmse"])
        return value, value
    return measure


def _variance_cut(m: dict):
    o = m.get("orientation", {})
    if "accel" not in o:
        return None
    cuts = [100.0 * (1.0 - o[f][b]["variance"] / o["accel"][b]["variance"])
            for f in ("complementary", "kalman") if f in o for b in o["accel"]]
    return (min(cuts), max(cuts)) if cuts else None


def _accel_variance(m: dict):
    acc = m.get("orientation", {}).get("accel", {}).values()
    return (min(v["variance"] for v in acc), max(v["variance"] for v in acc)) if acc else None


def _delay(filt: str):
    """The median over the bodies of the filter's delay in samples (bodies without a delay left out)."""
    def measure(m: dict):
        per_body = m.get("delay", {}).get(filt, {}).values()
        values = sorted(d["samples"] for d in per_body if d.get("samples") is not None)
        if not values:
            return None
        n = len(values)
        med = values[n // 2] if n % 2 else 0.5 * (values[n // 2 - 1] + values[n // 2])
        return med, med
    return measure


def _within(value: float, tol: float) -> tuple[float, float]:
    return value - tol, value + tol


CLAIMS: tuple[Claim, ...] = (
    Claim("length errors", "−4…2 mm", "Fig. 7", (-4.0, 2.0), "mm", _lengths),
    Claim("NR x, 50 % box", "−3…1 mm", "Fig. 9", (-3.0, 1.0), "mm", _pose("nr", "x_mm", "p25", "p75")),
    Claim("NR y, 50 % box", "0…3 mm", "Fig. 9", (0.0, 3.0), "mm", _pose("nr", "y_mm", "p25", "p75")),
    Claim("NR x, 99.3 %", "−8…6 mm", "Fig. 9", (-8.0, 6.0), "mm", _pose("nr", "x_mm")),
    Claim("NR y, 99.3 %", "−4…7 mm", "Fig. 9", (-4.0, 7.0), "mm", _pose("nr", "y_mm")),
    Claim("NR γ, 99.3 %", "−10…7°", "Fig. 9", (-10.0, 7.0), "deg", _pose("nr", "gamma_deg")),
    Claim("LLS-2 Kalman x, 99.3 %", "±12 mm", "Fig. 9", (-12.0, 12.0), "mm", _pose("lls2_kalman", "x_mm")),
    Claim("LLS-2 Kalman y, 99.3 %", "±8 mm", "Fig. 9", (-8.0, 8.0), "mm", _pose("lls2_kalman", "y_mm")),
    Claim("LLS-2 Kalman γ, 99.3 %", "±3°", "Fig. 9", (-3.0, 3.0), "deg", _pose("lls2_kalman", "gamma_deg")),
    Claim("fusion cuts the x RMSE", f"86 % (±{CUT_TOLERANCE_PERCENT:g} taken as inside)", "Sec. 3.3",
          _within(86.0, CUT_TOLERANCE_PERCENT), "%", _cut("x_mm"), scalar=True),
    Claim("fusion cuts the y RMSE", f"28 % (±{CUT_TOLERANCE_PERCENT:g} taken as inside)", "Sec. 3.3",
          _within(28.0, CUT_TOLERANCE_PERCENT), "%", _cut("y_mm"), scalar=True),
    Claim("filtered vs accel-only variance", "93–97 % lower", "Sec. 3.2", (93.0, 97.0), "%", _variance_cut),
    Claim("accel-only variance", "9.15–32.43 °²", "Sec. 3.2", (9.15, 32.43), "deg²", _accel_variance),
    Claim("complementary delay", f"1 sample (±{DELAY_TOLERANCE_SAMPLES:g} taken as inside)", "Sec. 3.2",
          _within(1.0, DELAY_TOLERANCE_SAMPLES), "samples", _delay("complementary"), scalar=True),
    Claim("Kalman delay", f"2.5 samples (±{DELAY_TOLERANCE_SAMPLES:g} taken as inside)", "Sec. 3.2",
          _within(2.5, DELAY_TOLERANCE_SAMPLES), "samples", _delay("kalman"), scalar=True),
)


def table2_claim(work_mode) -> Claim | None:
    """The Table 2 rate of the session's work mode, where the paper measured that mode."""
    row = TABLE2.get(work_mode) if work_mode is not None else None
    if row is None:
        return None
    rate = row.paper_rate_hz

    def measure(m: dict):
        value = m.get("sampling", {}).get("rate_hz")
        return None if value is None else (value, value)

    return Claim(f"sampling rate, Table 2 row {row.label} ({row.work})",
                 f"{rate:g} Hz (±{RATE_TOLERANCE:.0%} taken as inside)", "Table 2",
                 (rate * (1 - RATE_TOLERANCE), rate * (1 + RATE_TOLERANCE)), "Hz", measure, scalar=True)


def session_claims(metrics: dict) -> tuple[Claim, ...]:
    """The claims a session is compared with: CLAIMS, then its Table 2 row if it has one."""
    rate = table2_claim(metrics.get("source", {}).get("work_mode"))
    return CLAIMS + ((rate,) if rate is not None else ())


def measure(claim: Claim, metrics: dict) -> tuple[float, float] | None:
    """The session's (lo, hi) for a claim; None where the session lacks it or it is not finite."""
    try:
        value = claim.measure(metrics)
    except (KeyError, TypeError, ZeroDivisionError):
        return None
    if value is None or not all(v is not None and math.isfinite(v) for v in value):
        return None
    return float(value[0]), float(value[1])


def verdict(claim: Claim, value: tuple[float, float] | None) -> str:
    if value is None:
        return NOT_MEASURED
    a, b = claim.paper_range
    return INSIDE if a <= value[0] and value[1] <= b else OUTSIDE


def paper_comparison(metrics: dict, kind: str) -> list[dict] | None:
    """metrics.json's `paper_comparison`: one row per claim, `measured` a number for a single
    value, [lo, hi] for a range, null where the session does not have it. None for a kind the
    paper is not about (no comparison at all, rather than an empty one)."""
    if kind != PAPER_KIND:
        return None
    rows = []
    for claim in session_claims(metrics):
        value = measure(claim, metrics)
        shown = None if value is None else (value[0] if claim.scalar else list(value))
        rows.append({"claim": claim.name, "paper": claim.paper, "where": claim.where,
                     "paper_range": list(claim.paper_range), "measured": shown, "unit": claim.unit,
                     "verdict": verdict(claim, value)})
    return rows


def with_paper_comparison(metrics: dict, kind: str) -> dict:
    """metrics.json with its `paper_comparison` (a copy), or as it is for another kind."""
    rows = paper_comparison(metrics, kind)
    return metrics if rows is None else dict(metrics, paper_comparison=rows)
