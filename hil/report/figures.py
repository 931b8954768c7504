"""The report's figures, after the paper's Figs. 4-10, rendered with matplotlib's Agg backend.

Each function takes evaluated sessions and returns PNG bytes. Figures are built on
`matplotlib.figure.Figure` directly (no pyplot), so rendering holds no global state and
needs no display. Every figure loops over the session's own names: its kind's pose
coordinates (`pose_names`), body angles (`angle_names`) and actuators, so the planar 3-RPR's
x/y/γ and four bodies are one case among others (and draw as they always have).
"""

from __future__ import annotations

import io
import re
from typing import TYPE_CHECKING

import numpy as np

from hil.core.evaluation.errors import angle_error_deg, is_angle_name, pose_error
from hil.core.evaluation.evaluated import EvaluatedSession
from hil.core.evaluation.stats import WHISKER_HIGH_PCT, WHISKER_LOW_PCT, compute_stats

if TYPE_CHECKING:
    from matplotlib.figure import Figure

# The paper's colours: accelerometer blue, complementary red, Kalman green (Fig. 5);
# platform joints 1, 2, 3 blue, red, green (Fig. 4).
# "mahony": a spatial platform's 3-D attitude filter (replay_estimators.ATTITUDE_3D)
FILTER_COLOURS = {"accel": "tab:blue", "complementary": "tab:red", "kalman": "tab:green", "mahony": "tab:purple"}
FILTER_LABELS = {"accel": "accelerometer", "complementary": "complementary", "kalman": "Kalman",
                 "mahony": "Mahony 3-D attitude"}
SHORT_FILTER_LABELS = {"accel": "accel", "complementary": "compl.", "kalman": "Kalman", "mahony": "3-D"}
JOINT_COLOURS = ("tab:blue", "tab:red", "tab:green")
METHOD_COLOURS = {
    "lls2_complementary": "tab:red",
    "lls2_kalman": "tab:green",
    "lls3_complementary": "tab:orange",
    "lls3_kalman": "tab:olive",
    "nr": "tab:purple",
    "lls2_accel": "tab:blue",
    "lls3_accel": "tab:cyan",
}
# Greek coordinate names are drawn as letters (the planar "gamma" is the paper's γ).
GREEK = {"gamma": "γ", "phi": "φ", "theta": "θ", "psi": "ψ"}
# More panels than this per row wrap onto further rows.
MAX_PANELS_PER_ROW = 4
DPI = 90
# Fixed margins instead of tight_layout: the layouts are known and tight_layout would
# roughly double the rendering time of each figure.
# Whiskers span the middle 99.3 % (the paper's Figs. 6 and 9); outliers are drawn small.
BOX_STYLE = dict(
    whis=(WHISKER_LOW_PCT, WHISKER_HIGH_PCT),
    showfliers=True,
    flierprops=dict(marker=".", markersize=2, alpha=0.4),
    medianprops=dict(color="black"),
    patch_artist=True,
)


def method_colour(method: str) -> str:
    """The paper's colour of a method, else its filter's (a spatial kind's leg sets), else grey."""
    return METHOD_COLOURS.get(method) or FILTER_COLOURS.get(method.rpartition("_")[2], "0.5")


def method_label(method: str) -> str:
    """`lls2_kalman` -> "LLS legs 1,3, Kalman"; `lls_246_kalman` -> "LLS legs 2,4,6, Kalman"."""
    if method == "nr":
        return "NR (lengths)"
    leg_set, _, filt = method.rpartition("_")
    return f"LLS legs {','.join(leg_set_legs(leg_set))}, {FILTER_LABELS.get(filt, filt)}"


def leg_set_legs(leg_set: str) -> list[str]:
    """The legs of an LLS leg-set name (hil.core.estimation.pipeline.leg_set_name): `lls2` -> 1, 3;
    `lls3` -> 1, 2, 3; `lls_246` -> 2, 4, 6."""
    return {"lls2": ["1", "3"], "lls3": ["1", "2", "3"]}.get(leg_set) or list(leg_set.removeprefix("lls_"))


def coordinate_label(edge_name: str) -> str:
    """`x_mm` -> "x", `gamma_deg` -> "γ", `roll_deg` -> "roll"."""
    stem = edge_name.rsplit("_", 1)[0]
    return GREEK.get(stem, stem)


def axis_title(edge_name: str) -> str:
    """The error axis of a pose coordinate: "x error / mm", "γ error / °"."""
    return f"{coordinate_label(edge_name)} error / {'°' if is_angle_name(edge_name) else 'mm'}"


def angle_title(angle_name: str) -> str:
    """A body angle's panel title: `leg1` -> "leg 1", `leg2.u1` -> "leg 2 u1", `platform.roll` ->
    "platform roll"."""
    return re.sub(r"^leg(\d+)", r"leg \1", angle_name).replace(".", " ")


