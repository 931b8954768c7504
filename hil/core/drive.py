"""A drive motion of a rig's actuators and the direct kinematics along it, warm-started step by
step (the tripod paper's section 4.1: "received generalized coordinates of required accuracy
for one point in time, we can use them as an initial approximation to the next position").

The drive pattern is the paper's (section 4.2.1): the drive components move simultaneously,
one moves alternately. Here every actuator but the alternating one ramps smoothly from its home
value by `amplitude` of its stroke and back, (1 − cos 2πt/T)/2, and the alternating one swings
±amplitude twice over the duration, sin 4πt/T. Home values are the inverse kinematics of the
kind's home pose (`home_pose` where the kind has one: a loop file's assembly) or of the centre
of the rig's [workspace].

Every step reports its convergence: iterations, residual (mm) and the DK_* status. A kind with a
warm start in its own variables (`solve_direct(actuators, q)`, a loop file) is stepped in them;
any other through `forward_nr_float` from the previous pose. Pure functions over numpy arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hil.core.kinematics.interface import DK_OK, pose_from_edge, rotation_rpy


def home_pose(rig) -> np.ndarray:
    """The pose the drive motion starts from (mm, rad)."""
    mech = rig.mechanism
    home = getattr(mech, "home_pose", None)
    if home is not None:
        return np.asarray(home, dtype=float)
    names = [c.edge_name for c in mech.pose_coordinates]
    return pose_from_edge(mech, [sum(rig.workspace[n]) / 2 for n in names])


def drive_actuators(home_values, strokes, t_s, amplitude: float, alternate: int) -> np.ndarray:
    """Actuator values (n, n_act) of the drive pattern over times `t_s` (n,) (module docstring)."""
    t = np.asarray(t_s, dtype=float)
    phase = (t - t[0]) / (t[-1] - t[0]) if len(t) > 1 else np.zeros_like(t)
    ramp = 0.5 * (1.0 - np.cos(2.0 * np.pi * phase))
    swing = np.sin(4.0 * np.pi * phase)
    values = np.asarray(home_values, dtype=float) + amplitude * np.asarray(strokes, dtype=float) * ramp[:, None]
    values[:, alternate] = home_values[alternate] + amplitude * strokes[alternate] * swing
    return values


@dataclass
class DriveResult:
    """Per step: `pose` (n, n_pose) NaN where not solved, `iterations` (n,), `residual_mm` (n,),
    `status` (n,) DK_* bits, and `joints_mm` (n, n_joints, 3) the platform joints in the base frame."""

    pose: np.ndarray
    iterations: np.ndarray
    residual_mm: np.ndarray
    status: np.ndarray
    joints_mm: np.ndarray


def platform_joints(mech, pose) -> np.ndarray:
    """The platform joints (n_joints, 3) in the base frame at a pose: its frame's origin plus its
    rotation times the joints' platform coordinates (the interface's pose convention)."""
    p = np.asarray(getattr(mech, "platform_joints_mm", np.zeros((0, 3))), dtype=float)
    p = np.concatenate([p, np.zeros(p.shape[:-1] + (3 - p.shape[-1],))], axis=-1) if p.size else np.zeros((0, 3))
    if mech.planar:
        r = rotation_rpy(0.0, 0.0, pose[2])
        origin = np.array([pose[0], pose[1], 0.0])
    else:
        r = rotation_rpy(pose[3], pose[4], pose[5])
        origin = np.asarray(pose[:3], dtype=float)
    return p @ r.T + origin


class DriveStepper:
    """Direct kinematics step by step, each warm-started from the last solved one."""

    def __init__(self, mech, start_pose, iterations: int, tol_mm: float):
        self.mech, self.iterations, self.tol_mm = mech, iterations, tol_mm
        self.pose = np.asarray(start_pose, dtype=float)
        self._own = getattr(mech, "solve_direct", None)
        self.q = mech.solve_inverse(self.pose).q if self._own is not None else None

    def step(self, actuators) -> tuple[np.ndarray, int, float, int]:
        """(pose, iterations, residual mm, status) of one sample."""
        if self._own is not None:
            s = self._own(actuators, self.q, iterations=self.iterations, tol_mm=self.tol_mm)
            pose, iters, residual, status = s.pose, s.iterations, s.residual, s.status
            if status == DK_OK:
                self.q = s.q
        else:
            s = self.mech.forward_nr_float(list(map(float, actuators)), list(map(float, self.pose)),
                                           self.iterations, self.tol_mm)
            pose, iters, residual, status = np.array(s.pose, dtype=float), s.iterations, s.residual, s.status
            if status != DK_OK:
                pose = np.full_like(self.pose, np.nan)
        if status == DK_OK:
            self.pose = np.asarray(pose, dtype=float)
        return np.asarray(pose, dtype=float), int(iters), float(residual), int(status)


def solve_along(mech, actuators, start_pose, *, iterations: int = 20, tol_mm: float = 1e-10,
                on_step=None) -> DriveResult:
    """`DriveStepper` over every row of `actuators` (n, n_act); `on_step(i)` after each (progress)."""
    stepper = DriveStepper(mech, start_pose, iterations, tol_mm)
    n = len(actuators)
    poses = np.full((n, len(mech.pose_coordinates)), np.nan)
    iters = np.zeros(n, dtype=np.int64)
    residual = np.full(n, np.nan)
    status = np.zeros(n, dtype=np.int64)
    n_joints = len(getattr(mech, "platform_joints_mm", ()))
    joints = np.full((n, n_joints, 3), np.nan)
    for i, a in enumerate(actuators):
        poses[i], iters[i], residual[i], status[i] = stepper.step(a)
        if status[i] == DK_OK:
            joints[i] = platform_joints(mech, poses[i])
        if on_step is not None:
            on_step(i)
    return DriveResult(poses, iters, residual, status, joints)
