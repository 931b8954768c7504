"""The moving base's recorded truth (issue 13, item 3): the emulator's SIM_BASE per sample, as
arrays, from the decoded received bytes (a live session's and a free run's alike); a recording
without it (a still base, hardware) has none.

Units as on the wire (edge units): degrees and mm. `base_rpy_deg` is the mount's world roll,
pitch, yaw (ZYX), `base_mm` its world position, `platform_rpy_deg` the camera platform's world
roll, pitch, yaw: what a stabiliser is judged on (hil.core.stabilization)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from urllib.parse import parse_qsl, urlsplit

import numpy as np

from hil.core.disturbance import UavParams, with_rpm
from hil.core.kinematics.interface import wrap_deg
from hil.host.device_time import unwrap_u32
from hil.host.recorded_samples import DecodedSamples

TOPIC = "/sim/base"  # where a session records it (hil.host.recording, "hil.SimBase")


@dataclass(frozen=True)
class BaseTruth:
    t_us: np.ndarray  # (M,) int64, on the samples' unwrapped device clock
    base_rpy_deg: np.ndarray  # (M, 3)
    base_mm: np.ndarray  # (M, 3)
    platform_rpy_deg: np.ndarray  # (M, 3)

    def on_samples(self, t_us) -> "BaseTruth":
        """The truth at the sample instants `t_us` (N,): the SIM_BASE with the same stamp (the
        emulator sends one per sample), NaN where a sample has none."""
        t = np.asarray(t_us, dtype=np.int64)
        i = np.clip(np.searchsorted(self.t_us, t), 0, max(len(self.t_us) - 1, 0))
        hit = (self.t_us[i] == t) if len(self.t_us) else np.zeros(len(t), dtype=bool)

        def pick(a):
            out = np.full((len(t), 3), np.nan)
            out[hit] = a[i[hit]]
            return out

        return BaseTruth(t, pick(self.base_rpy_deg), pick(self.base_mm), pick(self.platform_rpy_deg))


def base_truth(samples: DecodedSamples) -> BaseTruth | None:
    """The SIM_BASE frames of a decoded recording, or None where it has none."""
    table = samples.tables.get("SIM_BASE")
    if table is None or not len(table["t_us"]) or not len(samples.t_us):
        return None
    t = unwrap_u32(np.asarray(table["t_us"], dtype=np.int64)) + (samples.t_us[0] - samples.t_device_us[0])
    order = np.argsort(t, kind="stable")
    angles = lambda key: wrap_deg(np.asarray(table[key], dtype=float)[order])  # noqa: E731
    return BaseTruth(t[order], angles("base_rpy_deg"), np.asarray(table["base_mm"], dtype=float)[order],
                     angles("platform_rpy_deg"))


def recorded_disturbance(metadata: dict, rig) -> UavParams | None:
    """The moving base a session ran on, from its metadata: the emulator URL's `disturbance` and
    `disturbance-rpm` (`hil run --emulate --disturbance uav [--disturbance-rpm RPM]`) over the
    recorded rig's [disturbance.uav]; None for a still base or a port that is no emulator; the
    rig's table for an in-process device (whose URL carries no options: ask only with /sim/base
    recorded). Its `f1_hz` and `orders` are the lines a report measures."""
    conf = (metadata.get("session") or {}).get("configuration")
    if isinstance(conf, str):
        try:
            conf = json.loads(conf)
        except ValueError:
            return None
    port = conf.get("port") if isinstance(conf, dict) else None
    if not isinstance(port, str) or not port.startswith("emu://") or rig.uav is None:
        return None
    query = dict(parse_qsl(urlsplit(port).query))
    if "local" in query and "disturbance" not in query:
        # an in-process device (`local_device_url`): its URL carries no options; a caller that
        # found /sim/base in it takes the rig's table
        return rig.uav
    if query.get("disturbance") != "uav":
        return None
    rpm = query.get("disturbance-rpm")
    try:
        return rig.uav if rpm is None else with_rpm(rig.uav, float(rpm))
    except ValueError:
        return None


MOVING_BASE_NOTE = ("moving base (SIM_BASE): the platform's orientation truth is its world roll and pitch, what its "
                    "IMU observes; the pose truth stays the platform's relative to the base")


def world_platform_angles(rig, samples: DecodedSamples, angles_rad: np.ndarray) -> tuple[np.ndarray, bool]:
    """Body-angle truth (N, n_angles) rad at the samples with, on a moving base, the platform's
    roll and pitch columns replaced by its world ones (SIM_BASE): gravity gives an IMU its world
    tilt, not its tilt relative to a base that rocks. Unchanged (and False) on a still base."""
    truth = base_truth(samples)
    mech = rig.mechanism
    names = [b.angles for b in mech.bodies]
    j = next((k for k, b in enumerate(mech.bodies) if b.role == "platform"), None)
    if truth is None or j is None or names[j] != ("roll", "pitch"):
        return angles_rad, False
    col = sum(len(a) for a in names[:j])
    world = np.radians(truth.on_samples(samples.t_us).platform_rpy_deg)
    out = np.array(angles_rad, dtype=float)
    out[:, col:col + 2] = world[:, :2]
    return out, True
