"""Replay's actuator-force section for a rig with a dynamic model (the 3-RPS, 3-RRS with masses
and an actuator limit): the forces the session's motion needed and the forces it got, and where
the actuators saturated.

From the recording itself when it has them: `/sim/dynamics`, the emulator's SIM_DYNAMICS per
sample (since protocol 2.1):
- needed: what the plant's on-device controller asked of each actuator (the force or torque of
  the acceleration it commanded, the last integration substep of the sample);
- got: what the actuator applied, held at ±limit where it saturated; the recorded Saturation
  bits say which actuator was held.
Older recordings (or a hardware session's, which has no plant to ask) fall back to a
recomputation through the one inverse dynamics (`hil.core.dynamics.inverse`, the virtual-work
form tested equal to the paper's Lagrangian) on the rig's nominal model:
- needed: along the motion the setpoints asked for (`/setpoint`, the targets the host sent on
  the device clock; each turned into a pose by the kind's NR, warm-started from the truth);
- got: along the simulation truth (the pose the emulated plant reached): what the true motion took;
  saturated where the need exceeds the limit.
The section's `source` ("recorded" or "recomputed") and `method` say which was used.
"""

from __future__ import annotations

import math

import numpy as np

from hil.core.dynamics.inverse import dynamic_model, track_forces
from hil.host.device_time import unwrap_u32
from hil.host.mcap_json import read_topics
from hil.host.recorded import ReplayError, nan_if_null

# At most this many points per series in metrics.json (the report's figure): a 80 s session at
# 200 Hz, the longest that replay evaluates in one pass, keeps every 8th sample.
MAX_SERIES_POINTS = 2000
DYNAMICS_TOPIC = "/sim/dynamics"


def _setpoint_track(path, rig, messages, truth_t_us, truth_pose):
    """(t_us (M,), pose (M, n_pose)) of the recorded setpoints: each target by NR from the
    truth at (or before) its instant."""
    if len(messages) < 3:
        return None
    mech = rig.mechanism
    t = np.array([m.data["t_us"] for m in messages], dtype=np.int64)
    targets = np.array([m.data["target_mm"] for m in messages], dtype=float)
    to_actuators = getattr(mech, "actuators_from_lengths", None)
    values = targets if to_actuators is None else to_actuators(targets)
    idx = np.clip(np.searchsorted(truth_t_us, t), 0, len(truth_t_us) - 1)
    guess = truth_pose[idx]
    fallback = np.nanmean(truth_pose, axis=0)
    guess = np.where(np.all(np.isfinite(guess), axis=1)[:, None], guess, fallback)
    res = mech.forward_nr(values, guess, 20)
    pose = np.where(res.ok[:, None], res.pose, np.nan)
    return t, pose


def recorded_dynamics(path, messages, n_act: int, t_us, t_device_us):
    """(needed (N, n_act), got (N, n_act), saturated bits (N,) int, matched (N,) bool) of the
    recorded /sim/dynamics on the samples' instants `t_us` (N,) (unwrapped; `t_device_us` as on
    the wire): NaN and 0 where a sample has no record. None when the recording has none. A
    record sized for another rig is refused naming it (the keys' types were checked by the
    reader, hil.host.mcap_json)."""
    if not messages:
        return None
    for m in messages:
        for key in ("force_needed", "force_got"):
            if len(m.data[key]) != n_act:
                raise ReplayError(f"{path}: topic {DYNAMICS_TOPIC} message {m.index}: {key} has {len(m.data[key])} "
                                  f"values, the rig has {n_act} actuators")
    t = np.array([m.data["t_us"] for m in messages], dtype=np.int64)
    # on the samples' clock as the truth is (hil.host.truth): the device's u32 time, unwrapped
    # with the samples' wrap offset
    t = unwrap_u32(t & 0xFFFFFFFF) + (int(t_us[0]) - int(t_device_us[0]))
    needed = np.array([[nan_if_null(v) for v in m.data["force_needed"]] for m in messages], dtype=float)
    got = np.array([[nan_if_null(v) for v in m.data["force_got"]] for m in messages], dtype=float)
    bits = np.array([m.data["saturated"] for m in messages], dtype=np.int64)
    order = np.argsort(t, kind="stable")
    t, needed, got, bits = t[order], needed[order], got[order], bits[order]
    t_us = np.asarray(t_us, dtype=np.int64)
    idx = np.clip(np.searchsorted(t, t_us), 0, len(t) - 1)
    matched = t[idx] == t_us
    n = len(t_us)
    out_needed = np.full((n, n_act), np.nan)
    out_got = np.full((n, n_act), np.nan)
    out_bits = np.zeros(n, dtype=np.int64)
    out_needed[matched], out_got[matched], out_bits[matched] = needed[idx[matched]], got[idx[matched]], bits[idx[matched]]
    return out_needed, out_got, out_bits, matched


