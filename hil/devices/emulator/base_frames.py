"""The emulator's moving base (issue 13, item 3): the realised disturbance that the IMU bank
reads the world motion from, and the SIM_BASE truth sent after each sample's SIM_TRUTH.

SIM_BASE (firmware_proto/messages.toml) carries, for the sample with the same t_us, the mount's
world roll, pitch, yaw (ZYX, deg) and position (mm), and the platform's world roll, pitch, yaw:
R_W,platform = R_WB · R(pose), the pose being the platform's attitude relative to the base (the
spatial pose convention of hil.core.kinematics.interface). The base motion is evaluated at the
plant's instants (the disturbance is a function of the plant's time)."""

from __future__ import annotations

import numpy as np

from firmware_proto import messages as m
from hil.core.disturbance import UavDisturbance, UavParams, realise
from hil.core.kinematics.interface import rotation_rpy, rpy_of_rotation

# the disturbance's own generator: a fixed stream of the emulator's seed, so that adding it
# leaves every other draw of the emulator as it was
_STREAM = 13


class MovingBase:
    """A realised disturbance and the SIM_BASE payloads of a block."""

    MSG_ID = m.SimBase.MSG_ID

    def __init__(self, disturbance: UavDisturbance):
        self.disturbance = disturbance

    @classmethod
    def of_config(cls, params: UavParams | None, seed: int) -> "MovingBase | None":
        if params is None:
            return None
        return cls(realise(params, np.random.default_rng([int(seed), _STREAM])))

    def world_attitudes(self, t_s, pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(base rpy deg (N, 3), base position mm (N, 3), platform world rpy deg (N, 3)) at the
        plant's instants `t_s` (N,) for its poses (N, 6) relative to the base."""
        base = self.disturbance.at(t_s)
        pose = np.atleast_2d(pose)
        world = rpy_of_rotation(base.rotation @ rotation_rpy(pose[:, 3], pose[:, 4], pose[:, 5]))
        return np.degrees(base.rpy), base.position_mm, np.degrees(world)

    def payloads(self, t_us, t_s, pose) -> list[bytes]:
        """Each sample's SIM_BASE payload: `t_us` (N,) the samples' wire stamps."""
        base_rpy, base_mm, world = self.world_attitudes(t_s, pose)
        rows = np.column_stack([base_rpy, base_mm, world]).tolist()
        pack = m.SimBase.PAYLOAD_STRUCT.pack  # the generated layout: t_us, then the nine f32 in field order
        return [pack(int(t), *row) for t, row in zip(np.asarray(t_us).tolist(), rows)]
