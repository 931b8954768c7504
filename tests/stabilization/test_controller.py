"""The stabiliser's parts against independent computations, and its loop on the emulator's plant."""

from __future__ import annotations

import numpy as np

from hil.core.kinematics.interface import rotation_rpy, rpy_of_rotation
from hil.core.rig import resolve_rig
from hil.core.stabilization import LengthLoop, limit_setpoint
from hil.core.stabilization.attitude import euler_rates, levelling_pose, tilt_of_specific_force
from hil.core.stabilization.harmonics import fit
from hil.devices.emulator.plant import ActuatorParams, Plant

from tests.stabilization import plant_loop


def test_levelling_pose_makes_the_platform_world_attitude_a_pure_yaw():
    rng = np.random.default_rng(0)
    for _ in range(20):
        roll, pitch, yaw = rng.uniform(-0.2, 0.2, 3)
        home = np.array([0, 0, 100, 0, 0, rng.uniform(-0.05, 0.05)])
        rel = levelling_pose(home, roll, pitch)
        world = rotation_rpy(roll, pitch, yaw) @ rotation_rpy(*rel[3:6])
        r, p, y = rpy_of_rotation(world)
        assert abs(r) < 1e-12 and abs(p) < 1e-12
        assert abs(y - (yaw + home[5])) < 1e-12


def test_euler_rates_invert_the_body_rates_and_tilt_reads_gravity():
    roll, pitch = 0.3, -0.2
    w = plant_loop.body_rates(roll, pitch, 0.7, -1.1)
    assert np.allclose(euler_rates(roll, pitch, w), (0.7, -1.1), atol=1e-12)
    f = rotation_rpy(roll, pitch, 0.4).T @ [0, 0, 9.8]
    assert np.allclose(tilt_of_specific_force(f), (roll, pitch), atol=1e-12)


def test_length_loop_response_is_the_plant_actuator_model_at_each_harmonic():
    rig = resolve_rig("tripod_gimbal")
    params = ActuatorParams(motor_tau_s=0.005, full_speed_error_mm=2.0, deadband_mm=0.0)
    rate = 200.0
    plant = Plant(rig, None, np.random.default_rng(0), params, start_pose=plant_loop.HOME)
    home = np.array(plant.state.lengths_mm)
    a = rig.actuators[0]
    loop = LengthLoop(a.max_speed_mm_s / params.full_speed_error_mm, params.motor_tau_s, 1 / rate,
                      a.max_speed_mm_s, a.min_length_mm, a.max_length_mm)
    freqs = np.array([12.0, 24.0, 36.0])
    t = np.arange(0, 3.0, 1 / rate)
    amp = 0.3  # mm: the integer drive's steps (1/127 of full speed) are small beside it
    x = []
    for ti in t:
        x.append(plant.state.lengths_mm[0])
        target = home.copy()
        target[0] += amp * np.sin(2 * np.pi * freqs * ti).sum()
        plant.set_targets(target)
        plant.step(1 / rate)
    x = np.array(x) - home[0]
    sel = t > 0.5
    got, _ = fit(t[sel], x[sel], freqs)
    # the targets' phasors are amp*(0 - j) (a sine); the loop maps them by its response
    want = loop.response(freqs) * (-1j * amp)
    assert np.allclose(got, want, atol=0.02 * amp)


def test_setpoints_are_clipped_to_stroke_and_speed_and_the_clipping_is_reported():
    rig = resolve_rig("tripod_gimbal")
    loops = [LengthLoop(50, 0.005, 0.005, a.max_speed_mm_s, a.min_length_mm, a.max_length_mm) for a in rig.actuators]
    prev = np.array([50, 50, 50, 206, 206, 206.0])
    want = np.array([85, 50.2, 50, 206, 206, 150.0])
    got, stroke, speed = limit_setpoint(want, prev, 0.005, loops)
    assert stroke.tolist() == [True, False, False, False, False, True]
    assert speed.tolist() == [True, False, False, False, False, True]
    assert np.allclose(got, [50.5, 50.2, 50, 206, 206, 205.5])


def _amplitudes(t, world_deg, settle_s):
    sel = t > settle_s
    ph, _ = fit(t[sel], world_deg[sel], plant_loop.F1 * np.array([1.0, 2.0, 3.0]))
    return np.abs(ph)  # (2 axes, 3 orders), deg


def test_closed_loop_on_the_plant_attenuates_every_order_against_the_open_loop_of_the_same_seed():
    t, open_deg, _ = plant_loop.run(duration_s=4.0, harmonic=False)
    t, closed_deg, stab = plant_loop.run(duration_s=4.0, harmonic=True)
    a_open = _amplitudes(t, open_deg, 1.5)
    a_closed = _amplitudes(t, closed_deg, 1.5)
    # the open loop: the platform holds, so it rides the base's own lines
    assert np.allclose(a_open, plant_loop.AMP_DEG, rtol=0.02)
    # the figure: >= 20 dB at the fundamental, >= 10 dB at the second order
    assert np.all(a_closed[:, 0] < a_open[:, 0] / 10)
    assert np.all(a_closed[:, 1] < a_open[:, 1] / np.sqrt(10))
    assert stab.stroke_clips == 0 and stab.speed_clips == 0


def test_attitude_filter_removes_a_gyro_bias_and_follows_a_slow_tilt():
    from hil.core.stabilization.attitude import ComplementaryAttitude

    att = ComplementaryAttitude(1.0)
    bias = np.radians([0.5, -0.4, 0.3])
    rate = 1 / 200
    for i in range(int(30 / rate)):
        t = i * rate
        r, p = 0.05 * np.sin(0.3 * t), 0.03 * np.cos(0.2 * t)
        w = plant_loop.body_rates(r, p, 0.015 * np.cos(0.3 * t), -0.006 * np.sin(0.2 * t)) + bias
        att.update(t, w, rotation_rpy(r, p, 0.0).T @ [0, 0, 9.8])
    # a plain complementary filter would stand off by bias * tau = 0.5 deg
    assert abs(att.roll - r) < np.radians(0.02) and abs(att.pitch - p) < np.radians(0.02)


def test_slow_lengths_between_solves_are_the_inverse_kinematics_of_the_levelling_pose():
    from hil.core.stabilization import HarmonicStabilizer, StabilizerConfig

    rig = resolve_rig("tripod_gimbal")
    loops = [LengthLoop(50, 0.005, 0.005, a.max_speed_mm_s, a.min_length_mm, a.max_length_mm) for a in rig.actuators]
    stab = HarmonicStabilizer(rig.mechanism, plant_loop.HOME, loops, StabilizerConfig(f1_hz=12.0))
    for roll_deg in np.linspace(-2.0, 2.0, 401):  # 0.01 deg steps: solved every tenth, extrapolated between
        stab.slow = np.radians([roll_deg, -0.6 * roll_deg])
        want = rig.mechanism.inverse(levelling_pose(plant_loop.HOME, *stab.slow)).actuators
        assert np.allclose(stab.slow_lengths(), want, atol=1e-4)  # the setpoints resolve 1 um


def test_a_disturbance_beyond_the_actuators_speed_is_reported_as_saturation():
    # 30x the shipped lines: the second order alone asks ~1 m/s of the slides (limit 100 mm/s)
    t, closed_deg, stab = plant_loop.run(duration_s=2.0, harmonic=True, scale=30.0)
    assert stab.speed_clips > 0.5 * stab.setpoints - plant_loop.StabilizerConfig(f1_hz=12.0).warmup_samples
    _, _, calm = plant_loop.run(duration_s=2.0, harmonic=True)
    assert calm.speed_clips == 0
