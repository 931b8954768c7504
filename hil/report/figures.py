"""The report's figures, after the paper's Figs. 4-10, rendered with matplotlib's Agg backend.

Each function takes evaluated sessions and returns PNG bytes. Figures are built on
`matplotlib.figure.Figure` directly (no pyplot), so rendering holds no global state and
needs no display.
"""

from __future__ import annotations

import io

from typing import TYPE_CHECKING

import numpy as np

from hil.evaluation.errors import angle_error_deg
from hil.evaluation.evaluated import EvaluatedSession
from hil.evaluation.stats import WHISKER_HIGH_PCT, WHISKER_LOW_PCT

if TYPE_CHECKING:
    from matplotlib.figure import Figure

# The paper's colours: accelerometer blue, complementary red, Kalman green (Fig. 5);
# platform joints 1, 2, 3 blue, red, green (Fig. 4).
FILTER_COLOURS = {"accel": "tab:blue", "complementary": "tab:red", "kalman": "tab:green"}
FILTER_LABELS = {"accel": "accelerometer", "complementary": "complementary", "kalman": "Kalman"}
SHORT_FILTER_LABELS = {"accel": "accel", "complementary": "compl.", "kalman": "Kalman"}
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
IMU_TITLES = ("leg 1", "leg 2", "leg 3", "platform")
AXIS_TITLES = {"x_mm": "x error / mm", "y_mm": "y error / mm", "gamma_deg": "γ error / °"}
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


def method_label(method: str) -> str:
    if method == "nr":
        return "NR (lengths)"
    kind, _, filt = method.partition("_")
    legs = "legs 1,3" if kind == "lls2" else "legs 1,2,3"
    return f"LLS {legs}, {FILTER_LABELS.get(filt, filt)}"


def _figure(**kwargs) -> Figure:
    from matplotlib.figure import Figure  # matplotlib takes ~0.8 s to import: only a report pays it

    return Figure(**kwargs)


def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()


def _finite(values: np.ndarray) -> np.ndarray:
    return values[np.isfinite(values)]


def _boxes(ax, data: list[np.ndarray], labels: list[str], colours: list[str]) -> None:
    data = [_finite(d) if _finite(d).size else np.array([np.nan]) for d in data]
    parts = ax.boxplot(data, tick_labels=labels, **BOX_STYLE)
    for patch, colour in zip(parts["boxes"], colours):
        patch.set_facecolor(colour)
        patch.set_alpha(0.6)
    ax.axhline(0.0, color="0.6", linewidth=0.6)
    ax.grid(True, axis="y", alpha=0.3)


def trajectory(session: EvaluatedSession) -> bytes:
    """Fig. 4: paths of the three platform joints in the base frame."""
    fig = _figure(figsize=(6.0, 4.6))
    ax = fig.add_subplot()
    joints = session.truth_joints_mm
    for k in range(3):
        ax.plot(joints[:, k, 0], joints[:, k, 1], color=JOINT_COLOURS[k], linewidth=1.0, label=f"joint {k + 1}")
    ax.set_xlabel("x / mm")
    ax.set_ylabel("y / mm")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"Platform joint trajectories ({session.ground_truth_kind} ground truth)", fontsize=10)
    fig.subplots_adjust(left=0.12, right=0.97, top=0.92, bottom=0.11)
    return _png(fig)


def orientation_errors(session: EvaluatedSession) -> bytes:
    """Fig. 5: orientation error of each IMU over time, per filter."""
    fig = _figure(figsize=(8.0, 7.5))
    axes = fig.subplots(4, 1, sharex=True)
    for k, ax in enumerate(axes):
        for name, est in session.angles_deg.items():
            err = angle_error_deg(est[:, k], session.truth_angles_deg[:, k])
            ax.plot(session.t_s, err, color=FILTER_COLOURS.get(name), linewidth=0.7, label=FILTER_LABELS.get(name, name))
        ax.set_ylabel(f"{IMU_TITLES[k]} / °")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8, ncol=3)
    axes[-1].set_xlabel("t / s")
    fig.suptitle("Orientation errors", fontsize=10)
    fig.subplots_adjust(left=0.10, right=0.98, top=0.95, bottom=0.07, hspace=0.12)
    return _png(fig)


