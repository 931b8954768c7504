"""The report's tables, built once as rows and rendered to Markdown and to HTML.

Every table carries the configuration that produced its numbers (OpenHTF-style: the
record keeps the declaration beside the value).
"""

from __future__ import annotations

import html
from dataclasses import dataclass

from hil.evaluation.errors import IMU_NAMES, POSE_AXES
from hil.evaluation.metrics import LENGTH_NAMES
from hil.report.figures import FILTER_LABELS, method_label

# The paper's Table 2, by on-board work mode (CONFIGURE.work_mode).
TABLE2_ROWS = {
    1: ("1", "length measurement (3 lengths)", 399.71),
    2: ("2", "orientation measurement (4 IMUs)", 71.27),
    3: ("3", "#1 + length control", 293.88),
    4: ("4", "#1 + #2 + length control", 57.85),
    0x5A: ("5a", "#4 + raw angles", 70.95),
    0x5B: ("5b", "#4 + orientation filtering (complementary filter)", 60.41),
    0x5C: ("5c", "#4 + orientation filtering (Kalman filter)", 53.02),
    0x6A: ("6a", "#5a + linear least-squares formulation", 46.20),
    0x6B: ("6b", "#5b + linear least-squares formulation", 44.82),
    0x6C: ("6c", "#5c + linear least-squares formulation", 40.82),
    7: ("7", "#3 + Newton Raphson algorithm", 3.82),
}
HEADLINE_METHODS = ("lls2_accel", "lls2_kalman", "lls3_kalman", "nr")


@dataclass
class Table:
    title: str
    header: list[str]
    rows: list[list[str]]
    config: str  # what produced the numbers

    def markdown(self) -> str:
        lines = [f"**{self.title}**", "", "| " + " | ".join(self.header) + " |",
                 "|" + "|".join("---" for _ in self.header) + "|"]
        lines += ["| " + " | ".join(row) + " |" for row in self.rows]
        lines += ["", f"*Configuration: {self.config}*", ""]
        return "\n".join(lines)

    def html(self) -> str:
        esc = html.escape
        head = "".join(f"<th>{esc(h)}</th>" for h in self.header)
        body = "".join("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in row) + "</tr>" for row in self.rows)
        return (f'<table><caption>{esc(self.title)}</caption><thead><tr>{head}</tr></thead>'
                f'<tbody>{body}</tbody></table><p class="config">Configuration: {esc(self.config)}</p>')


def fmt(value, digits: int = 2) -> str:
    if value is None:
        return "—"
    if isinstance(value, int):
        return str(value)
    return f"{value:.{digits}f}"


def _stats_cells(s: dict) -> list[str]:
    return [fmt(s["median"]), fmt(s["p25"]), fmt(s["p75"]), fmt(s["p0_35"]), fmt(s["p99_65"]),
            fmt(s["rmse"]), fmt(s["max_abs"]), fmt(s["variance"], 3), fmt(s["n"])]


STATS_HEADER = ["median", "p25", "p75", "p0.35", "p99.65", "RMSE", "max |e|", "variance", "n"]


def _source_config(metrics: dict, config_summary: str) -> str:
    src = metrics.get("source", {})
    return f"{config_summary}; ground truth: {src.get('ground_truth', 'unknown')}"


def sampling_table(entries: list[tuple[str, dict, int | None]], config: str) -> Table:
    """Table 2 layout; `entries` are (session label, metrics, work mode)."""
    rows = []
    for label, metrics, work_mode in entries:
        s = metrics["sampling"]
        no, calc, paper_hz = TABLE2_ROWS.get(work_mode, ("—", f"work mode {work_mode}", None))
        rows.append([label, no, calc, fmt(s["rate_hz"]), fmt(paper_hz), fmt(s["mean_period_us"], 1),
                     fmt(s["samples"]), fmt(s["lost"]), fmt(s["crc_errors"])])
    header = ["session", "No.", "included calculation", "sampling rate / Hz", "paper / Hz",
              "mean period / µs", "samples", "lost", "CRC errors"]
    return Table("Achievable sampling rate (Table 2 layout: inverse mean period over 1000 samples)",
                 header, rows, config)


def orientation_table(metrics: dict, config_summary: str) -> Table:
    rows = []
    for filt, per_imu in metrics["orientation"].items():
        for imu in IMU_NAMES:
            d = metrics["delay"].get(filt, {}).get(imu, {})
            rows.append([FILTER_LABELS.get(filt, filt), imu] + _stats_cells(per_imu[imu])
                        + [fmt(d.get("samples")), fmt(d.get("ms"), 1)])
    header = ["filter", "IMU"] + [f"{h} / °" if h not in ("variance", "n") else h for h in STATS_HEADER]
    header[header.index("variance")] = "variance / °²"
    header += ["delay / samples", "delay / ms"]
    return Table("Orientation errors (estimate − ground truth)", header, rows,
                 _source_config(metrics, config_summary))


def pose_table(metrics: dict, config_summary: str) -> Table:
    rows = []
    for method, per_axis in metrics["pose"].items():
        for axis in POSE_AXES:
            rows.append([method, axis] + _stats_cells(per_axis[axis]))
    return Table("Pose errors (estimate − ground truth; mm and °)", ["method", "axis"] + STATS_HEADER,
                 rows, _source_config(metrics, config_summary))


def length_table(metrics: dict, config_summary: str) -> Table:
    rows = [[leg] + _stats_cells(metrics["lengths"][leg]) for leg in LENGTH_NAMES]
    return Table("Length errors (potentiometer − IK of ground truth; mm)", ["leg"] + STATS_HEADER, rows,
                 _source_config(metrics, config_summary))


def headline_rows(metrics: dict) -> list[list[str]]:
    """Short summary: per method the RMSE and 99.3 % range of x, y and γ errors."""
    rows = []
    for method in HEADLINE_METHODS:
        per_axis = metrics["pose"].get(method)
        if per_axis is None:
            continue
        cells = [method_label(method)]
        for axis in POSE_AXES:
            s = per_axis[axis]
            cells.append(fmt(s["rmse"]))
            cells.append(f"{fmt(s['p0_35'], 1)} … {fmt(s['p99_65'], 1)}")
        rows.append(cells)
    return rows


HEADLINE_HEADER = ["method", "x RMSE / mm", "x 99.3 % / mm", "y RMSE / mm", "y 99.3 % / mm",
                   "γ RMSE / °", "γ 99.3 % / °"]


def headline_table(entries: list[tuple[str, dict, str]]) -> Table:
    """Headline pose errors; `entries` are (session label, metrics, config summary)."""
    rows, configs = [], []
    for label, metrics, config in entries:
        rows += [[label] + r for r in headline_rows(metrics)]
        configs.append(f"{label}: {_source_config(metrics, config)}")
    return Table("Headline pose errors", ["session"] + HEADLINE_HEADER, rows, " | ".join(configs))


def orientation_headline(metrics: dict) -> list[list[str]]:
    """Per filter, the orientation error variance of each IMU (°²), as the paper quotes."""
    return [[FILTER_LABELS.get(f, f)] + [fmt(per_imu[imu]["variance"], 2) for imu in IMU_NAMES]
            for f, per_imu in metrics["orientation"].items()]
