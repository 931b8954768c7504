"""The fast forms of the generalised scheme's (dynamics-3rps-3rrs, Fig. 3) motion on its
constraint, the mixin `ConstrainedMotionRS` of `_rs3.ThreeLegRS`: what the emulated plant asks
of a 3-RPS / 3-RRS every block (pose rates and accelerations from the legs' length rates and
accelerations, the bodies' motion for the IMUs) and every force-model refresh (the affine map
from the legs' accelerations to the actuator forces), in C (`_rs3_motion_c`).

Each is one call per block in place of a few dozen numpy calls on arrays of a few rows, where
numpy's per-call cost is the whole cost. The references stay where they are, over the kind's
interface: `hil.devices.emulator.plant_dynamics.coupled_pose_derivatives` and `affine_forces`
(which take these forms when the kind has them, through these names), and `ThreeLegRS.leg_motion`
with `_rs3._platform_rates` (`body_motion(form="reference")`); tests/emulator/
test_rs3_motion_fast.py checks them equal. Every method returns None when the library is not
built (or a sample's system is singular): the caller then takes the reference."""

from __future__ import annotations

import numpy as np

from hil.core.kinematics import _rs3_motion_c

# the C form's geometry blocks by geometry (joints' bytes): a few per process
_C_GEOMETRY: dict = {}
_BODY_LEGS: dict = {}  # a kind's `body_legs` as the C form's int32 array


class ConstrainedMotionRS:
    """Fast forms over `ThreeLegRS`'s geometry (base_joints_mm, platform_joints_mm, _axes,
    _radial, _char_mm) and hooks (_leg_chain, _actuator_per_length, actuators)."""

    def _motion_geometry(self) -> np.ndarray:
        key = (self.base_joints_mm.tobytes(), self.platform_joints_mm.tobytes())
        block = _C_GEOMETRY.get(key)
        if block is None:
            block = _rs3_motion_c.pack_geometry(self.base_joints_mm, self.platform_joints_mm, self._axes,
                                                self._radial, self._char_mm)
            block.setflags(write=False)
            _C_GEOMETRY[key] = block
        return block

    def pose_motion_of_lengths(self, pose, lengths_dot, lengths_ddot, step_s: float):
        """(pose_dot, pose_ddot) (N, 6) on the constraint of assembled poses (N, 6) whose
        equivalent leg lengths (`lengths`) move at `lengths_dot` (N, 3) mm/s and accelerate at
        `lengths_ddot` mm/s²: `coupled_pose_derivatives` of this kind's `lengths` and
        `length_jacobian`, the second difference with step `step_s`; None when the library is
        not built or a sample is singular."""
        if not _rs3_motion_c.available():
            return None
        return _rs3_motion_c.pose_derivatives(self._motion_geometry(), pose, lengths_dot, lengths_ddot, step_s)

    def affine_length_forces(self, masses_kg, gravity_mps2, pose, pose_dot, step_s: float):
        """(A (3, 3), b (3,)) with F = A L̈ + b the actuator forces (N) or torques (N·m) at one
        assembled pose (6,) and its rate, L̈ the equivalent legs' accelerations (mm/s²):
        `plant_dynamics.affine_forces` for this kind's `lengths`; None when the library is not
        built, the pose does not assemble or a system is singular."""
        if not _rs3_motion_c.available():
            return None
        geom = self._motion_geometry()
        pose = np.asarray(pose, dtype=float)
        L_m = _rs3_motion_c.independent_lengths(geom, pose[list(self.independent)])
        if L_m is None:
            return None
        per_m = self._actuator_per_length(L_m * 1000) * np.array(
            [1.0 if a.kind == "prismatic" else 1000.0 for a in self.actuators])
        chain = _rs3_motion_c.pack_chain(self._leg_chain(L_m, masses_kg))
        return _rs3_motion_c.affine_forces(geom, chain, masses_kg[0], per_m, gravity_mps2, pose, pose_dot, step_s)

    def _leg_angles_c(self, pose):
        """(θ, L) (..., 3) of `body_angles`' legs in one C call, or None when not built."""
        if not _rs3_motion_c.available():
            return None
        return _rs3_motion_c.leg_angles(self._motion_geometry(), pose)

    def _body_motion_c(self, pose, pose_dot, pose_ddot):
        """`body_motion`'s (rotations, ω, α) in two C calls around the kind's `_leg_body_angles`
        (the legs' motion and the platform's, then the bodies), or None when not built."""
        if not _rs3_motion_c.available():
            return None
        geom = self._motion_geometry()
        (theta, td, tdd), (L, Ld, Ldd), R, w, alpha = _rs3_motion_c.leg_motion(geom, pose, pose_dot, pose_ddot)
        ang, rate, acc = self._leg_body_angles(theta, td, tdd, L, Ld, Ldd)
        legs = _BODY_LEGS.get(self.body_legs)
        if legs is None:
            legs = _BODY_LEGS[self.body_legs] = np.array(self.body_legs, dtype=np.int32)
        return _rs3_motion_c.bodies(geom, legs, ang, rate, acc, R, w, alpha)
