"""The actuator forces a trajectory needs, after the paper's Figs. 4-6 (dynamics-3rps-3rrs):
the generalised coordinates over time (Fig. 4) above the computed forces or torques (Figs.
5-6), the actuators' limit drawn where the rig gives one. Rendered with matplotlib's Agg
backend through a `Figure` (no pyplot, no global state)."""

from __future__ import annotations

import io

import numpy as np

DPI = 110


def forces_png(t_s, values, value_label: str, forces, force_label: str, names, limit=None, title: str = "") -> bytes:
    """PNG bytes: `values` (n, k) over `t_s` (n,) on top, `forces` (n, k) below; `limit` (in
    the forces' unit) drawn as ±limit lines and saturated samples marked."""
    from matplotlib.figure import Figure  # matplotlib takes ~0.8 s to import: only a plot pays it

    fig = Figure(figsize=(7.5, 6.0))
    top, bottom = fig.subplots(2, 1, sharex=True)
    for k, name in enumerate(names):
        top.plot(t_s, values[:, k], label=name)
        bottom.plot(t_s, forces[:, k], label=name)
    top.set_ylabel(value_label)
    top.set_title(title or "generalised coordinates (Fig. 4)")
    top.legend(loc="best", fontsize="small")
    top.grid(True, alpha=0.3)
    bottom.set_ylabel(force_label)
    bottom.set_xlabel("t [s]")
    bottom.grid(True, alpha=0.3)
    if limit is not None:
        peak = float(np.nanmax(np.abs(forces))) if np.size(forces) else 0.0
        # far below the limit the lines would flatten the curves: the limit is then only named
        if peak > 0.5 * limit:
            for sign in (1, -1):
                bottom.axhline(sign * limit, color="tab:red", linestyle="--", linewidth=1)
        over = np.abs(forces) > limit
        if over.any():
            rows, cols = np.nonzero(over)
            bottom.plot(np.asarray(t_s)[rows], forces[rows, cols], "rx", markersize=3, label="saturated")
        bottom.text(0.01, 0.97, f"actuator limit ±{limit:g} (peak {100 * peak / limit:.0f} % of it)",
                    transform=bottom.transAxes, va="top", color="tab:red", fontsize="small")
    bottom.set_title("computed forces (Figs. 5-6)" if "N·m" not in force_label else "computed torques (Figs. 5-6)")
    bottom.legend(loc="best", fontsize="small")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()
