"""The report's "Stabilisation" section: the per-harmonic table (open, closed, attenuation), the
tilt RMS, the saturation line and the Welch PSD of both sessions overlaid. Built from
`hil.host.stabilization_recording.stabilization_section`'s dict."""

from __future__ import annotations

import io

import numpy as np

from hil.report.tables import Table, fmt

DPI = 110


def stabilization_table(section: dict) -> Table:
    m = section["metrics"]
    rows = [[f"{h['freq_hz']:g} Hz (order {i + 1})", fmt(h["open_deg"], 4), fmt(h["closed_deg"], 4),
             fmt(h["attenuation_db"], 1)] for i, h in enumerate(m["harmonics"])]
    o, c = m["rms_open_deg"], m["rms_closed_deg"]
    rms_db = 20 * np.log10(o / c) if o is not None and c is not None and o > 0 and c > 0 else None
    rows.append(["tilt RMS (all)", fmt(m["rms_open_deg"], 4), fmt(m["rms_closed_deg"], 4),
                 fmt(None if rms_db is None else float(rms_db), 1)])
    sat = m.get("saturation", {})
    config = (f"--stabilize {section['mode']}; open loop: {section['open_source']}; after {section['settle_s']:g} s "
              f"of settling; amplitude of the world tilt vector by LS line fit at k·f1, f1 = {section['f1_hz']:g} Hz")
    if sat:
        speeds = [v for v in sat["peak_speed_mm_s"] if v is not None]
        peak = max(speeds) if speeds else float("nan")
        config += (f"; saturation: {sat['stroke_clipped']} of {sat['setpoints']} setpoints clipped to stroke, "
                   f"{sat['speed_clipped']} to speed; actuators' peak speed {peak:.2f} mm/s "
                   f"(limit {min(sat['max_speed_mm_s']):g} mm/s{', EXCEEDED' if sat['speed_exceeded'] else ''})")
    if m.get("note"):
        config += f"; {m['note']}"
    return Table("Stabilisation: platform world tilt amplitude per harmonic / deg",
                 ["line", "open loop", "closed loop", "attenuation / dB"], rows, config)


def psd_png(section: dict) -> bytes:
    """Welch PSD of the platform's world tilt (roll + pitch), open and closed loop."""
    from matplotlib.figure import Figure  # matplotlib takes ~0.8 s to import: only a plot pays it

    fig = Figure(figsize=(7.5, 4.0))
    ax = fig.subplots()
    for key, label, color in (("open", "open loop", "tab:red"), ("closed", "closed loop", "tab:blue")):
        f, p = section["psd"][key]
        if len(f) > 1:
            ax.semilogy(f[1:], p[1:], label=label, color=color, linewidth=1)
    for h in section["metrics"]["harmonics"]:
        ax.axvline(h["freq_hz"], color="0.7", linestyle=":", linewidth=1)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("tilt PSD [deg²/Hz]")
    ax.set_title("platform world tilt (roll + pitch), Welch PSD")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()
