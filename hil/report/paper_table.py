"""The report's reproduction table (issue 15, item 3): each of the paper's quantitative claims
beside the session's value, with the paper's figure or section and a verdict. The rows are
metrics.json's `paper_comparison` (hil.core.evaluation.paper_claims), so the table and the file
say the same."""

from __future__ import annotations

from hil.core.evaluation.paper_claims import INSIDE, paper_comparison
from hil.report.tables import Table

_UNIT_TEXT = {"deg": "°", "deg²": "°²"}


def _measured_text(row: dict) -> str:
    value, unit = row["measured"], _UNIT_TEXT.get(row["unit"], row["unit"])
    if value is None:
        return "—"
    if isinstance(value, list):
        return f"{value[0]:.2f} … {value[1]:.2f} {unit}"
    return f"{value:.2f} {unit}"


def reproduction_table(metrics: dict, kind: str, config: str) -> Table | None:
    """The table of a session, None for a kind the paper is not about (no table at all)."""
    rows = paper_comparison(metrics, kind)
    if rows is None:
        return None
    inside = sum(r["verdict"] == INSIDE for r in rows)
    measured = sum(r["measured"] is not None for r in rows)
    body = [[r["claim"], r["where"], r["paper"], _measured_text(r), r["verdict"]] for r in rows]
    return Table(f"Reproduction of the paper's figures: {inside} of {measured} measured claims inside the paper's range",
                 ["claim", "paper: where", "paper", "this session", "verdict"], body,
                 f"{config}; a measured range is inside when both its ends are")