def _grid(fig, n: int, width: float, height: float, per_row: int = MAX_PANELS_PER_ROW):
    """n panels in rows of at most `per_row`; returns the used axes (row-major) and the figure
    size set to `width` by `height` per row."""
    cols = min(n, per_row)
    rows = -(-n // cols)
    fig.set_size_inches(width, height * rows)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    return list(axes[:n])


def _figure(**kwargs) -> Figure:
    from matplotlib.figure import Figure  # matplotlib takes ~0.8 s to import: only a report pays it

    return Figure(**kwargs)


def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()


def _finite(values: np.ndarray) -> np.ndarray:
    return values[np.isfinite(values)]


def _box_stats(stats: dict, label: str) -> dict:
    """A boxplot box from a metrics STATS object (a long session's accumulated statistics):
    the same box p25-p75 and whiskers p0.35-p99.65 as the per-sample boxes; no outlier dots."""
    nan = float("nan")

    def v(key):
        return nan if stats.get(key) is None else float(stats[key])

    return {"label": label, "med": v("median"), "q1": v("p25"), "q3": v("p75"), "whislo": v("p0_35"),
            "whishi": v("p99_65"), "fliers": []}


def _boxes(ax, data: list, labels: list[str], colours: list[str]) -> None:
    """Boxes of per-sample errors, or of STATS dicts where the session kept only display rows."""
    if any(isinstance(d, dict) for d in data):
        # beside a long session, the others' boxes from their statistics too (same box definition)
        data = [d if isinstance(d, dict) else compute_stats(d).to_dict() for d in data]
        style = {k: v for k, v in BOX_STYLE.items() if k not in ("whis", "showfliers", "flierprops")}
        parts = ax.bxp([_box_stats(d, label) for d, label in zip(data, labels)], showfliers=False, **style)
    else:
        data = [_finite(d) if _finite(d).size else np.array([np.nan]) for d in data]
        parts = ax.boxplot(data, tick_labels=labels, **BOX_STYLE)
    for patch, colour in zip(parts["boxes"], colours):
        patch.set_facecolor(colour)
        patch.set_alpha(0.6)
    ax.axhline(0.0, color="0.6", linewidth=0.6)
    ax.grid(True, axis="y", alpha=0.3)


def _margins(top: float, bottom: float, scale: float) -> dict:
    """The planar layout's top and bottom margins (figure fractions) kept the same in inches on
    a figure `1 / scale` times as tall; exactly the planar values at scale 1."""
    if scale == 1:
        return {"top": top, "bottom": bottom}
    return {"top": 1 - (1 - top) * scale, "bottom": bottom * scale}


def _colour(k: int, palette=JOINT_COLOURS) -> str:
    return palette[k] if k < len(palette) else f"C{k}"


def trajectory(session: EvaluatedSession) -> bytes:
    """Fig. 4: paths of the platform joints in the base frame (a spatial kind's seen from above)."""
    fig = _figure(figsize=(6.0, 4.6))
    ax = fig.add_subplot()
    joints = session.truth_joints_mm
    for k in range(joints.shape[1]):
        ax.plot(joints[:, k, 0], joints[:, k, 1], color=_colour(k), linewidth=1.0, label=f"joint {k + 1}")
    ax.set_xlabel("x / mm")
    ax.set_ylabel("y / mm")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"Platform joint trajectories ({session.ground_truth_kind} ground truth)", fontsize=10)
    fig.subplots_adjust(left=0.12, right=0.97, top=0.92, bottom=0.11)
    return _png(fig)


def orientation_errors(session: EvaluatedSession) -> bytes:
    """Fig. 5: the error of each body angle over time, per filter (one panel per angle)."""
    n = len(session.angle_names)
    # the planar four panels in 7.5 in; each further angle adds its panel's height
    fig = _figure(figsize=(8.0, 1.2 + 1.575 * n))
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    for k, ax in enumerate(axes):
        for name, est in session.angles_deg.items():
            err = angle_error_deg(est[:, k], session.truth_angles_deg[:, k])
            ax.plot(session.t_s, err, color=FILTER_COLOURS.get(name), linewidth=0.7, label=FILTER_LABELS.get(name, name))
        ax.set_ylabel(f"{angle_title(session.angle_names[k])} / °")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8, ncol=3)
    axes[-1].set_xlabel("t / s")
    fig.suptitle("Orientation errors", fontsize=10)
    fig.subplots_adjust(left=0.10, right=0.98, hspace=0.12, **_margins(0.95, 0.07, 7.5 / fig.get_figheight()))
    return _png(fig)


