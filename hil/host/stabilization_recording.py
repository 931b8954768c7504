"""A stabilised (or open-loop) session's recording as the stabilisation evaluation needs it: the
base's and the platform's world attitude (/sim/base), the controller's state (/stabilizer),
the true actuator lengths (/sim/truth), and the configuration that produced them; and the
report's `stabilization` section built from it (hil.core.evaluation.stabilization).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hil.core.evaluation.stabilization import DEFAULT_SETTLE_S, peak_speed_mm_s, stabilization_metrics, tilt_psd
from hil.core.rig import loads_rig
from hil.errors import HilError
from hil.host.base_truth import recorded_disturbance
from hil.host.mcap_json import read_topics
from hil.host.recorded import nan_if_null
from hil.host.stabilizer import TOPIC as STABILIZER_TOPIC

SIM_BASE_TOPIC = "/sim/base"
TRUTH_TOPIC = "/sim/truth"


class StabilizationError(HilError):
    """A stabilisation evaluation that cannot be made from the recordings given."""


@dataclass
class StabilizedRecording:
    path: Path
    rig_id: str
    mode: str  # the --stabilize mode, "none" for a session without the stabiliser
    f1_hz: float | None
    orders: tuple[int, ...]
    t_s: np.ndarray  # (N,) device time from the first /sim/base record
    base_deg: np.ndarray  # (N, 3) the base's world roll, pitch, yaw
    platform_deg: np.ndarray  # (N, 3) the platform's world roll, pitch, yaw
    truth_t_s: np.ndarray  # (M,)
    lengths_mm: np.ndarray  # (M, n_act) true actuator lengths
    max_speed_mm_s: np.ndarray  # (n_act,) the rig's limits
    last_state: dict | None  # the last /stabilizer message


def _session_setpoints(metadata) -> dict:
    text = metadata.get("session", {}).get("configuration")
    try:
        conf = json.loads(text) if isinstance(text, str) else (text or {})
    except ValueError:
        conf = {}
    return conf.get("setpoints") or {}


def read_stabilized(path) -> StabilizedRecording | None:
    """The recording's stabilisation data; None when it has no /sim/base (no moving base)."""
    path = Path(path)
    metadata, messages = read_topics(path, [SIM_BASE_TOPIC, STABILIZER_TOPIC, TRUTH_TOPIC])
    base = [m.data for m in messages if m.topic == SIM_BASE_TOPIC]
    if not base:
        return None
    rig_text = metadata.get("rig", {}).get("toml", "")
    rig = loads_rig(rig_text, f"{path} metadata rig.toml")
    setpoints = _session_setpoints(metadata)
    if not setpoints.get("f1_hz"):
        # a session on the moving base without --stabilize: the lines of the disturbance it ran on
        uav = recorded_disturbance(metadata, rig)
        if uav is not None:
            setpoints = {**setpoints, "f1_hz": uav.f1_hz, "orders": list(uav.orders)}
    t_us = np.array([m["t_us"] for m in base], dtype=np.int64)
    truth = [m.data for m in messages if m.topic == TRUTH_TOPIC]
    states = [m.data for m in messages if m.topic == STABILIZER_TOPIC]
    t0 = t_us[0]
    return StabilizedRecording(
        path=path, rig_id=rig.rig_id, mode=setpoints.get("stabilize", "none"),
        f1_hz=setpoints.get("f1_hz"), orders=tuple(setpoints.get("orders", ())),
        t_s=(t_us - t0) * 1e-6,
        base_deg=np.array([[nan_if_null(v) for v in m["base_rpy_deg"]] for m in base], dtype=float),
        platform_deg=np.array([[nan_if_null(v) for v in m["platform_rpy_deg"]] for m in base], dtype=float),
        truth_t_s=(np.array([m["t_us"] for m in truth], dtype=np.int64) - t0) * 1e-6,
        lengths_mm=np.array([[nan_if_null(v) for v in m["length_mm"]] for m in truth], dtype=float).reshape(len(truth), -1),
        max_speed_mm_s=np.array([a.max_speed_mm_s for a in rig.actuators]),
        last_state=states[-1] if states else None,
    )


def _harmonics_of(closed: StabilizedRecording, baseline: StabilizedRecording | None, f1_hz, orders):
    if f1_hz is not None:
        return float(f1_hz), tuple(orders)
    for rec in (closed, baseline):
        if rec is not None and rec.f1_hz:
            return float(rec.f1_hz), tuple(rec.orders)
    raise StabilizationError(f"{closed.path}: the session names no fundamental (it ran without --stabilize); "
                             "give a stabilised session, or its open-loop baseline with --baseline")


def saturation_of(rec: StabilizedRecording, settle_s: float) -> dict:
    """Clipped setpoints (stroke, speed) and the actuators' peak speed after settling vs limit."""
    keep = rec.truth_t_s >= settle_s
    peak = peak_speed_mm_s(rec.truth_t_s[keep], rec.lengths_mm[keep]) if keep.sum() > 1 else np.full(
        rec.max_speed_mm_s.shape, np.nan)
    state = rec.last_state or {}
    return {
        "setpoints": int(state.get("setpoints", 0)),
        "stroke_clipped": int(state.get("stroke_clips", 0)),
        "speed_clipped": int(state.get("speed_clips", 0)),
        "peak_speed_mm_s": [round(float(v), 4) for v in peak],
        "max_speed_mm_s": [float(v) for v in rec.max_speed_mm_s],
        "speed_exceeded": bool(np.any(peak > rec.max_speed_mm_s)),
    }


def stabilization_section(closed: StabilizedRecording, baseline: StabilizedRecording | None = None,
                          settle_s: float = DEFAULT_SETTLE_S, f1_hz=None, orders=(1, 2, 3)) -> dict:
    """{"metrics": metrics.json's `stabilization`, "psd": the spectra, "open_source": ...}."""
    if baseline is not None and baseline.rig_id != closed.rig_id:
        raise StabilizationError(f"--baseline {baseline.path}: recorded on rig {baseline.rig_id!r}, "
                                 f"the session {closed.path} on rig {closed.rig_id!r}")
    f1, orders = _harmonics_of(closed, baseline, f1_hz, orders)
    if baseline is not None:
        open_t, open_deg, open_source = baseline.t_s, baseline.platform_deg[:, :2], f"platform of {baseline.path.name}"
    else:
        open_t, open_deg, open_source = closed.t_s, closed.base_deg[:, :2], "the base's own attitude (same session)"
    metrics = stabilization_metrics(closed.t_s, closed.platform_deg[:, :2], open_t, open_deg, f1, orders,
                                    settle_s, saturation=saturation_of(closed, settle_s))
    f_c, p_c = tilt_psd(closed.t_s, closed.platform_deg[:, :2], settle_s)
    f_o, p_o = tilt_psd(open_t, open_deg, settle_s)
    return {"metrics": metrics, "open_source": open_source, "settle_s": settle_s, "mode": closed.mode,
            "psd": {"closed": (f_c, p_c), "open": (f_o, p_o)}, "f1_hz": f1}
