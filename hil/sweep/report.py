"""The sweep report (`hil report --sweep DIR`): from results.parquet, each reported metric against
each varied parameter (the median over the repeats and the 99.3 % band, p0.35–p99.65, the
spread the paper quotes), a heat map of the median for a two-parameter grid, and the best
configurations. Written as sweep_report.md and sweep_report.html beside PNG figures."""

from __future__ import annotations

import fnmatch
import html
import math
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hil.sweep.results import FIXED_COLUMNS, SweepError, read_meta, read_table

BAND = (0.35, 99.65)  # the 99.3 % band
MAX_METRICS = 6
MAX_LINES = 6  # beyond this many combinations of the other parameters, one pooled line
BEST = 5
DEFAULT_REPORT = ("pose.lls3_kalman.*.rmse", "pose.*kalman*.rmse", "pose.*.rmse")


@dataclass
class SweepReport:
    markdown: Path
    html: Path
    figures: list[Path]
    metrics: list[str]
    best: list[dict]


def _sort_key(v):
    return (0, float(v), "") if isinstance(v, (int, float)) and not isinstance(v, bool) else (1, 0.0, str(v))


def report_metrics(columns: list[str], patterns) -> list[str]:
    """The metric columns to plot: the patterns' matches in order, the first that matches any
    when none is given (the LLS-3 Kalman pose RMSE on a 3-RPR)."""
    metric_cols = [c for c in columns if "." in c]
    if patterns:
        chosen = [c for p in patterns for c in metric_cols if fnmatch.fnmatchcase(c, p)]
        return list(dict.fromkeys(chosen))[:MAX_METRICS]
    for p in DEFAULT_REPORT:
        chosen = [c for c in metric_cols if fnmatch.fnmatchcase(c, p)]
        if chosen:
            return chosen[:3]
    return metric_cols[:3]


def _band(values) -> tuple[float, float, float, int]:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return math.nan, math.nan, math.nan, 0
    lo, med, hi = np.percentile(v, [BAND[0], 50.0, BAND[1]])
    return float(med), float(lo), float(hi), int(v.size)


def _ok_rows(table: dict) -> list[dict]:
    n = len(table.get("status", []))
    rows = [{c: table[c][i] for c in table} for i in range(n)]
    return [r for r in rows if r["status"] == "ok"]


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _line_figure(plt, rows, param: str, others: list[str], metric: str, path: Path) -> Path:
    groups = defaultdict(list)
    for r in rows:
        groups[tuple(r[o] for o in others)].append(r)
    if len(groups) > MAX_LINES:
        groups = {(): rows}
        others = []
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    xs_all = sorted({r[param] for r in rows}, key=_sort_key)
    numeric = _numeric(xs_all)
    n_rep = 0
    for key, members in sorted(groups.items(), key=lambda kv: [_sort_key(v) for v in kv[0]]):
        xs = sorted({r[param] for r in members}, key=_sort_key)
        stats = [_band([r[metric] for r in members if r[param] == x]) for x in xs]
        n_rep = max([n_rep] + [s[3] for s in stats])
        pos = xs if numeric else [xs_all.index(x) for x in xs]
        label = ", ".join(f"{o} = {_fmt(v)}" for o, v in zip(others, key)) or "over the repeats"
        med = [s[0] for s in stats]
        line, = ax.plot(pos, med, marker="o", label=f"{label} (median)")
        ax.fill_between(pos, [s[1] for s in stats], [s[2] for s in stats], alpha=0.2, color=line.get_color())
    if numeric and min(xs_all) > 0 and max(xs_all) / min(xs_all) >= 10:
        ax.set_xscale("log")
    if not numeric:
        ax.set_xticks(range(len(xs_all)), [str(x) for x in xs_all], rotation=20)
    ax.set_xlabel(param)
    ax.set_ylabel(metric)
    ax.set_title(f"{metric}: median, 99.3 % band (≤ {n_rep} runs each)", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _heat_figure(plt, rows, p1: str, p2: str, metric: str, path: Path) -> Path:
    xs = sorted({r[p1] for r in rows}, key=_sort_key)
    ys = sorted({r[p2] for r in rows}, key=_sort_key)
    grid = np.full((len(ys), len(xs)), np.nan)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            grid[i, j] = _band([r[metric] for r in rows if r[p1] == x and r[p2] == y])[0]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), [_fmt(x) for x in xs], rotation=20)
    ax.set_yticks(range(len(ys)), [_fmt(y) for y in ys])
    for i in range(len(ys)):
        for j in range(len(xs)):
            if math.isfinite(grid[i, j]):
                ax.text(j, i, f"{grid[i, j]:.3g}", ha="center", va="center", fontsize=7, color="w")
    ax.set_xlabel(p1)
    ax.set_ylabel(p2)
    ax.set_title(f"median {metric}", fontsize=9)
    fig.colorbar(im, ax=ax)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def best_configurations(rows, params: list[str], metric: str, n: int = BEST) -> list[dict]:
    """The points with the lowest median of `metric` over their repeats."""
    groups = defaultdict(list)
    for r in rows:
        groups[tuple(r[p] for p in params)].append(r[metric])
    ranked = []
    for key, values in groups.items():
        med, lo, hi, count = _band(values)
        if count:
            ranked.append({**dict(zip(params, key)), "median": med, "p0_35": lo, "p99_65": hi, "runs": count})
    ranked.sort(key=lambda d: d["median"])
    return ranked[:n]


