"""The direct kinematics along a drive motion, after the tripod paper's Figs. 2 and 3
(tripod-manipulator-kinematics): the platform's position (a) and rotation angles (b), the
coordinates of its articulation points (c) over time, and below them the convergence of every
step (iterations and residual), with the steps flagged singular or not converged marked.
Rendered with matplotlib's Agg backend through a `Figure` (no pyplot, no global state)."""

from __future__ import annotations

import io

import numpy as np

DPI = 110


def drive_png(t_s, pose_edge, pose_names, joints_mm, iterations=None, residual_mm=None, flagged=None,
              title: str = "") -> bytes:
    """PNG bytes. `pose_edge` (n, n_pose) in edge units (mm, degrees) under `pose_names`;
    `joints_mm` (n, n_joints, 3) the platform joints in the base frame; `flagged` (n,) bool.
    Without `iterations` (a recorded session's pose, not a solve) the convergence panel is left out."""
    from matplotlib.figure import Figure  # matplotlib takes ~0.8 s to import: only a plot pays it

    t = np.asarray(t_s, dtype=float)
    solved = iterations is not None
    fig = Figure(figsize=(8.0, 9.5 if solved else 7.5))
    axes = fig.subplots(4 if solved else 3, 1, sharex=True)
    ax_pos, ax_ang, ax_pts = axes[:3]
    for k, name in enumerate(pose_names):
        if name.endswith("_deg"):
            ax_ang.plot(t, pose_edge[:, k], label=name)
        else:  # about the start: a height of 100 mm would flatten millimetre motions
            start = float(pose_edge[0, k])
            label = name if abs(start) < 1e-6 else f"{name} − {start:.6g}"  # a zero start's float noise unprinted
            ax_pos.plot(t, pose_edge[:, k] - start, label=label)
    ax_pos.set_ylabel("platform position\nabout its start [mm]")
    ax_pos.set_title(title or "direct kinematics along the drive motion (Figs. 2-3)")
    ax_ang.set_ylabel("platform angles [deg]")
    colours = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
    for j in range(joints_mm.shape[1]):
        c = colours[j % len(colours)]
        for axis, style in zip("xyz", ("-", "--", ":")):
            ax_pts.plot(t, joints_mm[:, j, "xyz".index(axis)] - np.nanmean(joints_mm[:, j, "xyz".index(axis)]),
                        style, color=c, linewidth=1, label=f"B{j + 1} {axis}")
    ax_pts.set_ylabel("joint coordinates\nabout their mean [mm]")
    for ax in (ax_pos, ax_ang, ax_pts):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="x-small", ncol=3)
    if not solved:
        ax_pts.set_xlabel("t [s]")
        return _png(fig)
    ax_conv = axes[3]
    ax_conv.plot(t, iterations, color="tab:blue", drawstyle="steps-mid", label="iterations")
    ax_conv.set_ylabel("iterations per step")
    ax_res = ax_conv.twinx()
    with np.errstate(divide="ignore", invalid="ignore"):
        ax_res.semilogy(t, np.where(residual_mm > 0, residual_mm, np.nan), ".", color="tab:gray", markersize=2,
                        label="residual")
    ax_res.set_ylabel("residual [mm]")
    if np.any(flagged):
        for ax in (ax_pos, ax_ang, ax_conv):
            for x in t[flagged]:
                ax.axvline(x, color="tab:red", alpha=0.15, linewidth=1)
        ax_conv.text(0.01, 0.95, f"{int(np.sum(flagged))} steps flagged (singular or not converged)",
                     transform=ax_conv.transAxes, va="top", color="tab:red", fontsize="small")
    ax_conv.set_xlabel("t [s]")
    ax_conv.grid(True, alpha=0.3)
    return _png(fig)


def _png(fig) -> bytes:
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()
