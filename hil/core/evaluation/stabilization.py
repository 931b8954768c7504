"""How much of the base's vibration the gimbal removed: from the platform's world roll and pitch
of a closed-loop session and of an open-loop reference.

Per harmonic k·f1: the platform's tilt amplitude, the least-squares line fit at k·f1 over the
session after the controller's settling time (roll and pitch each fitted beside a straight line,
so a slow manoeuvre does not leak into the lines; the amplitude is the tilt vector's,
√(|roll_k|² + |pitch_k|²)); open and closed; attenuation 20·log10(open / closed) dB. The
broadband figure is the RMS of the platform's world tilt √(roll² + pitch²) over the same window
(level is the goal: everything that is not level counts, lines and manoeuvres included). The
spectrum is Welch's PSD (scipy.signal.welch, Hann, 50 % overlap) of roll and pitch, summed.

The open-loop reference is, in order of preference, the platform of a `--stabilize none`
session (same rig and seed: the same base motion), else the base's own attitude in the same
session (what a rigidly mounted camera would see). Units: s and deg at this edge.
"""

from __future__ import annotations

import math

import numpy as np

from hil.core.stabilization.harmonics import fit

DEFAULT_SETTLE_S = 3.0


def _window(t_s, tilt_deg, settle_s):
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(tilt_deg, dtype=float)
    keep = (t - t[0] >= settle_s) & np.all(np.isfinite(y), axis=1)
    return t[keep], y[keep]


def line_amplitudes_deg(t_s, tilt_deg, freqs_hz, settle_s: float = DEFAULT_SETTLE_S) -> np.ndarray:
    """(K,) the tilt amplitude (deg) at each frequency: `tilt_deg` (N, 2) roll, pitch."""
    t, y = _window(t_s, tilt_deg, settle_s)
    if t.size < _min_samples(freqs_hz):
        return np.full(len(freqs_hz), math.nan)
    ph, _ = fit(t, y, freqs_hz)
    return np.sqrt(np.sum(np.abs(ph) ** 2, axis=0))


def tilt_rms_deg(t_s, tilt_deg, settle_s: float = DEFAULT_SETTLE_S) -> float:
    _, y = _window(t_s, tilt_deg, settle_s)
    return float(np.sqrt(np.mean(np.sum(y ** 2, axis=1)))) if y.size else math.nan


def tilt_psd(t_s, tilt_deg, settle_s: float = DEFAULT_SETTLE_S, segment_s: float = 4.0):
    """(f Hz, PSD deg²/Hz) of roll + pitch by Welch's method."""
    from scipy.signal import welch

    t, y = _window(t_s, tilt_deg, settle_s)
    if t.size < 16:
        return np.zeros(0), np.zeros(0)
    fs = 1.0 / float(np.median(np.diff(t)))
    nper = int(min(t.size, max(16, round(segment_s * fs))))
    f, p = welch(y - y.mean(axis=0), fs=fs, nperseg=nper, axis=0)
    return f, p.sum(axis=1)


def attenuation_db(open_deg: float, closed_deg: float) -> float:
    if not (open_deg > 0 and closed_deg > 0):
        return math.nan
    return 20.0 * math.log10(open_deg / closed_deg)


def stabilization_metrics(closed_t_s, closed_deg, open_t_s, open_deg, f1_hz: float, orders,
                          settle_s: float = DEFAULT_SETTLE_S, saturation: dict | None = None) -> dict:
    """metrics.json's `stabilization` section: `harmonics` [{freq_hz, open_deg, closed_deg,
    attenuation_db}], `rms_open_deg`, `rms_closed_deg`, and `saturation` when given; a figure that
    cannot be measured is None, with a `note` saying why."""
    freqs = [f1_hz * k for k in orders]
    a_open = line_amplitudes_deg(open_t_s, open_deg, freqs, settle_s)
    a_closed = line_amplitudes_deg(closed_t_s, closed_deg, freqs, settle_s)
    out = {
        "harmonics": [
            {"freq_hz": float(f), "open_deg": _number(o), "closed_deg": _number(c),
             "attenuation_db": _number(attenuation_db(o, c))}
            for f, o, c in zip(freqs, a_open, a_closed)
        ],
        "rms_open_deg": _number(tilt_rms_deg(open_t_s, open_deg, settle_s)),
        "rms_closed_deg": _number(tilt_rms_deg(closed_t_s, closed_deg, settle_s)),
    }
    short = [name for name, t, y in (("closed", closed_t_s, closed_deg), ("open", open_t_s, open_deg))
             if _window(t, y, settle_s)[0].size < _min_samples(freqs)]
    if short:
        # a recording cut short (a recovered session, a --duration under the settling time):
        # the lines cannot be fitted; null in metrics.json, never NaN, and said so
        out["note"] = (f"not measured: the {' and '.join(short)} loop has fewer than {_min_samples(freqs)} finite "
                       f"samples after the {settle_s:g} s settling time")
    if saturation is not None:
        out["saturation"] = {k: ([_number(x) for x in v] if k == "peak_speed_mm_s" else v)
                             for k, v in saturation.items()}
    return out


def _min_samples(freqs) -> int:
    # the line fit's unknowns per axis (a straight line and a sine/cosine pair per line), four samples each
    return 4 * (1 + 2 * len(freqs))


def _number(value):
    """A finite float, else None (JSON null): metrics.json holds no NaN."""
    value = float(value)
    return value if math.isfinite(value) else None


def peak_speed_mm_s(t_s, lengths_mm) -> np.ndarray:
    """(n_act,) each actuator's peak |dL/dt| (mm/s) from its sampled lengths (N, n_act)."""
    t = np.asarray(t_s, dtype=float)
    L = np.asarray(lengths_mm, dtype=float)
    if t.size < 2:
        return np.full(L.shape[-1], math.nan)
    v = np.diff(L, axis=0) / np.diff(t)[:, None]
    return np.nanmax(np.abs(v), axis=0)
