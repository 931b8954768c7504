"""Replay's actuator-force section for a rig with a dynamic model (the 3-RPS, 3-RRS with masses
and an actuator limit): the forces the session's commanded motion needed and the forces its
true motion took, and where the first exceeded the actuators' limit (saturation).

Both come from the recording, through the one inverse dynamics (`hil.core.dynamics.inverse`,
the virtual-work form tested equal to the paper's Lagrangian) on the rig's nominal model:
- needed: along the motion the setpoints asked for (`/setpoint`, the targets the host sent on
  the device clock; each turned into a pose by the kind's NR, warm-started from the truth);
- got: along the simulation truth (the pose the emulated plant reached, which saturates its
  actuators at the limit as hardware would): what the mechanism's true motion took.
The emulator's own per-substep forces stay inside it: carrying them on the wire would change
the protocol (its schema hash is in every INFO), and with it every pinned emulator output.
"""

from __future__ import annotations

import math

import numpy as np

from hil.core.dynamics.inverse import dynamic_model, track_forces
from hil.host.mcap_json import read_topics

# At most this many points per series in metrics.json (the report's figure): a 80 s session at
# 200 Hz, the longest that replay evaluates in one pass, keeps every 8th sample.
MAX_SERIES_POINTS = 2000


def _setpoint_track(path, rig, truth_t_us, truth_pose):
    """(t_us (M,), pose (M, n_pose)) of the recorded setpoints: each target by NR from the
    truth at (or before) its instant."""
    _, messages = read_topics(path, ["/setpoint"])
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


def _stats(forces, names, limit):
    out = {}
    for k, name in enumerate(names):
        col = forces[:, k]
        finite = col[np.isfinite(col)]
        out[name] = {"peak_abs": float(np.max(np.abs(finite))) if finite.size else None,
                     "peak_share_of_limit": float(np.max(np.abs(finite)) / limit) if finite.size else None}
    return out


def _series(values):
    return [[None if not math.isfinite(v) else round(float(v), 6) for v in row] for row in values]


def dynamics_section(path, rig, t_us, truth_pose) -> dict | None:
    """The metrics.json `dynamics` section, or None for a rig without a dynamic model or a
    recording without setpoints. `t_us` (N,) the samples' device times, `truth_pose` (N, n_pose)
    the truth at them in internal units (mm, rad)."""
    mech = rig.mechanism
    model = dynamic_model(mech)
    if model is None:
        return None
    masses, limit = model
    t_us = np.asarray(t_us, dtype=np.int64)
    track = _setpoint_track(path, rig, t_us, truth_pose)
    if track is None:
        return None
    t0 = t_us[0]
    got = track_forces(mech, masses, (t_us - t0) * 1e-6, truth_pose, rig.gravity_base)
    t_set, pose_set = track
    needed_set = track_forces(mech, masses, (t_set - t0) * 1e-6, pose_set, rig.gravity_base)
    # the needed forces at the sample instants (the setpoints' grid is the host's 20 ms)
    needed = np.column_stack([np.interp(t_us, t_set, needed_set[:, k], left=np.nan, right=np.nan)
                              for k in range(needed_set.shape[1])])
    names = [a.name for a in rig.actuators]
    quantity, unit = getattr(mech, "generalised_force", ("force", "N"))
    over = np.abs(needed) > limit
    saturated = np.any(over, axis=1)
    first = int(np.flatnonzero(saturated)[0]) if saturated.any() else None
    stride = max(1, math.ceil(len(t_us) / MAX_SERIES_POINTS))
    return {
        "quantity": quantity, "unit": unit, "limit": limit, "masses_kg": list(masses),
        "method": "virtual work on the rig's nominal model: needed along the setpoints (NR poses), got along the truth",
        "needed": _stats(needed, names, limit), "got": _stats(got, names, limit),
        "saturated_samples": int(saturated.sum()), "samples": int(len(t_us)),
        "first_saturated_t_s": None if first is None else float((t_us[first] - t0) * 1e-6),
        "series": {"t_s": [round(float(v), 6) for v in ((t_us[::stride] - t0) * 1e-6)], "names": names,
                   "needed": _series(needed[::stride]), "got": _series(got[::stride])},
    }


def dynamics_note(section: dict) -> str:
    """One line for replay's notes and the report: the peak need against the limit, and the
    saturation flag."""
    unit, limit = section["unit"], section["limit"]
    peaks = [v["peak_abs"] for v in section["needed"].values() if v["peak_abs"] is not None]
    peak = max(peaks) if peaks else float("nan")
    head = (f"actuator {section['quantity']}s: the commanded motion needs up to {peak:.3g} {unit} "
            f"of the {limit:g} {unit} limit ({100 * peak / limit:.0f} %)")
    if section["saturated_samples"]:
        return (head + f"; SATURATED in {section['saturated_samples']} of {section['samples']} samples from "
                f"t = {section['first_saturated_t_s']:.2f} s: the actuators could not follow the trajectory")
    return head + "; no saturation"