def _fmt(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text).strip("_")


@dataclass
class LoadedSweep:
    sweep_dir: Path
    meta: dict
    table: dict
    params: list[str]
    rows: list[dict]
    metrics: list[str]


def load_sweep(sweep_dir: Path, patterns=()) -> LoadedSweep:
    """A results folder read and its metrics chosen: every refusal comes before any output."""
    meta = read_meta(sweep_dir)
    table = read_table(sweep_dir)
    params = [p for p in meta.get("varied", []) if p in table]
    rows = _ok_rows(table)
    if not rows:
        raise SweepError(f"{sweep_dir}: no finished run to report (every row failed, or none yet)")
    columns = [c for c in table if c not in params and c not in FIXED_COLUMNS]
    metrics = report_metrics(columns, list(patterns) or meta.get("report_metrics") or [])
    if not metrics:
        raise SweepError(f"{sweep_dir}: --metric {', '.join(patterns) or '(default)'}: no metric column matches "
                         f"(columns such as {columns[0] if columns else 'none'})")
    return LoadedSweep(sweep_dir, meta, table, params, rows, metrics)


def write_sweep_report(loaded: LoadedSweep, out: Path) -> SweepReport:
    sweep_dir, meta, table, params, rows, metrics = (loaded.sweep_dir, loaded.meta, loaded.table, loaded.params,
                                                     loaded.rows, loaded.metrics)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    figures: list[tuple[str, Path]] = []
    for metric in metrics:
        for p in params:
            others = [o for o in params if o != p]
            path = out / f"{_slug(metric)}__{_slug(p)}.png"
            figures.append((f"{metric} against {p}", _line_figure(plt, rows, p, others, metric, path)))
        if len(params) == 2 and meta.get("sampling", "grid") == "grid":
            path = out / f"{_slug(metric)}__heat.png"
            figures.append((f"{metric}: heat map over {params[0]} × {params[1]}",
                            _heat_figure(plt, rows, params[0], params[1], metric, path)))
    best = best_configurations(rows, params, metrics[0]) if params else []
    failed = len(table["status"]) - len(rows)
    lines = [f"# Sweep report: {sweep_dir}", "",
             f"{len(table['status'])} runs ({failed} failed), {meta.get('mode')} sweep"
             + (f" of {meta.get('spec')} on rig {meta.get('rig')}" if meta.get("mode") == "spec" else
                f" of {meta.get('recordings')}") + f"; varied: {', '.join(params) or 'nothing'}.", "",
             f"Each figure: the median over the runs at each value and the 99.3 % band (p0.35–p99.65).", ""]
    if best:
        lines += [f"## Best configurations by median {metrics[0]}", "",
                  "| " + " | ".join(params + ["median", "99.3 % band", "runs"]) + " |",
                  "|" + "---|" * (len(params) + 3)]
        for b in best:
            lines.append("| " + " | ".join([_fmt(b[p]) for p in params]
                                           + [f"{b['median']:.4g}", f"{b['p0_35']:.4g} … {b['p99_65']:.4g}",
                                              str(b["runs"])]) + " |")
        lines.append("")
    lines += ["## Figures", ""]
    for title, path in figures:
        lines += [f"### {title}", "", f"![{title}]({path.name})", ""]
    md = out / "sweep_report.md"
    md.write_text("\n".join(lines), encoding="utf-8")
    body = []
    for line in lines:
        if line.startswith("!["):
            name = line[line.index("(") + 1:-1]
            body.append(f'<img src="{html.escape(name)}" alt="{html.escape(name)}">')
        elif line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{html.escape(line.lstrip('# '))}</h{level}>")
        elif line.startswith("|---") or line.startswith("|-"):
            continue
        elif line.startswith("|"):
            cells = [html.escape(c.strip()) for c in line.strip("|").split("|")]
            body.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
        elif line:
            body.append(f"<p>{html.escape(line)}</p>")
    page = "\n".join(body).replace("</p>\n<tr>", "</p>\n<table border=1 cellpadding=3><tr>")
    page = page.replace("</tr>\n<h2>", "</tr></table>\n<h2>")
    html_path = out / "sweep_report.html"
    html_path.write_text(f"<!doctype html><meta charset=utf-8><title>sweep report</title>\n{page}\n", encoding="utf-8")
    return SweepReport(md, html_path, [p for _, p in figures], metrics, best)
