"""The emulated mechanism: actuators with an on-device length controller, and the true pose.

Pure and stepped by the caller (no I/O, no clocks, randomness only from the given generator),
so the Python emulator and the simavr virtual board share one plant:

    plant = Plant(rig, truth_geometry(rig, rng), rng)
    plant.set_targets([200.0, 250.0, 230.0])         # SET_TARGETS, mm (one per actuator)
    plant.step(0.005)                                # on-device controller drives the motors
    plant.step(0.005, drive=[40, -10, 0])            # or: external drive (the firmware's PWM)
    s = plant.state                                  # PlantState: pose, pose_dot, pose_ddot, ...
    block = plant.step_many([0.005] * 20)            # 20 loop iterations, kinematics vectorised

The mechanism is the rig's kind, reached only through its interface (hil.core.kinematics.interface):
as many actuators as the kind has, poses in its `pose_coordinates` (mm, rad).

Actuator model (per actuator, from the rig's `[[actuators]]`): the drive command d ∈ [−127, 127]
asks for velocity d/127 · max_speed_mm_s; the motor follows with a first-order lag
(`motor_tau_s`), solved exactly between drive updates; the length stops at the stroke ends.
The on-device length controller is a proportional law d = clip(kp · (target − length)), i.e.
full speed beyond `full_speed_error_mm`, updated once per loop iteration (`step`).

The true pose follows from the true lengths by the kind's Newton–Raphson (`forward_nr`, or its
plain-float form `forward_nr_float` for one sample; a kind with coupled coordinates from its
equivalent lengths, `forward_nr_lengths`, where it has it) on the *true* geometry, which may differ
from the rig's nominal geometry by joint position errors (`truth_geometry`), so length-based
estimators that use the nominal geometry see realistic errors (the paper measured −4…+2 mm).
Pose rate and acceleration are exact for the actuator model: with J = ∂L/∂pose,
L̇ = J·ṗ and L̈ = J·p̈ + ṗᵀ(∂²L/∂pose²)ṗ, solved for ṗ and p̈. A planar kind evaluates both
terms by central differences of its inverse kinematics (the numbers the emulator's pinned
output was recorded with); other kinds take J from their analytic `jacobian` and the curvature
ṗᵀ(∂²L/∂pose²)ṗ from the second central difference of `inverse` along ṗ.

The paper's workspace lies near a singularity, where a few tenths of a millimetre of joint
error can make commanded lengths unassemblable. There the plant jams, as a real linkage
binds: the actuators stall at their last assemblable lengths (`Plant.jams` counts it).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

from hil.errors import HilError
from hil.core.kinematics.interface import DK_OK, pose_from_edge, pose_names
from hil.devices.emulator.plant_dynamics import (
    ForceLimit,
    ForceLimitedActuators,
    coupled_pose_derivatives,
    has_coupled_coordinates,
)


# Central-difference steps of the planar pose (mm, mm, rad) for the Jacobian in `_pose_derivatives`.
_DIFF_H = np.array([1e-4, 1e-4, 1e-6])
_DIFF_STEP = np.diag(_DIFF_H)
_DIFF_SPAN = (2.0 * _DIFF_H)[None, :, None]
# Step (in units of the pose rate, i.e. seconds) of the directional second difference of the
# inverse kinematics along the pose rate, for the curvature term of the pose acceleration.
_CURVATURE_STEP_S = 1e-3


class PlantError(HilError):
    """The plant reached a state it cannot represent (e.g. forward kinematics diverged)."""


def leg_angles(geometry, pose) -> np.ndarray:
    """The true observable angles of the leg bodies (..., n), rad, in body order (planar 3-RPR:
    each leg's phi): the kind's `body_angles` without the platform's."""
    return geometry.body_angles(pose)[..., _leg_columns(geometry.bodies)]


@functools.lru_cache(maxsize=16)
def _leg_columns(bodies):
    """`leg_angles`' columns of `body_angles` for a kind's declared bodies: a slice where they
    are contiguous (a view: no fancy-index copy per block), else an index array."""
    columns = [i for i, (body, _) in enumerate((b, a) for b in bodies for a in b.angles) if body.role == "leg"]
    if not columns:
        return slice(0, 0)
    if columns == list(range(columns[0], columns[-1] + 1)):
        return slice(columns[0], columns[-1] + 1)
    return np.array(columns, dtype=np.intp)


def truth_geometry(rig, rng: np.random.Generator, joint_error_mm: float = 0.5):
    """The rig's nominal geometry with every joint coordinate displaced by N(0, joint_error_mm²).

    Every array field of the geometry whose name ends in `_mm` is a set of joint coordinates,
    of whatever dimension the kind has (planar (3, 2); spatial (6, 3): every joint moves in
    x, y and z); the kind's own constructor re-derives everything that depends on them."""
    nominal = rig.mechanism
    if joint_error_mm <= 0:
        return nominal
    changes = {}
    for f in dataclasses.fields(nominal):
        if f.init and f.name.endswith("_mm"):
            value = np.asarray(getattr(nominal, f.name), dtype=float)
            changes[f.name] = value + rng.normal(0.0, joint_error_mm, value.shape)
    return dataclasses.replace(nominal, **changes)


@dataclass
class ActuatorParams:
    motor_tau_s: float = 0.03
    full_speed_error_mm: float = 2.0
    deadband_mm: float = 0.05


def actuator_params(rig, default: ActuatorParams | None = None) -> list[ActuatorParams]:
    """Each actuator's length servo: the rig's `[[actuators]]` keys (motor_tau_s,
    full_speed_error_mm, deadband_mm) where given, else `default`'s (an L16's by default)."""
    d = default or ActuatorParams()
    return [ActuatorParams(d.motor_tau_s if a.motor_tau_s is None else a.motor_tau_s,
                           d.full_speed_error_mm if a.full_speed_error_mm is None else a.full_speed_error_mm,
                           d.deadband_mm if a.deadband_mm is None else a.deadband_mm) for a in rig.actuators]


@dataclass(frozen=True)
class PlantState:
    """The plant at one instant, or at N instants (every array then has a leading axis N)."""

    t_s: np.ndarray | float
    pose: np.ndarray  # the kind's pose coordinates, mm and rad
    pose_dot: np.ndarray  # mm/s, rad/s
    pose_ddot: np.ndarray  # mm/s², rad/s²
    lengths_mm: np.ndarray  # true lengths (what the potentiometers measure)
    length_rate_mm_s: np.ndarray
    drive: np.ndarray  # applied drive, -127..127 (int)
    targets_mm: np.ndarray
    stopped: np.ndarray | bool  # drive forced to zero (watchdog)
    geometry: object  # the true geometry the state refers to (sensor models need it)
    # the inverse kinematics' leg angles at `pose` (`leg_angles`; planar 3-RPR: each leg's phi),
    # when the plant evaluated them anyway (a planar block's derivatives); None otherwise
    inverse_angles_rad: np.ndarray | None = None
    # a force-limited plant (plant_dynamics): the actuator forces (N) or torques (N·m) the
    # motion asked for and those the actuators gave (equal unless saturated); None otherwise
    force_needed: np.ndarray | None = None
    force_got: np.ndarray | None = None


class Plant:
    """Actuated mechanism with true geometry `truth`. `step` advances it by `dt_s`;
    `step_many` advances through several sample instants at once (vectorised kinematics)."""

    # The on-device controller updates the drive once per loop iteration; between updates the
    # motor model is solved exactly, so a substep only needs to bound slow or idle loops.
    max_substep_s = 0.005
    scalar_solve_limit = 16

    def __init__(self, rig, truth=None, rng: np.random.Generator | None = None,
                 params: ActuatorParams | None = None, start_pose=None):
        self.rig = rig
        self.truth = rig.mechanism if truth is None else truth
        self.params = params or ActuatorParams()
        self.servo = actuator_params(rig, self.params)  # per actuator: the rig's keys over `params`
        self._servo_uniform = all(p == self.servo[0] for p in self.servo)
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._lo = [a.min_length_mm for a in rig.actuators]
        self._hi = [a.max_length_mm for a in rig.actuators]
        self._vmax = [a.max_speed_mm_s for a in rig.actuators]
        mech = self.truth
        self._planar = bool(mech.planar)
        self._n_pose = len(mech.pose_coordinates)
        if len(rig.actuators) != len(mech.actuators):
            raise PlantError(f"plant: rig {rig.rig_id!r} has {len(rig.actuators)} [[actuators]], its "
                             f"{mech.kind} mechanism {len(mech.actuators)}")
        # a spatial kind's batch Newton step costs about as much as a few plain-float solves
        self._scalar_limit = self.scalar_solve_limit if self._planar else 8
        self._float_nr = getattr(mech, "forward_nr_float", None)
        # the lengths alone, where the kind has that fast part of `inverse` (the same numbers)
        lengths = getattr(mech, "lengths", None)
        self._lengths = lengths if lengths is not None else (lambda pose: mech.inverse(pose).actuators)
        self._coupled = has_coupled_coordinates(mech)
        if self._coupled:
            # its one-sample NR is the batch form on one row: a block is cheaper in one batch call
            self._scalar_limit = 0
        # a kind with coupled coordinates: the plant's lengths are the rig's [[actuators]]
        # lengths (`lengths`), converted to the kind's actuator values for its NR
        self._to_actuators = getattr(mech, "actuators_from_lengths", None) if self._coupled else None
        # or, where the kind has it, its NR from those lengths directly (no round trip through
        # its actuator values)
        self._nr_lengths = getattr(mech, "forward_nr_lengths", None) if self._coupled else None
        self._length_jacobian = getattr(mech, "length_jacobian", mech.jacobian)
        # the actuators' force or torque limit, where the rig gives the kind's dynamic model
        # (a kind without coupled coordinates too, where its rig file enables the model)
        limit = ForceLimit.of_rig(rig)
        self.dynamics = None if limit is None else ForceLimitedActuators(mech, limit, self._lengths,
                                                                         self._length_jacobian)
        if start_pose is None:
            ws = rig.require("workspace", for_command="the emulated bench (it starts at the workspace centre)")
            start_pose = pose_from_edge(mech, [0.5 * (ws[k][0] + ws[k][1]) for k in pose_names(mech)])
        pose = np.asarray(start_pose, dtype=float)
        lengths = self._lengths(pose) if self._coupled else self.truth.inverse(pose).actuators
        self._length = [float(min(max(v, lo), hi)) for v, lo, hi in zip(lengths, self._lo, self._hi)]
        self._vel = [0.0] * len(self._length)
        self._acc = [0.0] * len(self._length)
        self._targets = list(self._length)
        self._drive = [0] * len(self._length)
        self._stopped = False
        self._controlled = True
        self._t_s = 0.0
        self.jams = 0
        self._pose = self._solve_pose(np.array(self._length), pose)
        self._pose_dot = np.zeros(self._n_pose)
        self._pose_ddot = np.zeros(self._n_pose)

    # --- inputs --------------------------------------------------------------------

    def set_targets(self, targets_mm) -> None:
        """Length setpoints for the on-device controller, clipped to the stroke."""
        self._targets = [float(min(max(t, lo), hi)) for t, lo, hi in zip(targets_mm, self._lo, self._hi)]

    def set_controlled(self, controlled: bool) -> None:
        """Run the on-device length controller (work modes with length control) or not (the
        motors then get no drive, as in the measuring-only modes)."""
        self._controlled = bool(controlled)

    def set_stopped(self, stopped: bool) -> None:
        """Force the drive to zero (the watchdog's action), or release it."""
        self._stopped = bool(stopped)

    # --- dynamics ------------------------------------------------------------------

    def _integrate(self, dt_s: float, drive) -> None:
        """Actuator ODE over dt_s in substeps (plain floats: one scalar per actuator). Under
        the on-device controller, d = clip(round(kp · (target − length))) each substep, or 0
        inside the deadband."""
        if dt_s < 0:
            raise ValueError(f"plant step dt_s={dt_s} is negative")
        n = max(1, math.ceil(dt_s / self.max_substep_s - 0.25))  # a loop's jitter adds no substep
        h = dt_s / n
        if self._servo_uniform:
            servo = self.servo[0] if self.servo else self.params
            tau = servo.motor_tau_s
            decay = math.exp(-h / tau)
            lag = 1.0 - decay
        else:  # per actuator (a rig whose [[actuators]] give their own servos)
            taus = [p.motor_tau_s for p in self.servo]
            decays = [math.exp(-h / t) for t in taus]
        if self._stopped or (drive is None and not self._controlled):
            fixed = [0] * len(self._length)
        elif drive is not None:
            fixed = [int(max(-127, min(127, v))) for v in drive]
        else:
            fixed = None
        if self._servo_uniform:
            kp = 127.0 / servo.full_speed_error_mm
            deadband = servo.deadband_mm
        for _ in range(n):
            lengths, vels, accs = [], [], []
            d = [] if fixed is None else fixed
            for k, (x0, v0, lo, hi, vmax) in enumerate(zip(self._length, self._vel, self._lo, self._hi, self._vmax)):
                if not self._servo_uniform:
                    servo = self.servo[k]
                    tau, decay = taus[k], decays[k]
                    lag = 1.0 - decay
                    kp, deadband = 127.0 / servo.full_speed_error_mm, servo.deadband_mm
                if fixed is None:
                    err = self._targets[k] - x0
                    if abs(err) < deadband:
                        dk = 0
                    else:
                        dk = round(kp * err)
                        dk = 127 if dk > 127 else -127 if dk < -127 else dk
                    d.append(dk)
                else:
                    dk = fixed[k]
                v_cmd = dk / 127.0 * vmax
                # exact solution of v' = (v_cmd - v)/tau over h
                v1 = v_cmd + (v0 - v_cmd) * decay
                x = x0 + v_cmd * h + (v0 - v_cmd) * tau * lag
                if x <= lo or x >= hi:
                    x = min(max(x, lo), hi)
                    if (x == lo and v1 < 0) or (x == hi and v1 > 0):
                        v1 = 0.0
                lengths.append(x)
                vels.append(v1)
                at_stop = (x == lo and v_cmd <= 0) or (x == hi and v_cmd >= 0)
                accs.append(0.0 if at_stop and v1 == 0.0 else (v_cmd - v1) / tau)
            if self.dynamics is not None:
                lengths, vels, accs = self._limit_forces(h, lengths, vels, accs)
            self._drive = d
            self._length, self._vel, self._acc = lengths, vels, accs
        self._t_s += dt_s

    def _limit_forces(self, h, lengths, vels, accs):
        """One substep of the velocity-lag model under the actuators' force limit, kept in the
        stroke (plant_dynamics.ForceLimitedActuators)."""
        lengths, vels, accs = self.dynamics.limit(h, self._length, self._vel, lengths, vels, accs)
        out_x, out_v = [], []
        for x, v, lo, hi in zip(lengths, vels, self._lo, self._hi):
            if x <= lo or x >= hi:
                x = min(max(x, lo), hi)
                if (x == lo and v < 0) or (x == hi and v > 0):
                    v = 0.0
            out_x.append(x)
            out_v.append(v)
        return out_x, out_v, accs

    def _snapshot(self):
        return (list(self._length), list(self._vel), list(self._acc), list(self._drive), self._t_s,
                self._pose, self._pose_dot, self._pose_ddot)

    def _restore(self, snap) -> None:
        (self._length, self._vel, self._acc, self._drive, self._t_s,
         self._pose, self._pose_dot, self._pose_ddot) = snap

    def step(self, dt_s: float, drive=None) -> PlantState:
        """Advance by dt_s. `drive` (−127..127 per actuator) overrides the on-device controller,
        as when real firmware computes the PWM.

        Lengths the true mechanism cannot assemble (commanded through a singularity) jam it:
        the actuators stall where they were, as a real linkage binds (counted in `jams`)."""
        if self.dynamics is not None:
            self.dynamics.refresh(self._pose, self._pose_dot, self._t_s)
        if self._advance_pose(dt_s, drive):
            pd, pdd, _ = self._pose_derivatives(self._pose[None], np.array([self._vel]), np.array([self._acc]))
            self._pose_dot, self._pose_ddot = pd[0], pdd[0]
        return self.state

    def _advance_pose(self, dt_s: float, drive) -> bool:
        """`step` without the pose derivatives: integrate the actuators and solve the true pose.
        False if the mechanism jammed (lengths restored, rates and pose derivatives zero)."""
        before = list(self._length)
        self._integrate(dt_s, drive)
        try:
            pose = self._solve_pose(np.array(self._length), self._pose)
        except PlantError:
            self.jams += 1
            self._length = before
            self._vel = [0.0] * len(self._length)
            self._acc = [0.0] * len(self._length)
            self._pose_dot = np.zeros(self._n_pose)
            self._pose_ddot = np.zeros(self._n_pose)
            return False
        self._pose = pose
        return True

    def step_many(self, dts_s) -> PlantState:
        """Advance through len(dts_s) consecutive steps under the on-device controller; the
        returned state holds every intermediate instant (leading axis N)."""
        dts = [float(v) for v in dts_s]
        snap = self._snapshot()
        if self.dynamics is not None:
            self.dynamics.refresh(self._pose, self._pose_dot, self._t_s)
        try:
            return self._step_many(dts)
        except PlantError:
            # a jam inside the block: redo it sample by sample as `step` does, where jams are
            # handled; the derivatives of the samples that moved are evaluated together (they
            # are per-sample numbers, the same as `step`'s)
            self._restore(snap)
            moved, t, poses, lengths, vel, acc, drive = [], [], [], [], [], [], []
            dyn, needed, got = self.dynamics, [], []
            for dt in dts:
                moved.append(self._advance_pose(dt, None))
                t.append(self._t_s)
                poses.append(self._pose)
                lengths.append(self._length)
                vel.append(self._vel)
                acc.append(self._acc)
                drive.append(self._drive)
                if dyn is not None:  # a jammed block's efforts too: where a weak actuator stalls matters most
                    needed.append(dyn.needed)
                    got.append(dyn.got)
            n = len(dts)
            poses, vel, acc, moved = np.array(poses), np.array(vel), np.array(acc), np.array(moved)
            pd, pdd = np.zeros((n, self._n_pose)), np.zeros((n, self._n_pose))
            if moved.any():
                pd[moved], pdd[moved], _ = self._pose_derivatives(poses[moved], vel[moved], acc[moved])
            self._pose_dot, self._pose_ddot = pd[-1].copy(), pdd[-1].copy()
            return PlantState(
                t_s=np.array(t), pose=poses, pose_dot=pd, pose_ddot=pdd, lengths_mm=np.array(lengths),
                length_rate_mm_s=vel, drive=np.array(drive, dtype=np.int64),
                targets_mm=np.array([self._targets] * n), stopped=np.full(n, self._stopped), geometry=self.truth,
                force_needed=np.array(needed) if dyn is not None else None,
                force_got=np.array(got) if dyn is not None else None)

    def _step_many(self, dts: list[float]) -> PlantState:
        n = len(dts)
        # plain lists per sample, one array conversion per quantity for the block
        t, lengths, vel, acc, drive, stopped = [], [], [], [], [], []
        needed, got = [], []
        integrate, dyn = self._integrate, self.dynamics
        for dt in dts:
            integrate(dt, None)
            t.append(self._t_s)
            lengths.append(self._length)  # _integrate makes new lists: no copy needed
            vel.append(self._vel)
            acc.append(self._acc)
            drive.append(self._drive)
            stopped.append(self._stopped)
            if dyn is not None:
                needed.append(dyn.needed)
                got.append(dyn.got)
        targets = np.array([self._targets] * n)  # SET_TARGETS cannot arrive inside a block
        t = np.array(t)
        vel = np.array(vel)
        acc = np.array(acc)
        drive = np.array(drive, dtype=np.int64)
        stopped = np.array(stopped, dtype=bool)
        if n <= self._scalar_limit:
            # few samples: the plain-float solver, warm-started sample to sample, is cheaper
            guess = self._pose
            rows = []
            if self._planar:
                for row in lengths:
                    guess = self._solve_pose(row, guess)
                    rows.append(guess)
            else:
                # a spatial Newton step costs more: start each sample from the last pose moved on
                # by its rate, which saves one step per sample (plain floats: the same products
                # as on the (n_pose,) arrays, without numpy's per-call cost)
                rate, guess = self._pose_dot.tolist(), guess.tolist()
                solve = (self._solve_pose_floats if self._float_nr is not None
                         else lambda row, start: tuple(self._solve_pose(row, np.array(start))))
                for row, dt in zip(lengths, dts):
                    pose = solve(row, [g + v * dt for g, v in zip(guess, rate)])
                    if dt > 0:
                        rate = [(p - g) / dt for p, g in zip(pose, guess)]
                    guess = pose
                    rows.append(pose)
            poses = np.array(rows)
            lengths = np.array(lengths)
        else:
            # start every sample from the last pose extrapolated with its rate: NR then needs
            # one or two steps instead of iterating the whole block from one stale guess
            lengths = np.array(lengths)
            t_rel = (t - t[0] + dts[0])[:, None]
            guesses = self._pose + self._pose_dot * t_rel
            poses = self._solve_poses(lengths, guesses)
        pd, pdd, angles = self._pose_derivatives(poses, vel, acc)
        self._pose, self._pose_dot, self._pose_ddot = poses[-1].copy(), pd[-1].copy(), pdd[-1].copy()
        return PlantState(t_s=t, pose=poses, pose_dot=pd, pose_ddot=pdd, lengths_mm=lengths,
                          length_rate_mm_s=vel, drive=drive, targets_mm=targets, stopped=stopped,
                          geometry=self.truth, inverse_angles_rad=angles,
                          force_needed=np.array(needed) if dyn is not None else None,
                          force_got=np.array(got) if dyn is not None else None)

    def _fk_failed(self, lengths) -> PlantError:
        return PlantError(
            f"plant: forward kinematics of the true geometry did not converge at t={self._t_s:.4f} s "
            f"for lengths {np.round(lengths, 3).tolist()} mm"
        )

    def _solve_pose_floats(self, lengths, guess) -> tuple:
        """`_solve_pose` through the kind's plain-float form: the pose as a tuple of floats."""
        if self._to_actuators is not None:
            lengths = tuple(float(v) for v in self._to_actuators(np.asarray(lengths, dtype=float)))
        pose, _, status, _ = self._float_nr(lengths, guess, 12)  # the interface's ForwardSample
        if status == DK_OK and all(map(math.isfinite, pose)):
            return pose
        raise self._fk_failed(np.asarray(lengths))

    def _solve_pose(self, lengths: np.ndarray, guess: np.ndarray) -> np.ndarray:
        if self._nr_lengths is not None:  # the block's solver on one row
            result = self._nr_lengths(np.asarray(lengths, dtype=float)[None], np.asarray(guess, dtype=float)[None], 12)
            pose, converged = result.pose[0], result.ok[0]
        elif self._float_nr is not None:  # one sample: the kind's plain-float form, where it has one
            return np.array(self._solve_pose_floats(lengths, guess))
        else:
            result = self.truth.forward_nr(lengths, guess, 12)
            pose, converged = result.pose, result.ok
        pose = np.asarray(pose, dtype=float)
        if not bool(np.all(converged)) or not np.all(np.isfinite(pose)):
            raise self._fk_failed(lengths)
        return pose

    def _solve_poses(self, lengths: np.ndarray, guess: np.ndarray) -> np.ndarray:
        shape = lengths.shape[:-1] + (self._n_pose,)
        guesses = guess if np.shape(guess) == shape else np.broadcast_to(guess, shape)
        if self._nr_lengths is not None:
            result = self._nr_lengths(lengths, guesses, 20)
        else:
            values = lengths if self._to_actuators is None else self._to_actuators(lengths)
            result = self.truth.forward_nr(values, guesses, 20)
        pose, converged = result.pose, result.ok
        if not bool(np.all(converged)):
            # far from every guess (a fast transient): retry those samples from their neighbours
            pose = np.array(pose)
            for i in np.flatnonzero(~np.asarray(converged)):
                start = pose[i - 1] if i > 0 else np.asarray(guess).reshape(-1, self._n_pose)[0]
                pose[i] = self._solve_pose(lengths[i], start)
            converged = np.ones(len(lengths), dtype=bool)
        if not bool(np.all(converged)) or not np.all(np.isfinite(pose)):
            bad = int(np.flatnonzero(~np.asarray(converged))[0]) if not np.all(converged) else 0
            raise self._fk_failed(lengths[bad])
        return np.asarray(pose, dtype=float)

    def _pose_derivatives(self, pose: np.ndarray, ldot: np.ndarray, lddot: np.ndarray):
        """(N, n_pose) pose rate and acceleration from (N, n_act) length rates and
        accelerations, and the leg angles at `pose` where they come as a by-product (planar),
        else None."""
        if not self._planar:
            return self._pose_derivatives_analytic(pose, ldot, lddot)
        # Central differences of the inverse kinematics: columns of J = dL/dpose (steps in mm,
        # mm, rad), then the second directional derivative of L along the pose rate.
        step = _DIFF_STEP
        probe = np.concatenate([pose[:, None, :] + step, pose[:, None, :] - step], axis=1)  # (N,6,3)
        L = self.truth.inverse(probe).actuators  # (N,6,3): probe j, leg i
        J = np.swapaxes((L[:, :3, :] - L[:, 3:, :]) / _DIFF_SPAN, 1, 2)
        pose_dot = np.linalg.solve(J, ldot[..., None])[..., 0]
        s = 1e-3
        probe2 = np.stack([pose + s * pose_dot, pose, pose - s * pose_dot], axis=1)  # (N,3,3)
        L2, angles2 = self.truth.inverse(probe2).actuators, leg_angles(self.truth, probe2)
        curvature = (L2[:, 0] - 2.0 * L2[:, 1] + L2[:, 2]) / (s * s)
        pose_ddot = np.linalg.solve(J, (lddot - curvature)[..., None])[..., 0]
        return pose_dot, pose_ddot, angles2[:, 1]

    def _pose_derivatives_analytic(self, pose: np.ndarray, ldot: np.ndarray, lddot: np.ndarray):
        """`_pose_derivatives` with the kind's analytic J; the curvature ṗᵀ(∂²L/∂pose²)ṗ is the
        second central difference of the inverse kinematics along ṗ (truncation O(s²|ṗ|⁴/L³),
        rounding about 1e-7 mm/s²: both far below the actuator model's accelerations)."""
        if self._coupled:
            return (*coupled_pose_derivatives(self.truth, self._lengths, pose, ldot, lddot, self._length_jacobian), None)
        J = self.truth.jacobian(pose)  # (N, n_act, n_pose)
        pose_dot = np.linalg.solve(J, ldot[..., None])[..., 0]
        s = _CURVATURE_STEP_S
        probe = np.stack([pose + s * pose_dot, pose, pose - s * pose_dot], axis=1)
        L = self._lengths(probe)  # (N, 3, n_act)
        curvature = (L[:, 0] - 2.0 * L[:, 1] + L[:, 2]) / (s * s)
        pose_ddot = np.linalg.solve(J, (lddot - curvature)[..., None])[..., 0]
        return pose_dot, pose_ddot, None

    @property
    def state(self) -> PlantState:
        return PlantState(
            t_s=self._t_s,
            pose=self._pose.copy(),
            pose_dot=self._pose_dot.copy(),
            pose_ddot=self._pose_ddot.copy(),
            lengths_mm=np.array(self._length),
            length_rate_mm_s=np.array(self._vel),
            drive=np.array(self._drive, dtype=np.int64),
            targets_mm=np.array(self._targets),
            stopped=self._stopped,
            geometry=self.truth,
            force_needed=None if self.dynamics is None else np.array(self.dynamics.needed),
            force_got=None if self.dynamics is None else np.array(self.dynamics.got),
        )
