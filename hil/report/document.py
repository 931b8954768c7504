"""report.html (self-contained: figures embedded as data URIs), report.md and metrics.json.

The figures and tables follow each session's kind (its pose coordinates, body angles and legs);
the pose methods of Figs. 8-10 are the session's own leg sets (the paper's LLS-2 and LLS-3 on
the planar 3-RPR's default configuration).
"""

from __future__ import annotations

import base64
import html
import json
import re
from dataclasses import dataclass
from pathlib import Path

from hil import __version__
from hil.core.estimation.config import BODIES
from hil.core.evaluation.evaluated import EvaluatedSession
from hil.core.evaluation.paper_claims import with_paper_comparison
from hil.report import figures, tables
from hil.report.drive_figure import drive_png
from hil.report.forces_figure import session_forces_png
from hil.report.paper_table import reproduction_table
from hil.report.stabilization_section import psd_png, stabilization_table

COMPARISON_METHODS = ["lls2_kalman", "lls3_kalman", "nr"]

# Counts decoded figures into data attributes so a headless browser can prove they
# rendered (tests/report), and records where each one was laid out.
ONLOAD_SCRIPT = """
<script>
(function () {
  var imgs = Array.prototype.slice.call(document.querySelectorAll('img.figure'));
  function record() {
    var loaded = 0;
    imgs.forEach(function (img) {
      if (img.complete && img.naturalWidth > 0) {
        loaded++;
        var r = img.getBoundingClientRect();
        img.setAttribute('data-rect', [r.left, r.top + window.scrollY, r.width, r.height].map(Math.round).join(','));
      }
    });
    document.body.setAttribute('data-images-total', imgs.length);
    document.body.setAttribute('data-images-loaded', loaded);
  }
  imgs.forEach(function (img) { img.addEventListener('load', record); img.addEventListener('error', record); });
  window.addEventListener('load', record);
  record();
})();
</script>
"""

STYLE = """
<style>
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1180px; color: #222; }
h1 { font-size: 1.5em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; }
figure { margin: 1em 0; } figure img { max-width: 100%; display: block; }
figcaption { font-size: .9em; color: #444; }
table { border-collapse: collapse; font-size: .82em; margin: .6em 0 .2em; }
caption { text-align: left; font-weight: bold; padding: .3em 0; }
th, td { border: 1px solid #ccc; padding: .15em .45em; text-align: right; }
th { background: #f2f2f2; } td:first-child, td:nth-child(2) { text-align: left; }
p.config { font-size: .8em; color: #555; margin-top: 0; }
pre { background: #f6f6f6; padding: .5em; font-size: .8em; overflow-x: auto; }
</style>
"""


@dataclass
class Figure:
    key: str
    caption: str
    png: bytes


@dataclass
class ReportPaths:
    html: Path
    markdown: Path
    metrics: Path
    figures_dir: Path


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "-", text).strip("-") or "session"


# The filtered leg orientations the pose figures show (the accelerometer-only poses are in the tables).
FIGURE_FILTERS = ("complementary", "kalman")


def leg_sets(s: EvaluatedSession) -> list[str]:
    """The session's LLS leg-set names (`lls2`, `lls3`, `lls_123456`), in configuration order."""
    return list(dict.fromkeys(m.rpartition("_")[0] for m in s.poses if m != "nr"))


def _filtered(leg_set: str) -> list[str]:
    return [f"{leg_set}_{f}" for f in FIGURE_FILTERS]