def orientation_boxplots(session: EvaluatedSession) -> bytes:
    """Fig. 6: orientation errors per body angle and filter; box p25-p75, whiskers 99.3 %."""
    fig = _figure()
    axes = _grid(fig, len(session.angle_names), 10.0, 3.6)
    names = list(session.angles_deg)
    for k, ax in enumerate(axes):
        if session.display_decimated:
            data = [session.metrics["orientation"][n][session.angle_names[k]] for n in names]
        else:
            data = [angle_error_deg(session.angles_deg[n][:, k], session.truth_angles_deg[:, k]) for n in names]
        _boxes(ax, data, [SHORT_FILTER_LABELS.get(n, n) for n in names], [FILTER_COLOURS.get(n, "0.5") for n in names])
        ax.set_title(angle_title(session.angle_names[k]), fontsize=9)
    axes[0].set_ylabel("orientation error / °")
    fig.subplots_adjust(left=0.06, right=0.99, wspace=0.30, hspace=0.35,
                        **_margins(0.92, 0.10, 3.6 / fig.get_figheight()))
    return _png(fig)


def length_errors(session: EvaluatedSession) -> bytes:
    """Fig. 7: potentiometer length minus inverse kinematics of the ground-truth pose, per leg."""
    n = session.lengths_mm.shape[1]
    fig = _figure(figsize=(8.0, 5.5 * n / 3))
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    err = session.lengths_mm - session.truth_lengths_mm
    for k, ax in enumerate(axes):
        ax.plot(session.t_s, err[:, k], color=_colour(k), linewidth=0.8)
        ax.set_ylabel(f"leg {k + 1} / mm")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t / s")
    fig.suptitle("Length errors (potentiometer − IK of ground truth)", fontsize=10)
    fig.subplots_adjust(left=0.10, right=0.98, hspace=0.12, **_margins(0.93, 0.09, 3 / n))
    return _png(fig)


def _pose_errors(session: EvaluatedSession, method: str) -> dict:
    return pose_error(session.poses[method], session.truth_pose, session.pose_names)


def pose_error_series(session: EvaluatedSession, methods: list[str], title: str) -> bytes:
    """Figs. 8 and 10: every pose coordinate's error over time for the given pose methods."""
    axes_names = session.pose_names
    n = len(axes_names)
    fig = _figure(figsize=(8.0, 6.5 * n / 3))
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    for method in methods:
        if method not in session.poses:
            continue
        errs = _pose_errors(session, method)
        for ax, name in zip(axes, axes_names):
            ax.plot(session.t_s, errs[name], color=method_colour(method), linewidth=0.7,
                    label=method_label(method))
    for ax, name in zip(axes, axes_names):
        ax.set_ylabel(axis_title(name))
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1].set_xlabel("t / s")
    fig.suptitle(title, fontsize=10)
    fig.subplots_adjust(left=0.10, right=0.98, hspace=0.12, **_margins(0.94, 0.08, 3 / n))
    return _png(fig)


def _box_data(session: EvaluatedSession, method: str, coord: str, errors: np.ndarray):
    """A pose box: the errors, or for a decimated long session its accumulated STATS."""
    return session.metrics["pose"][method][coord] if session.display_decimated else errors


def pose_boxplots(session: EvaluatedSession, methods: list[str]) -> bytes:
    """Fig. 9: boxplots of every pose coordinate's errors per pose method (rows of three)."""
    methods = [m for m in methods if m in session.poses]
    errs = {m: _pose_errors(session, m) for m in methods}
    fig = _figure()
    axes = _grid(fig, len(session.pose_names), 10.0, 4.0, per_row=3)
    for ax, name in zip(axes, session.pose_names):
        _boxes(ax, [_box_data(session, m, name, errs[m][name]) for m in methods],
               [m.replace("_complementary", "_com").replace("_kalman", "_kal") for m in methods],
               [method_colour(m) for m in methods])
        ax.set_ylabel(axis_title(name))
        ax.tick_params(axis="x", labelrotation=30, labelsize=7)
    fig.subplots_adjust(left=0.06, right=0.99, wspace=0.28, hspace=0.45,
                        **_margins(0.96, 0.22, 4.0 / fig.get_figheight()))
    return _png(fig)


def session_comparison(sessions: list[EvaluatedSession], methods: list[str]) -> bytes:
    """Several sessions side by side: per pose coordinate, error boxplots per session and method.
    The coordinates are every session's, in first-seen order (a session without one is left
    out of its panel)."""
    coords = list(dict.fromkeys(name for s in sessions for name in s.pose_names))
    errs = [{m: _pose_errors(s, m) for m in methods if m in s.poses} for s in sessions]
    fig = _figure()
    axes = _grid(fig, len(coords), 10.0, 4.2, per_row=3)
    for ax, coord in zip(axes, coords):
        data, names, colours = [], [], []
        for s, per_method in zip(sessions, errs):
            for m, err in per_method.items():
                if coord not in err:
                    continue
                data.append(_box_data(s, m, coord, err[coord]))
                names.append(f"{s.label}\n{m}")
                colours.append(method_colour(m))
        _boxes(ax, data, names, colours)
        ax.set_ylabel(axis_title(coord))
        ax.tick_params(axis="x", labelrotation=60, labelsize=6)
    fig.subplots_adjust(left=0.06, right=0.99, wspace=0.28, hspace=0.6,
                        **_margins(0.96, 0.27, 4.2 / fig.get_figheight()))
    return _png(fig)
