"""SIM_DYNAMICS payloads of a force-limited plant's samples: per actuator the force (N) or torque
(N·m) the motion needed and the one the actuator gave, and which were held at their limit.

The plant (`plant_dynamics.ForceLimitedActuators`) keeps the last integration substep's efforts
of each sample in `PlantState.force_needed` / `force_got`; the unit is the kind's actuator type
(the kind's `generalised_force`: prismatic legs push with N, rotary cranks turn with N·m), the
same one as the rig's limit (`force_limit_n` or the torque key), so the message carries no unit
of its own.
"""

from __future__ import annotations

import numpy as np

from firmware_proto import messages as m

# An actuator the plant held at ±limit gives exactly the limit up to the solve's rounding; one
# that merely came close (within this share of the limit) was not held.
_HELD_RTOL = 1e-9


class DynamicsFrames:
    """The SIM_DYNAMICS payloads of one device's blocks of samples (`payloads`)."""

    MSG_ID = m.SimDynamics.MSG_ID

    def __init__(self, n_act: int, limit: float):
        self.limit = float(limit)
        key = m.SimDynamics.LAYOUT.key_of_counts({"n_act": n_act})
        self._key = key
        self._pack = m.SimDynamics.LAYOUT.shape(key).payload.pack
        self._bits = 1 << np.arange(n_act, dtype=np.int64)
        self._held_abs = self.limit * (1.0 - _HELD_RTOL)

    @classmethod
    def of_plant(cls, plant, n_act: int) -> "DynamicsFrames | None":
        """The frames of a plant with a force limit, None for a kinematic plant (nothing sent)."""
        dyn = plant.dynamics
        return None if dyn is None else cls(n_act, dyn.model.limit)

    def saturated_bits(self, got) -> np.ndarray:
        """(N,) Saturation bit-field of the efforts `got` (N, n_act): actuator k held at ±limit."""
        held = np.abs(np.asarray(got, dtype=float)) >= self._held_abs
        return held.astype(np.int64) @ self._bits

    def payloads(self, t_us, state) -> list[bytes] | None:
        """One payload per sample of the block `state` (PlantState over N instants) at the device
        times `t_us` (N,) (u32); None where the block carries no efforts."""
        needed, got = state.force_needed, state.force_got
        if needed is None or got is None or len(needed) == 0:
            return None
        # plain floats: a block is a few samples, where numpy's per-call cost would dominate
        t, key, pack, held = np.asarray(t_us, dtype=np.int64).tolist(), self._key, self._pack, self._held_abs
        needed, got = np.asarray(needed).tolist(), np.asarray(got).tolist()
        out = []
        for tj, nj, gj in zip(t, needed, got):
            bits = 0
            for k, g in enumerate(gj):
                if abs(g) >= held:
                    bits |= 1 << k
            out.append(pack(tj, key, *nj, *gj, bits))
        return out