def _and_join(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def pose_figures(s: EvaluatedSession) -> list[Figure]:
    """Figs. 8-10: the first leg set's LLS against NR, the boxplots of every method, then one
    figure per further leg set (planar defaults: LLS-2 vs NR, and LLS-3)."""
    sets = leg_sets(s)
    out = []
    if sets:
        first = sets[0]
        legs = figures.leg_set_legs(first)
        out.append(Figure("lls2_vs_nr" if first == "lls2" else f"{first}_vs_nr",
                          f"Pose errors of LLS with filtered leg {_and_join(legs)} orientations, and of "
                          "Newton-Raphson on lengths (Fig. 8).",
                          figures.pose_error_series(s, _filtered(first) + ["nr"],
                                                    f"LLS (legs {', '.join(legs)}) and NR pose errors")))
    else:
        out.append(Figure("nr", "Pose errors of Newton-Raphson on lengths (Fig. 8).",
                          figures.pose_error_series(s, ["nr"], "NR pose errors")))
    out.append(Figure("pose_boxplots", "Pose error boxplots per method: box p25-p75, whiskers the middle 99.3 % (Fig. 9).",
                      figures.pose_boxplots(s, [m for ls in sets for m in _filtered(ls)] + ["nr"])))
    for ls in sets[1:]:
        legs = figures.leg_set_legs(ls)
        what = "all three leg" if ls == "lls3" else f"the leg {_and_join(legs)}"
        out.append(Figure(ls, f"Pose errors of LLS fusing {what} orientations (Fig. 10).",
                          figures.pose_error_series(s, _filtered(ls), f"LLS (legs {', '.join(legs)}) pose errors")))
    return out


def session_figures(s: EvaluatedSession) -> list[Figure]:
    gt = s.ground_truth_kind
    n_joints = s.truth_joints_mm.shape[1]
    joints = ("platform joints 1 (blue), 2 (red) and 3 (green)" if n_joints == 3
              else f"the {n_joints} platform joints (seen from above)")
    bodies = ("legs 1-3 and the platform" if tuple(s.angle_names) == BODIES  # the planar kind's caption
              else f"every body angle ({', '.join(s.angle_names)})")
    return [
        Figure("trajectory", f"Trajectories of {joints} from {gt} ground truth (paper Fig. 4).",
               figures.trajectory(s)),
        Figure("orientation_errors", f"Orientation errors of {bodies}: accelerometer (blue), complementary (red), "
               "Kalman (green) against ground truth (Fig. 5).", figures.orientation_errors(s)),
        Figure("orientation_boxplots", "Orientation error boxplots per filter: box p25-p75, whiskers the middle 99.3 % (Fig. 6).",
               figures.orientation_boxplots(s)),
        Figure("length_errors", "Potentiometer lengths minus inverse kinematics of the ground-truth pose (Fig. 7).",
               figures.length_errors(s)),
        *pose_figures(s),
        *motion_figures(s),
        *dynamics_figures(s),
    ]


def motion_figures(s: EvaluatedSession) -> list[Figure]:
    """A spatial session's platform position, angles and joint coordinates over time: the tripod
    paper's Figs. 2-3 (its drive motion; `hil kin drive` adds each solve's convergence). A planar
    session's Fig. 4 trajectory already shows all of its motion."""
    if s.truth_joints_mm.ndim != 3 or s.truth_joints_mm.shape[-1] != 3 or not len(s.t_s):
        return []
    png = drive_png(s.t_s, s.truth_pose, s.pose_names, s.truth_joints_mm,
                    title=f"platform motion from {s.ground_truth_kind} ground truth (Figs. 2-3)")
    return [Figure("platform_motion", f"Platform position, rotation angles and joint coordinates over time, from "
                   f"{s.ground_truth_kind} ground truth (tripod-manipulator-kinematics, Figs. 2-3).", png)]


def dynamics_figures(s: EvaluatedSession) -> list[Figure]:
    """The actuator forces needed and got (issue 12), where replay computed them."""
    section = s.metrics.get("dynamics")
    if not section or "series" not in section:
        return []
    flag = (f" Saturated in {section['saturated_samples']} of {section['samples']} samples from "
            f"t = {section['first_saturated_t_s']:.2f} s." if section["saturated_samples"] else " No saturation.")
    what = ("recorded by the emulator: what its controller asked (dashed) and what the actuators applied (solid)"
            if section.get("source") == "recorded" else
            "recomputed: what the commanded motion needed (dashed) and the true motion took (solid)")
    return [Figure("actuator_forces", f"Actuator {section['quantity']}s {what}, against the actuators' "
                   f"±{section['limit']:g} {section['unit']} limit, drawn as dynamics-3rps-3rrs draws its Figs. 5-6.{flag}",
                   session_forces_png(section))]


def comparison_methods(sessions: list[EvaluatedSession]) -> list[str]:
    """Per session the paper's comparison methods where it has them, else its leg sets' Kalman
    LLS and NR; their union in first-seen order (each session's panel skips what it lacks)."""
    methods = []
    for s in sessions:
        own = [m for m in COMPARISON_METHODS if m in s.poses]
        if not own or own == ["nr"]:
            own = [f"{ls}_kalman" for ls in leg_sets(s)] + (["nr"] if "nr" in s.poses else [])
        methods += own
    return list(dict.fromkeys(methods))


def _img_tag(fig: Figure, alt: str) -> str:
    data = base64.b64encode(fig.png).decode("ascii")
    return (f'<figure><img class="figure" data-figure="{html.escape(fig.key)}" alt="{html.escape(alt)}" '
            f'src="data:image/png;base64,{data}"><figcaption>{html.escape(fig.caption)}</figcaption></figure>')


def write_report(sessions: list[EvaluatedSession], out_dir: Path) -> ReportPaths:
    """Render one report for one or several evaluated sessions into `out_dir`."""
    if not sessions:
        raise ValueError("a report needs at least one session")
    out_dir = Path(out_dir)
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    labels = _unique_labels([s.label for s in sessions])
    comparison = len(sessions) > 1

    md: list[str] = ["# HIL evaluation report", ""]
    body: list[str] = ["<h1>HIL evaluation report</h1>"]
    intro = (f"{len(sessions)} session(s); software version {__version__}. Errors are estimate minus ground truth; "
             "angles in degrees wrapped to ±180°, positions in mm.")
    md += [intro, ""]
    body.append(f"<p>{html.escape(intro)}</p>")

    headline = tables.headline_table([(lab, s.metrics, s.config_summary) for lab, s in zip(labels, sessions)])
    sampling = tables.sampling_table([(lab, s.metrics, s.work_mode, s.kind, len(s.length_names), len(s.body_names))
                                      for lab, s in zip(labels, sessions)],
                                     "as recorded; lost samples from sequence-number gaps, CRC errors from the decoder")
    md += ["## Summary", "", headline.markdown(), sampling.markdown()]
    body += ["<h2>Summary</h2>", headline.html(), sampling.html()]

    if comparison:
        fig = Figure("comparison", "Pose error boxplots of every session side by side.",
                     figures.session_comparison(sessions, comparison_methods(sessions)))
        (fig_dir / "comparison.png").write_bytes(fig.png)
        md += ["## Comparison", "", f"![{fig.caption}](figures/comparison.png)", "", f"*{fig.caption}*", ""]
        body += ["<h2>Comparison</h2>", _img_tag(fig, "session comparison")]

    for label, s in zip(labels, sessions):
        prefix = f"{_slug(label)}_" if comparison else ""
        src = s.metrics.get("source", {})
        md += [f"## Session {label}", "", f"- recording: `{src.get('session', '?')}`",
               f"- ground truth: {src.get('ground_truth', '?')}", f"- configuration: {s.config_summary}", ""]
        body += [f"<h2>Session {html.escape(label)}</h2>", "<ul>",
                 f"<li>recording: <code>{html.escape(str(src.get('session', '?')))}</code></li>",
                 f"<li>ground truth: {html.escape(str(src.get('ground_truth', '?')))}</li>",
                 f"<li>configuration: {html.escape(s.config_summary)}</li></ul>"]
        for note in s.notes:
            md.append(f"> {note}")
            body.append(f"<p><em>{html.escape(note)}</em></p>")
        for fig in session_figures(s):
            name = f"{prefix}{fig.key}.png"
            (fig_dir / name).write_bytes(fig.png)
            md += [f"![{fig.key}](figures/{name})", "", f"*{fig.caption}*", ""]
            body.append(_img_tag(fig, f"{label} {fig.key}"))
        paper = reproduction_table(s.metrics, s.kind, tables.source_config(s.metrics, s.config_summary))
        for table in (tables.orientation_table(s.metrics, s.config_summary),
                      tables.pose_table(s.metrics, s.config_summary),
                      tables.length_table(s.metrics, s.config_summary), *([paper] if paper else [])):
            md.append(table.markdown())
            body.append(table.html())
        if s.stabilization is not None:
            md_, body_ = _stabilization(s.stabilization, fig_dir, prefix, label)
            md += md_
            body += body_
        if s.config_toml:
            md += ["Estimator configuration:", "", "```toml", s.config_toml.rstrip(), "```", ""]
            body.append(f"<p>Estimator configuration:</p><pre>{html.escape(s.config_toml)}</pre>")

    html_path = out_dir / "report.html"
    html_path.write_text("<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>HIL evaluation report</title>"
                         + STYLE + "</head><body>" + "\n".join(body) + ONLOAD_SCRIPT + "</body></html>\n",
                         encoding="utf-8")
    md_path = out_dir / "report.md"
    md_path.write_text("\n".join(md) + "\n", encoding="utf-8")
    metrics_path = out_dir / "metrics.json"
    if comparison:
        doc = {"format": "hil-metrics-comparison/1",
               "sessions": [dict(with_paper_comparison(s.metrics, s.kind), label=lab)
                            for lab, s in zip(labels, sessions)]}
    else:
        doc = with_paper_comparison(sessions[0].metrics, sessions[0].kind)
    metrics_path.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return ReportPaths(html_path, md_path, metrics_path, fig_dir)


def _stabilization(section: dict, fig_dir: Path, prefix: str, label: str) -> tuple[list[str], list[str]]:
    """The session's Stabilisation section (issue 13): the attenuation table and the PSD plot."""
    table = stabilization_table(section)
    fig = Figure("stabilization_psd", f"Welch PSD of the platform's world tilt, open loop ({section['open_source']}) "
                 "and closed loop; dotted: the harmonics k·f1.", psd_png(section))
    name = f"{prefix}{fig.key}.png"
    (fig_dir / name).write_bytes(fig.png)
    md = ["### Stabilisation", "", table.markdown(), f"![{fig.key}](figures/{name})", "", f"*{fig.caption}*", ""]
    body = ["<h3>Stabilisation</h3>", table.html(), _img_tag(fig, f"{label} {fig.key}")]
    return md, body


def _unique_labels(labels: list[str]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for lab in labels:
        seen[lab] = seen.get(lab, 0) + 1
        out.append(lab if seen[lab] == 1 else f"{lab}#{seen[lab]}")
    return out
