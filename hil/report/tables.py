"""The report's tables, built once as rows and rendered to Markdown and to HTML.

Every table carries the configuration that produced its numbers (OpenHTF-style: the
record keeps the declaration beside the value). Rows and columns follow the names in
metrics.json (the kind's pose coordinates, body angles and legs), so a spatial session's
tables have its six coordinates and every body angle, and the planar 3-RPR's read as before.
"""

from __future__ import annotations

import html
from dataclasses import dataclass

from hil.core.estimation.config import DEFAULT_KIND
from hil.core.table2 import TABLE2
from hil.report.figures import FILTER_LABELS, coordinate_label, method_label

HEADLINE_METHODS = ("lls2_accel", "lls2_kalman", "lls3_kalman", "nr")
# The paper's rates are the kind its Table 2 measured.
TABLE2_KIND = DEFAULT_KIND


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


def source_config(metrics: dict, config_summary: str) -> str:
    src = metrics.get("source", {})
    return f"{config_summary}; ground truth: {src.get('ground_truth', 'unknown')}"


def table2_row(work_mode, kind: str = TABLE2_KIND, n_lengths: int = 3, n_imus: int = 4) -> tuple:
    """(No., included calculation, paper rate / Hz) of a work mode. The paper's rate is given
    for the kind it measured only; the calculation names the session's own counts."""
    no, calc, paper_hz = TABLE2.get(work_mode, ("—", f"work mode {work_mode}", None))
    calc = calc.replace("(3 lengths)", f"({n_lengths} lengths)").replace("(4 IMUs)", f"({n_imus} IMUs)")
    return no, calc, paper_hz if kind == TABLE2_KIND else None


def sampling_table(entries: list[tuple], config: str) -> Table:
    """Table 2 layout; `entries` are (session label, metrics, work mode), optionally followed by
    the session's kind, number of lengths and number of IMUs (the 3-RPR's when left out)."""
    rows = []
    for label, metrics, work_mode, *kind_counts in entries:
        s = metrics["sampling"]
        no, calc, paper_hz = table2_row(work_mode, *kind_counts)
        rows.append([label, no, calc, fmt(s["rate_hz"]), fmt(paper_hz), fmt(s["mean_period_us"], 1),
                     fmt(s["samples"]), fmt(s["lost"]), fmt(s["crc_errors"])])
    header = ["session", "No.", "included calculation", "sampling rate / Hz", "paper / Hz",
              "mean period / µs", "samples", "lost", "CRC errors"]
    return Table("Achievable sampling rate (Table 2 layout: inverse mean period over 1000 samples)",
                 header, rows, config)


def orientation_table(metrics: dict, config_summary: str) -> Table:
    """One row per filter and body angle (`leg1`, or `leg1.u1` on a two-angle body)."""
    rows = []
    for filt, per_imu in metrics["orientation"].items():
        for imu in per_imu:
            d = metrics["delay"].get(filt, {}).get(imu, {})
            rows.append([FILTER_LABELS.get(filt, filt), imu] + _stats_cells(per_imu[imu])
                        + [fmt(d.get("samples")), fmt(d.get("ms"), 1)])
    header = ["filter", "IMU"] + [f"{h} / °" if h not in ("variance", "n") else h for h in STATS_HEADER]
    header[header.index("variance")] = "variance / °²"
    header += ["delay / samples", "delay / ms"]
    return Table("Orientation errors (estimate − ground truth)", header, rows,
                 source_config(metrics, config_summary))


def pose_table(metrics: dict, config_summary: str) -> Table:
    rows = []
    for method, per_axis in metrics["pose"].items():
        for axis, stats in per_axis.items():
            rows.append([method, axis] + _stats_cells(stats))
    return Table("Pose errors (estimate − ground truth; mm and °)", ["method", "axis"] + STATS_HEADER,
                 rows, source_config(metrics, config_summary))


def length_table(metrics: dict, config_summary: str) -> Table:
    rows = [[leg] + _stats_cells(stats) for leg, stats in metrics["lengths"].items()]
    return Table("Length errors (potentiometer − IK of ground truth; mm)", ["leg"] + STATS_HEADER, rows,
                 source_config(metrics, config_summary))


def headline_methods(metrics: dict) -> list[str]:
    """The headline's methods: the paper's (LLS legs 1,3 and all legs, NR) where the session has
    them, else every leg set's Kalman-filtered LLS, then NR."""
    methods = [m for m in HEADLINE_METHODS if m in metrics["pose"]]
    if methods and methods != ["nr"]:
        return methods
    return [m for m in metrics["pose"] if m.endswith("_kalman")] + methods


def pose_axes(metrics: dict) -> list[str]:
    """The pose coordinates' edge names of a metrics.json, in its order."""
    return list(next(iter(metrics["pose"].values()), {}))


def headline_rows(metrics: dict, axes=None) -> list[list[str]]:
    """Short summary: per method the RMSE and 99.3 % range of every pose coordinate's errors
    (`axes`: the edge names to show, by default the session's own)."""
    rows = []
    for method in headline_methods(metrics):
        per_axis = metrics["pose"][method]
        cells = [method_label(method)]
        for axis in pose_axes(metrics) if axes is None else axes:
            s = per_axis.get(axis)
            if s is None:  # a session of another kind in a comparison
                cells += ["—", "—"]
                continue
            cells.append(fmt(s["rmse"]))
            cells.append(f"{fmt(s['p0_35'], 1)} … {fmt(s['p99_65'], 1)}")
        rows.append(cells)
    return rows


def headline_header(axes) -> list[str]:
    """["method", "x RMSE / mm", "x 99.3 % / mm", ..., "γ 99.3 % / °"] for pose edge names."""
    header = ["method"]
    for axis in axes:
        label, unit = coordinate_label(axis), "°" if axis.endswith("_deg") else "mm"
        header += [f"{label} RMSE / {unit}", f"{label} 99.3 % / {unit}"]
    return header


HEADLINE_HEADER = headline_header(("x_mm", "y_mm", "gamma_deg"))


def headline_table(entries: list[tuple[str, dict, str]]) -> Table:
    """Headline pose errors; `entries` are (session label, metrics, config summary). The columns
    are every session's pose coordinates, in first-seen order."""
    axes = list(dict.fromkeys(a for _, metrics, _ in entries for a in pose_axes(metrics)))
    rows, configs = [], []
    for label, metrics, config in entries:
        rows += [[label] + r for r in headline_rows(metrics, axes)]
        configs.append(f"{label}: {source_config(metrics, config)}")
    return Table("Headline pose errors", ["session"] + headline_header(axes), rows, " | ".join(configs))


def orientation_headline(metrics: dict) -> list[list[str]]:
    """Per filter, the orientation error variance of each body angle (°²), as the paper quotes."""
    return [[FILTER_LABELS.get(f, f)] + [fmt(stats["variance"], 2) for stats in per_imu.values()]
            for f, per_imu in metrics["orientation"].items()]
