"""Replay with another rig file than the one recorded (issue 15, item 7): `hil replay --rig` and
`hil report --rig` evaluate a recording with, e.g., the rig `hil calibrate` wrote.

The recording's samples are counts: they mean something only for a rig of the same shape. So
the other rig must have the recorded rig's kind, bodies, actuators (names and ADC bits) and IMUs
(one on the same body, the same full-scale ranges, so the same counts are the same physical
values); its geometry, potentiometer calibration and IMU mounting may differ (that is what a
calibration changes). A mismatch is a one-line RigFileError naming the file and what differs.
"""

from __future__ import annotations

import hashlib

from hil.core.rig import Rig, RigFileError, resolve_rig


def rig_record(rig: Rig) -> dict:
    """metrics.json's `source.rig_file`: where the rig came from and the SHA-256 of its text."""
    return {"file": rig.source_path, "sha256": hashlib.sha256(rig.source_text.encode("utf-8")).hexdigest()}


def _differences(recorded: Rig, other: Rig) -> list[str]:
    a, b = recorded.mechanism, other.mechanism
    if a.kind != b.kind:
        return [f"kind {b.kind}, the recording's rig is {a.kind}"]
    out = []
    bodies_a, bodies_b = [x.name for x in a.bodies], [x.name for x in b.bodies]
    if bodies_a != bodies_b:
        out.append(f"bodies {', '.join(bodies_b)}, the recording's rig has {', '.join(bodies_a)}")
    acts_a, acts_b = [(x.name, x.adc_bits) for x in recorded.actuators], [(x.name, x.adc_bits) for x in other.actuators]
    if len(acts_a) != len(acts_b):
        out.append(f"{len(acts_b)} actuators, the recording's rig has {len(acts_a)}")
    else:
        out += [f"actuator {i + 1} is {n2} with {b2}-bit ADC, the recording's rig's is {n1} with {b1}-bit"
                for i, ((n1, b1), (n2, b2)) in enumerate(zip(acts_a, acts_b)) if (n1, b1) != (n2, b2)]
    if len(recorded.imus) != len(other.imus):
        out.append(f"{len(other.imus)} IMUs, the recording's rig has {len(recorded.imus)}")
    else:
        for i, (u, v) in enumerate(zip(recorded.imus, other.imus)):
            if u.body != v.body:
                out.append(f"IMU {i + 1} is on {v.body}, the recording's rig's on {u.body}")
            elif (u.accel_range_g, u.gyro_range_dps) != (v.accel_range_g, v.gyro_range_dps):
                out.append(f"IMU {i + 1} ranges ±{v.accel_range_g:g} g / ±{v.gyro_range_dps:g} °/s, the recording's "
                           f"rig's ±{u.accel_range_g:g} g / ±{u.gyro_range_dps:g} °/s")
    return out


def checked_replay_rig(recorded: Rig, path, session) -> Rig:
    """The rig file `path` (a path, or a shipped rig's name), refused unless its shape is the
    recorded rig's (module docstring)."""
    other = resolve_rig(path)
    diff = _differences(recorded, other)
    if diff:
        raise RigFileError(str(path), "--rig", f"does not fit the rig recorded in {session}: " + "; ".join(diff))
    return other