def orientation_boxplots(session: EvaluatedSession) -> bytes:
    """Fig. 6: orientation errors per IMU and filter; box p25-p75, whiskers 99.3 %."""
    fig = _figure(figsize=(10.0, 3.6))
    axes = fig.subplots(1, 4)
    names = list(session.angles_deg)
    for k, ax in enumerate(axes):
        data = [angle_error_deg(session.angles_deg[n][:, k], session.truth_angles_deg[:, k]) for n in names]
        _boxes(ax, data, [SHORT_FILTER_LABELS.get(n, n) for n in names], [FILTER_COLOURS.get(n, "0.5") for n in names])
        ax.set_title(IMU_TITLES[k], fontsize=9)
    axes[0].set_ylabel("orientation error / °")
    fig.subplots_adjust(left=0.06, right=0.99, top=0.92, bottom=0.10, wspace=0.30)
    return _png(fig)


def length_errors(session: EvaluatedSession) -> bytes:
    """Fig. 7: potentiometer length minus inverse kinematics of the ground-truth pose."""
    fig = _figure(figsize=(8.0, 5.5))
    axes = fig.subplots(3, 1, sharex=True)
    err = session.lengths_mm - session.truth_lengths_mm
    for k, ax in enumerate(axes):
        ax.plot(session.t_s, err[:, k], color=JOINT_COLOURS[k], linewidth=0.8)
        ax.set_ylabel(f"leg {k + 1} / mm")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t / s")
    fig.suptitle("Length errors (potentiometer − IK of ground truth)", fontsize=10)
    fig.subplots_adjust(left=0.10, right=0.98, top=0.93, bottom=0.09, hspace=0.12)
    return _png(fig)


def pose_error_series(session: EvaluatedSession, methods: list[str], title: str) -> bytes:
    """Figs. 8 and 10: x, y and γ errors over time for the given pose methods."""
    fig = _figure(figsize=(8.0, 6.5))
    axes = fig.subplots(3, 1, sharex=True)
    for method in methods:
        if method not in session.poses:
            continue
        est = session.poses[method]
        errs = (
            est[:, 0] - session.truth_pose[:, 0],
            est[:, 1] - session.truth_pose[:, 1],
            angle_error_deg(est[:, 2], session.truth_pose[:, 2]),
        )
        for ax, e in zip(axes, errs):
            ax.plot(session.t_s, e, color=METHOD_COLOURS.get(method), linewidth=0.7, label=method_label(method))
    for ax, label in zip(axes, AXIS_TITLES.values()):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1].set_xlabel("t / s")
    fig.suptitle(title, fontsize=10)
    fig.subplots_adjust(left=0.10, right=0.98, top=0.94, bottom=0.08, hspace=0.12)
    return _png(fig)


def pose_boxplots(session: EvaluatedSession, methods: list[str]) -> bytes:
    """Fig. 9: boxplots of x, y and γ errors per pose method."""
    methods = [m for m in methods if m in session.poses]
    fig = _figure(figsize=(10.0, 4.0))
    axes = fig.subplots(1, 3)
    for j, (ax, label) in enumerate(zip(axes, AXIS_TITLES.values())):
        data = []
        for m in methods:
            est = session.poses[m]
            if j < 2:
                data.append(est[:, j] - session.truth_pose[:, j])
            else:
                data.append(angle_error_deg(est[:, 2], session.truth_pose[:, 2]))
        _boxes(ax, data, [m.replace("_complementary", "_com").replace("_kalman", "_kal") for m in methods],
               [METHOD_COLOURS.get(m, "0.5") for m in methods])
        ax.set_ylabel(label)
        ax.tick_params(axis="x", labelrotation=30, labelsize=7)
    fig.subplots_adjust(left=0.06, right=0.99, top=0.96, bottom=0.22, wspace=0.28)
    return _png(fig)


def session_comparison(sessions: list[EvaluatedSession], methods: list[str]) -> bytes:
    """Several sessions side by side: x, y and γ error boxplots per session and method."""
    fig = _figure(figsize=(10.0, 4.2))
    axes = fig.subplots(1, 3)
    for j, (ax, label) in enumerate(zip(axes, AXIS_TITLES.values())):
        data, names, colours = [], [], []
        for s in sessions:
            for m in methods:
                if m not in s.poses:
                    continue
                est = s.poses[m]
                err = est[:, j] - s.truth_pose[:, j] if j < 2 else angle_error_deg(est[:, 2], s.truth_pose[:, 2])
                data.append(err)
                names.append(f"{s.label}\n{m}")
                colours.append(METHOD_COLOURS.get(m, "0.5"))
        _boxes(ax, data, names, colours)
        ax.set_ylabel(label)
        ax.tick_params(axis="x", labelrotation=60, labelsize=6)
    fig.subplots_adjust(left=0.06, right=0.99, top=0.96, bottom=0.27, wspace=0.28)
    return _png(fig)
