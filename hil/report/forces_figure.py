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


def _runs(mask) -> list[tuple[int, int]]:
    """[start, stop) index ranges where `mask` (n,) is True."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], np.asarray(mask, dtype=np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def session_forces_png(section: dict) -> bytes:
    """PNG bytes of a replayed session's actuator forces (metrics.json's `dynamics` section, in
    the style of Figs. 5-6): per actuator what the motion needed (dashed) and what it got
    (solid), the limit as ±lines, and below them a bar per actuator where it saturated; the title says
    whether the forces were recorded by the emulator or recomputed by replay."""
    from matplotlib.figure import Figure

    series = section["series"]
    t = np.asarray(series["t_s"], dtype=float)
    needed = np.array([[np.nan if v is None else v for v in row] for row in series["needed"]], dtype=float)
    got = np.array([[np.nan if v is None else v for v in row] for row in series["got"]], dtype=float)
    limit, unit = section["limit"], section["unit"]
    n_act = len(series["names"])
    if "saturated" in series:
        over = (np.asarray(series["saturated"], dtype=np.int64)[:, None] >> np.arange(n_act)) & 1 == 1
    else:  # a metrics.json written before the saturation bits were kept
        over = np.abs(needed) > limit
    fig = Figure(figsize=(7.5, 4.8))
    ax, strip = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [4, 1]})
    colors = []
    for k, name in enumerate(series["names"]):
        (line,) = ax.plot(t, got[:, k], label=f"{name} got", zorder=3)
        ax.plot(t, needed[:, k], "--", color=line.get_color(), linewidth=1, label=f"{name} needed", zorder=2)
        colors.append(line.get_color())
    peak = float(np.nanmax(np.abs(needed))) if np.isfinite(needed).any() else 0.0
    # far below the limit the lines would flatten the curves: the limit is then only named
    if peak > 0.5 * limit or over.any():
        for sign in (1, -1):
            ax.axhline(sign * limit, color="tab:red", linestyle=":", linewidth=1.2, zorder=1)
    if over.any():
        # a need far beyond the limit would squash the curves the limit clips: the axis keeps
        # the got curves and the limit in view (the need's peak is in the text below)
        span = max(3.0 * limit, float(np.nanmax(np.abs(got))) * 1.2 if np.isfinite(got).any() else 0.0)
        if peak > span:
            ax.set_ylim(-span, span)
    # the saturation flag per actuator: a bar where it was held at its limit
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    for k, name in enumerate(series["names"]):
        runs = _runs(over[:, k])
        strip.broken_barh([(t[a], t[b - 1] - t[a] + dt) for a, b in runs], (k - 0.4, 0.8), color=colors[k])
    strip.set_yticks(range(n_act), series["names"], fontsize="small")
    strip.set_ylim(n_act - 0.5, -0.5)
    strip.set_ylabel("saturated", fontsize="small")
    strip.grid(True, axis="x", alpha=0.3)
    ax.text(0.99, 0.02, f"actuator limit ±{limit:g} {unit} (peak need {100 * peak / limit:.0f} % of it)",
            transform=ax.transAxes, va="bottom", ha="right", color="tab:red", fontsize="small")
    strip.set_xlabel("t [s]")
    ax.set_ylabel(f"{section['quantity']} [{unit}]")
    origin = "recorded by the emulator" if section.get("source") == "recorded" else "recomputed by replay"
    ax.set_title(f"actuator {section['quantity']}s, needed and got, {origin} (Figs. 5-6 style)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="x-small", ncol=2)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()
