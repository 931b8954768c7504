"""Plant: actuator limits, controller response, and a true pose consistent with the kinematics."""

import math

import numpy as np
import pytest

from hil.devices.emulator.plant import Plant, truth_geometry
from hil.core.kinematics import planar_3rpr
from hil.core.rig import resolve_rig


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("planar_3rpr_paper")


def test_truth_geometry_differs_by_the_configured_joint_error(rig):
    nominal = rig.mechanism
    errors = []
    for seed in range(40):
        g = truth_geometry(rig, np.random.default_rng(seed), 0.5)
        errors.append(np.concatenate([(g.base_joints_mm - nominal.base_joints_mm).ravel(),
                                      (g.platform_joints_mm - nominal.platform_joints_mm).ravel()]))
    rms = float(np.sqrt(np.mean(np.square(errors))))
    assert 0.4 < rms < 0.6
    assert truth_geometry(rig, np.random.default_rng(0), 0.0) is nominal


def test_actuators_respect_speed_and_stroke_limits(rig):
    plant = Plant(rig)
    plant.set_targets([1000.0, 0.0, 1000.0])  # beyond both stroke ends: clipped
    speeds, lengths = [], []
    for _ in range(800):
        s = plant.step(0.005)
        speeds.append(s.length_rate_mm_s)
        lengths.append(s.lengths_mm)
    speeds = np.abs(np.array(speeds))
    lengths = np.array(lengths)
    vmax = np.array([a.max_speed_mm_s for a in rig.actuators])
    assert np.all(speeds <= vmax + 1e-9)
    assert np.all(speeds.max(axis=0) > 0.95 * vmax)  # they do reach full speed
    lim = rig.length_limits_mm()
    assert np.all(lengths >= lim[:, 0] - 1e-9) and np.all(lengths <= lim[:, 1] + 1e-9)


def test_length_controller_settles_on_target(rig):
    plant = Plant(rig)
    target = planar_3rpr.inverse(rig.mechanism, [225.0, 150.0, math.radians(35.0)])[0]
    plant.set_targets(target)
    for _ in range(400):
        s = plant.step(0.005)
    assert np.max(np.abs(s.lengths_mm - target)) < plant.params.deadband_mm + 0.05
    assert np.max(np.abs(s.length_rate_mm_s)) < 0.5


def test_true_pose_solves_the_true_geometry_and_its_derivatives_match_finite_differences(rig):
    truth = truth_geometry(rig, np.random.default_rng(7), 0.5)
    plant = Plant(rig, truth)
    plant.set_targets(planar_3rpr.inverse(rig.mechanism, [222.0, 155.0, math.radians(32.0)])[0])
    dt = 0.001
    states = [plant.step(dt) for _ in range(300)]
    poses = np.array([s.pose for s in states])
    lengths = np.array([s.lengths_mm for s in states])
    np.testing.assert_allclose(planar_3rpr.inverse(truth, poses)[0], lengths, atol=1e-6)
    vel = np.array([s.pose_dot for s in states])
    acc = np.array([s.pose_ddot for s in states])
    fd_vel = (poses[2:] - poses[:-2]) / (2 * dt)
    fd_acc = (poses[2:] - 2 * poses[1:-1] + poses[:-2]) / dt**2
    assert np.max(np.abs(fd_vel - vel[1:-1])) < 2e-3 * max(1.0, np.abs(vel).max())
    # the actuator model's acceleration is continuous except at saturation changes
    err = np.abs(fd_acc - acc[1:-1])
    assert np.median(err) < 1e-2 * np.abs(acc).max()


def test_step_many_equals_repeated_steps(rig):
    a, b = Plant(rig), Plant(rig)
    targets = planar_3rpr.inverse(rig.mechanism, [218.0, 151.0, math.radians(30.0)])[0]
    a.set_targets(targets)
    b.set_targets(targets)
    dts = [0.005] * 40
    block = a.step_many(dts)
    singles = [b.step(dt) for dt in dts]
    np.testing.assert_allclose(block.lengths_mm, [s.lengths_mm for s in singles], atol=1e-12)
    np.testing.assert_allclose(block.pose, [s.pose for s in singles], atol=1e-8)
    np.testing.assert_allclose(block.pose_ddot, [s.pose_ddot for s in singles], rtol=1e-6, atol=1e-6)


def test_unassemblable_lengths_jam_the_plant_instead_of_inventing_a_pose(rig):
    plant = Plant(rig)
    # leg 1 extended, legs 2 and 3 retracted: forward_all finds no assembly of these lengths
    assert planar_3rpr.forward_all(rig.mechanism, [268.0, 168.0, 168.0]) == []
    plant.set_targets([268.0, 168.0, 168.0])
    for _ in range(600):
        s = plant.step(0.005)
    assert plant.jams > 0
    np.testing.assert_allclose(planar_3rpr.inverse(rig.mechanism, s.pose)[0], s.lengths_mm, atol=1e-6)


def test_watchdog_stop_forces_zero_drive(rig):
    plant = Plant(rig)
    plant.set_targets(planar_3rpr.inverse(rig.mechanism, [225.0, 150.0, math.radians(35.0)])[0])
    v0 = np.abs(plant.step(0.05).length_rate_mm_s)
    plant.set_stopped(True)
    for _ in range(40):
        s = plant.step(0.005)
    assert tuple(s.drive) == (0, 0, 0)
    # zero drive: the motor speed decays with the motor time constant
    decay = math.exp(-0.2 / plant.params.motor_tau_s)
    assert np.all(np.abs(s.length_rate_mm_s) <= v0 * decay * 1.001 + 1e-12)