def _stats(forces, names, limit):
    out = {}
    for k, name in enumerate(names):
        col = forces[:, k]
        finite = col[np.isfinite(col)]
        out[name] = {"peak_abs": float(np.max(np.abs(finite))) if finite.size else None,
                     "peak_share_of_limit": float(np.max(np.abs(finite)) / limit) if finite.size else None}
    return out


def _saturation(over, names, t_s):
    """Per actuator: saturated samples and the first instant (s from the session's start)."""
    out = {}
    for k, name in enumerate(names):
        hits = np.flatnonzero(over[:, k])
        out[name] = {"samples": int(hits.size), "first_t_s": float(t_s[hits[0]]) if hits.size else None}
    return out


def _series(values):
    return [[None if not math.isfinite(v) else round(float(v), 6) for v in row] for row in values]


def dynamics_section(path, rig, t_us, truth_pose, t_device_us=None, *, recompute: bool = True) -> dict | None:
    """The metrics.json `dynamics` section, or None for a rig without a dynamic model or a
    recording with neither /sim/dynamics nor (where `recompute`) setpoints. `t_us` (N,) the
    samples' device times (unwrapped; `t_device_us` as on the wire, default the same),
    `truth_pose` (N, n_pose) the truth at them in internal units (mm, rad); `recompute`: whether
    that truth is the plant's own motion (simulation truth), which the fallback needs."""
    mech = rig.mechanism
    model = dynamic_model(mech)
    if model is None:
        return None
    masses, limit = model
    t_us = np.asarray(t_us, dtype=np.int64)
    t_device_us = t_us if t_device_us is None else np.asarray(t_device_us, dtype=np.int64)
    names = [a.name for a in rig.actuators]
    _, messages = read_topics(path, ["/setpoint", DYNAMICS_TOPIC])
    setpoints = [m for m in messages if m.topic == "/setpoint"]
    dynamics = [m for m in messages if m.topic == DYNAMICS_TOPIC]
    t0 = t_us[0]
    t_s = (t_us - t0) * 1e-6
    recorded = recorded_dynamics(path, dynamics, len(names), t_us, t_device_us)
    if recorded is not None:
        needed, got, bits, matched = recorded
        over = (bits[:, None] >> np.arange(len(names))) & 1 == 1
        source = "recorded"
        method = (f"recorded by the emulator ({DYNAMICS_TOPIC}, SIM_DYNAMICS): needed = what the plant's controller "
                  "asked, got = what the actuators applied (held at the limit where saturated)")
        unmatched = int(np.count_nonzero(~matched))
        # a plant driven out of its model (a collapsed linkage) has no finite effort to report
        not_finite = int(np.count_nonzero(matched & ~np.all(np.isfinite(needed) & np.isfinite(got), axis=1)))
    elif not recompute:
        return None
    else:
        track = _setpoint_track(path, rig, setpoints, t_us, truth_pose)
        if track is None:
            return None
        got = track_forces(mech, masses, t_s, truth_pose, rig.gravity_base)
        t_set, pose_set = track
        needed_set = track_forces(mech, masses, (t_set - t0) * 1e-6, pose_set, rig.gravity_base)
        # the needed forces at the sample instants (the setpoints' grid is the host's 20 ms)
        needed = np.column_stack([np.interp(t_us, t_set, needed_set[:, k], left=np.nan, right=np.nan)
                                  for k in range(needed_set.shape[1])])
        over = np.abs(needed) > limit
        source = "recomputed"
        method = (f"recomputed (the recording has no {DYNAMICS_TOPIC}): virtual work on the rig's nominal model, "
                  "needed along the setpoints (NR poses), got along the truth")
        unmatched = not_finite = 0
    quantity, unit = getattr(mech, "generalised_force", ("force", "N"))
    saturated = np.any(over, axis=1)
    first = int(np.flatnonzero(saturated)[0]) if saturated.any() else None
    stride = max(1, math.ceil(len(t_us) / MAX_SERIES_POINTS))
    over_bits = over.astype(np.int64) @ (1 << np.arange(len(names), dtype=np.int64))
    return {
        "quantity": quantity, "unit": unit, "limit": limit, "masses_kg": list(masses),
        "source": source, "method": method, "samples_without_record": unmatched,
        "samples_not_finite": not_finite,
        "needed": _stats(needed, names, limit), "got": _stats(got, names, limit),
        "saturated_samples": int(saturated.sum()), "samples": int(len(t_us)),
        "first_saturated_t_s": None if first is None else float(t_s[first]),
        "saturated_by_actuator": _saturation(over, names, t_s),
        "series": {"t_s": [round(float(v), 6) for v in t_s[::stride]], "names": names,
                   "needed": _series(needed[::stride]), "got": _series(got[::stride]),
                   "saturated": [int(v) for v in over_bits[::stride]]},
    }


