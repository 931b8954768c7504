"""Accuracy reports after the paper's figures and tables: report.html, report.md, metrics.json."""

from hil.report.document import ReportPaths, write_report

__all__ = ["ReportPaths", "write_report"]
