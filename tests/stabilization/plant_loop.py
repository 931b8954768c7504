"""A closed loop without transport: the emulator's plant (its actuator model and the tripod's
loop-closure kinematics) under a base rotating by known harmonics, the stabiliser fed with the
exact base IMU readings and its targets applied at the sample they were computed for."""

from __future__ import annotations

import math

import numpy as np

from hil.core.kinematics.interface import rotation_rpy, rpy_of_rotation
from hil.core.rig import resolve_rig
from hil.core.stabilization import HarmonicStabilizer, LengthLoop, StabilizerConfig
from hil.devices.emulator.plant import ActuatorParams, Plant

G = 9.80665
F1 = 12.0
AMP_DEG = np.array([[0.5, 0.2, 0.08], [0.5, 0.2, 0.08]])  # roll, pitch per order
PHASE = np.array([[0.3, 1.0, 2.0], [1.5, 0.2, 0.7]])
HOME = np.array([0.0, 0.0, 100.0, 0.0, 0.0, 0.0])
PARAMS = ActuatorParams(motor_tau_s=0.005, full_speed_error_mm=2.0, deadband_mm=0.002)


def base_attitude(t, scale=1.0):
    """(roll, pitch), (their rates): the harmonics (AMP_DEG times `scale`) plus a slow 2 deg
    manoeuvre."""
    r, rd = np.zeros(2), np.zeros(2)
    amp = np.radians(AMP_DEG) * scale
    for k in range(3):
        w = 2 * np.pi * F1 * (k + 1)
        r += amp[:, k] * np.sin(w * t + PHASE[:, k])
        rd += amp[:, k] * w * np.cos(w * t + PHASE[:, k])
    wm = 2 * np.pi * 0.1
    r += math.radians(2) * np.array([math.sin(wm * t), math.cos(1.3 * wm * t)])
    rd += math.radians(2) * np.array([wm * math.cos(wm * t), -1.3 * wm * math.sin(1.3 * wm * t)])
    return r, rd


def body_rates(roll, pitch, roll_dot, pitch_dot):
    """Body rates of a ZYX attitude with constant yaw (the inverse of the Euler kinematics)."""
    return np.array([roll_dot, math.cos(roll) * pitch_dot, -math.sin(roll) * pitch_dot])


def run(duration_s=6.0, rate_hz=200.0, harmonic=True, trim_gain=0.0, seed=0, model_params=PARAMS, scale=1.0):
    """(t (N,), platform world roll/pitch (N, 2) deg, stabiliser)."""
    rig = resolve_rig("tripod_gimbal")
    period = 1.0 / rate_hz
    plant = Plant(rig, None, np.random.default_rng(seed), PARAMS, start_pose=HOME)
    loops = [LengthLoop(a.max_speed_mm_s / model_params.full_speed_error_mm, model_params.motor_tau_s, period,
                        a.max_speed_mm_s, a.min_length_mm, a.max_length_mm) for a in rig.actuators]
    stab = HarmonicStabilizer(rig.mechanism, HOME, loops, StabilizerConfig(f1_hz=F1, trim_gain=trim_gain),
                              harmonic=harmonic)
    rng = np.random.default_rng(seed + 1)
    ts, world, prev = [], [], None
    for i in range(int(duration_s * rate_hz)):
        t = i * period
        (r, p), (rd, pd) = base_attitude(t, scale)
        rb = rotation_rpy(r, p, 0.0)
        stab.observe_base(t, body_rates(r, p, rd, pd) + rng.normal(0.0, 1e-3, 3), rb.T @ [0.0, 0.0, G])
        rp = rb @ rotation_rpy(*plant.state.pose[3:6])
        if prev is not None:
            d = prev.T @ rp
            w = np.array([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]]) / (2 * period)
            stab.observe_platform(t, w, rp.T @ [0.0, 0.0, G])
        prev = rp
        ts.append(t)
        world.append(rpy_of_rotation(rp)[:2])
        targets = stab.targets(t)[0] if (harmonic or trim_gain) else stab.hold()
        plant.set_targets(targets)
        plant.step(period)
    return np.array(ts), np.degrees(np.array(world)), stab