class RecordedDynamics:
    """The `dynamics` section of a recording replayed in blocks (hil.host.replay_stream): its
    /sim/dynamics messages `add`ed as the replay's one pass reads them, `section(n_samples)` at
    the end, with the same keys as `dynamics_section`'s recorded form (times from the first
    record; the series every k-th record, k doubled whenever it would pass MAX_SERIES_POINTS).
    A rig without a dynamic model takes nothing; a recording without the topic gets no section
    (a long recording made before it: the recomputation needs every sample's truth at once)."""

    def __init__(self, path, rig):
        self.path, self.mech = path, rig.mechanism
        self.model = dynamic_model(self.mech)
        self.names = [a.name for a in rig.actuators]
        n = len(self.names)
        self.peak_needed, self.peak_got = [-math.inf] * n, [-math.inf] * n
        self.per_count, self.per_first = [0] * n, [None] * n
        self.count = self.any_saturated = self.not_finite = 0
        self.first_any = self.t0 = None
        self.stride = 1
        self.series = {"t_s": [], "names": self.names, "needed": [], "got": [], "saturated": []}

    def add(self, message) -> None:
        """One /sim/dynamics TopicMessage (its keys' types checked by hil.host.mcap_json)."""
        if self.model is None:
            return
        doc, n = message.data, len(self.names)
        for key in ("force_needed", "force_got"):
            if len(doc[key]) != n:
                raise ReplayError(f"{self.path}: topic {DYNAMICS_TOPIC} message {message.index}: {key} has "
                                  f"{len(doc[key])} values, the rig has {n} actuators")
        needed = [nan_if_null(v) for v in doc["force_needed"]]
        got = [nan_if_null(v) for v in doc["force_got"]]
        bits = doc["saturated"]
        self.t0 = doc["t_us"] if self.t0 is None else self.t0
        t_s = (doc["t_us"] - self.t0) * 1e-6
        if not all(map(math.isfinite, needed + got)):
            self.not_finite += 1
        for k in range(n):
            if math.isfinite(needed[k]):
                self.peak_needed[k] = max(self.peak_needed[k], abs(needed[k]))
            if math.isfinite(got[k]):
                self.peak_got[k] = max(self.peak_got[k], abs(got[k]))
            if bits >> k & 1:
                self.per_count[k] += 1
                if self.per_first[k] is None:
                    self.per_first[k] = t_s
        if bits:
            self.any_saturated += 1
            if self.first_any is None:
                self.first_any = t_s
        if self.count % self.stride == 0:
            series = self.series
            series["t_s"].append(round(t_s, 6))
            series["needed"] += _series([needed])
            series["got"] += _series([got])
            series["saturated"].append(int(bits))
            if len(series["t_s"]) > MAX_SERIES_POINTS:
                for key in ("t_s", "needed", "got", "saturated"):
                    series[key] = series[key][::2]
                self.stride *= 2
        self.count += 1

    def section(self, n_samples: int | None = None) -> dict | None:
        if self.model is None or self.count == 0:
            return None
        masses, limit = self.model

        def stats(peaks):
            return {name: {"peak_abs": p if p >= 0 else None, "peak_share_of_limit": p / limit if p >= 0 else None}
                    for name, p in zip(self.names, peaks)}

        quantity, unit = getattr(self.mech, "generalised_force", ("force", "N"))
        samples = n_samples or self.count
        return {
            "quantity": quantity, "unit": unit, "limit": limit, "masses_kg": list(masses),
            "source": "recorded",
            "method": (f"recorded by the emulator ({DYNAMICS_TOPIC}, SIM_DYNAMICS), read in blocks: needed = what "
                       "the plant's controller asked, got = what the actuators applied (held at the limit where "
                       "saturated)"),
            "samples_without_record": max(0, samples - self.count), "samples_not_finite": self.not_finite,
            "needed": stats(self.peak_needed), "got": stats(self.peak_got),
            "saturated_samples": self.any_saturated, "samples": samples, "first_saturated_t_s": self.first_any,
            "saturated_by_actuator": {name: {"samples": c, "first_t_s": f}
                                      for name, c, f in zip(self.names, self.per_count, self.per_first)},
            "series": self.series,
        }


def dynamics_note(section: dict) -> str:
    """One line for replay's notes and the report: where the forces come from, the peak need
    against the limit, and the saturation flag (count, first time, per actuator)."""
    unit, limit = section["unit"], section["limit"]
    peaks = [v["peak_abs"] for v in section["needed"].values() if v["peak_abs"] is not None]
    peak = max(peaks) if peaks else float("nan")
    source = section.get("source", "recomputed")
    origin = ("recorded by the emulator" if source == "recorded"
              else "recomputed from the setpoints and the truth (no recorded forces)")
    verb = "needed" if source == "recorded" else "needs"
    head = (f"actuator {section['quantity']}s ({origin}): the motion {verb} up to {peak:.3g} {unit} "
            f"of the {limit:g} {unit} limit ({100 * peak / limit:.0f} %)")
    if section.get("samples_without_record"):
        head += f"; {section['samples_without_record']} samples without a recorded SIM_DYNAMICS"
    if section.get("samples_not_finite"):
        head += f"; {section['samples_not_finite']} samples whose recorded efforts are not finite (excluded)"
    if section["saturated_samples"]:
        per = section.get("saturated_by_actuator", {})
        detail = ", ".join(f"{name} {v['samples']} from {v['first_t_s']:.2f} s" for name, v in per.items() if v["samples"])
        return (head + f"; SATURATED in {section['saturated_samples']} of {section['samples']} samples from "
                f"t = {section['first_saturated_t_s']:.2f} s" + (f" ({detail})" if detail else "")
                + ": the actuators could not follow the trajectory")
    return head + "; no saturation"
