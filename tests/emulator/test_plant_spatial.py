"""The 6-UPS plant: actuator limits, a true pose that closes the true legs, exact pose
derivatives, the IMU bank against hil.core.imu's reference, and jams at unreachable lengths.

Independent checks: leg lengths from scipy's rotations (not the kind's inverse), finite
differences of the pose track, and a multi-start Newton search for unreachable lengths."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hil.devices.emulator.imu_model import ImuBank, ImuModel, ImuNoise
from hil.devices.emulator.plant import Plant, truth_geometry
from hil.core.imu import ideal_readings
from hil.core.kinematics.interface import pose_from_edge
from hil.core.rig import resolve_rig


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("stewart_6ups_bench")


@pytest.fixture(scope="module")
def truth(rig):
    return truth_geometry(rig, np.random.default_rng(7), 0.5)


def _lengths(geom, pose) -> np.ndarray:
    """|t + R p_k − b_k| with R = Rz(yaw)·Ry(pitch)·Rx(roll) from scipy (intrinsic ZYX)."""
    pose = np.atleast_2d(pose)
    R = Rotation.from_euler("ZYX", pose[:, [5, 4, 3]]).as_matrix()  # (N, 3, 3)
    joints = pose[:, None, :3] + np.einsum("nij,kj->nki", R, geom.platform_joints_mm) - geom.base_joints_mm
    return np.linalg.norm(joints, axis=-1)


def _target(rig, edge_pose):
    return rig.mechanism.inverse(pose_from_edge(rig.mechanism, edge_pose)).actuators


def test_truth_geometry_moves_every_joint_in_three_dimensions(rig):
    nominal = rig.mechanism
    errors = []
    for seed in range(40):
        g = truth_geometry(rig, np.random.default_rng(seed), 0.5)
        errors.append(np.concatenate([g.base_joints_mm - nominal.base_joints_mm,
                                      g.platform_joints_mm - nominal.platform_joints_mm]))
    errors = np.array(errors)  # (40, 12, 3)
    rms_per_axis = np.sqrt(np.mean(errors ** 2, axis=(0, 1)))
    assert np.all((0.4 < rms_per_axis) & (rms_per_axis < 0.6))  # x, y and z alike
    assert truth_geometry(rig, np.random.default_rng(0), 0.0) is nominal


def test_plant_starts_at_the_workspace_centre_of_the_true_geometry(rig, truth):
    plant = Plant(rig, truth)
    s = plant.state
    centre = pose_from_edge(rig.mechanism, [sum(rig.workspace[c.edge_name]) / 2 for c in rig.mechanism.pose_coordinates])
    np.testing.assert_allclose(s.pose, centre, atol=1e-6)
    np.testing.assert_allclose(_lengths(truth, s.pose)[0], s.lengths_mm, atol=1e-6)
    assert s.pose_dot.shape == (6,) and s.drive.shape == (6,)


def test_actuators_respect_speed_and_stroke_limits_and_settle_on_target(rig, truth):
    plant = Plant(rig, truth)
    target = _target(rig, [12.0, -10.0, 212.0, 5.0, -4.0, 7.0])
    plant.set_targets(target)
    states = [plant.step(0.005) for _ in range(600)]
    speeds = np.abs([s.length_rate_mm_s for s in states])
    lengths = np.array([s.lengths_mm for s in states])
    vmax = np.array([a.max_speed_mm_s for a in rig.actuators])
    assert np.all(speeds <= vmax + 1e-9)
    assert speeds.max() > 0.95 * vmax.min()  # the largest move runs at full speed
    lim = rig.length_limits_mm()
    assert np.all(lengths >= lim[:, 0]) and np.all(lengths <= lim[:, 1])
    assert np.max(np.abs(states[-1].lengths_mm - target)) < plant.params.deadband_mm + 0.05
    assert plant.jams == 0


def test_stroke_ends_clip_the_targets(rig, truth):
    plant = Plant(rig, truth)
    plant.set_targets([1000.0] * 6)
    assert np.all(plant.state.targets_mm == rig.length_limits_mm()[:, 1])


def test_true_pose_closes_the_true_legs_and_its_derivatives_match_finite_differences(rig, truth):
    plant = Plant(rig, truth)
    plant.set_targets(_target(rig, [-8.0, 6.0, 196.0, -4.0, 3.0, -5.0]))
    dt = 0.001
    states = [plant.step(dt) for _ in range(400)]
    poses = np.array([s.pose for s in states])
    lengths = np.array([s.lengths_mm for s in states])
    np.testing.assert_allclose(_lengths(truth, poses), lengths, atol=1e-6, rtol=0)
    vel = np.array([s.pose_dot for s in states])
    acc = np.array([s.pose_ddot for s in states])
    fd_vel = (poses[2:] - poses[:-2]) / (2 * dt)
    fd_acc = (poses[2:] - 2 * poses[1:-1] + poses[:-2]) / dt ** 2
    scale_v = np.abs(vel).max(axis=0)
    assert np.all(scale_v > 0)
    assert np.all(np.abs(fd_vel - vel[1:-1]).max(axis=0) < 2e-3 * scale_v)
    # the actuator model's acceleration is continuous except where a leg's drive saturates
    err = np.abs(fd_acc - acc[1:-1])
    assert np.all(np.median(err, axis=0) < 1e-2 * np.abs(acc).max(axis=0))


@pytest.mark.parametrize("block", [4, 64])
def test_block_path_equals_repeated_steps(rig, truth, block):
    a, b = Plant(rig, truth), Plant(rig, truth)
    target = _target(rig, [10.0, 8.0, 205.0, 3.0, 5.0, -6.0])
    a.set_targets(target)
    b.set_targets(target)
    dts = [0.005] * block
    blocks = [a.step_many(dts) for _ in range(3)]
    singles = [b.step(dt) for _ in range(3) for dt in dts]
    np.testing.assert_allclose(np.concatenate([s.lengths_mm for s in blocks]), [s.lengths_mm for s in singles],
                               atol=1e-12)
    # both solve the legs to the solver's 1e-6 mm from different starts (the block's extrapolated)
    np.testing.assert_allclose(np.concatenate([s.pose for s in blocks]), [s.pose for s in singles], atol=1e-6)
    np.testing.assert_allclose(np.concatenate([s.pose_dot for s in blocks]), [s.pose_dot for s in singles],
                               rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(np.concatenate([s.pose_ddot for s in blocks]), [s.pose_ddot for s in singles],
                               rtol=1e-6, atol=1e-6)


def test_imu_bank_reads_the_reference_model_on_the_kinds_body_motion(rig, truth):
    plant = Plant(rig, truth)
    plant.set_targets(_target(rig, [12.0, -9.0, 210.0, 5.0, 4.0, -6.0]))
    plant.step_many([0.005] * 20)
    state = plant.step_many([0.005] * 30)  # moving and accelerating
    assert np.abs(state.pose_ddot).max() > 1.0
    models = [ImuModel(rig, i, np.random.default_rng(i), ImuNoise()) for i in range(len(rig.imus))]
    bank = ImuBank(models)
    motion = truth.body_motion(state.pose, state.pose_dot, state.pose_ddot)
    for j, (f_s, w_s) in enumerate(bank.ideal(state)):
        imu = rig.imus[j]
        acc = truth.point_motion(state.pose, state.pose_dot, state.pose_ddot, imu.body_index,
                                 imu.mount_point_body_mm)[2]
        f_ref, w_ref = ideal_readings(motion, imu.body_index, acc, rig.gravity_base, imu.R_body_sensor)
        np.testing.assert_allclose(f_s, f_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(w_s, np.degrees(w_ref), rtol=0, atol=1e-12)
    # at rest the accelerometers read −g in their frames and the gyros zero
    still = Plant(rig, truth).step_many([0.005] * 2)
    for j, (f_s, w_s) in enumerate(bank.ideal(still)):
        R = truth.inverse(still.pose).rotations[:, rig.imus[j].body_index] @ rig.imus[j].R_body_sensor
        np.testing.assert_allclose(f_s, np.einsum("nji,j->ni", R, -np.asarray(rig.gravity_base)), atol=1e-9)
        np.testing.assert_allclose(w_s, 0.0, atol=1e-9)


def test_imu_bank_draws_exactly_what_each_model_would(rig, truth):
    plant = Plant(rig, truth)
    plant.set_targets(_target(rig, [5.0, 5.0, 200.0, 2.0, 2.0, 2.0]))
    state = plant.step_many([0.005] * 10)
    dts = np.full(10, 0.005)
    bank = ImuBank([ImuModel(rig, i, np.random.default_rng(i), ImuNoise()) for i in range(7)])
    alone = [ImuModel(rig, i, np.random.default_rng(i), ImuNoise()) for i in range(7)]
    for raw, model in zip(bank.read(state, dts), alone):
        np.testing.assert_array_equal(raw, model.read(state, dts))


def test_unreachable_lengths_jam_the_plant_instead_of_inventing_a_pose(rig, truth):
    # alternate legs at both stroke ends: the platform would have to twist past every assembly
    target = np.array([268.0, 168.0, 268.0, 168.0, 268.0, 168.0])
    rng = np.random.default_rng(0)
    starts = np.column_stack([rng.uniform(-150, 150, (2000, 2)), rng.uniform(0, 300, 2000),
                              rng.uniform(-1.2, 1.2, (2000, 3))])
    assert not truth.forward_nr(target, starts, 200).ok.any()  # no start finds an assembly
    plant = Plant(rig, truth)
    plant.set_targets(target)
    for _ in range(300):
        s = plant.step(0.01)
    assert plant.jams > 0
    assert np.max(np.abs(s.lengths_mm - target)) > 5.0  # stalled short of the target
    np.testing.assert_allclose(_lengths(truth, s.pose)[0], s.lengths_mm, atol=1e-6)
    # a block that jams is redone sample by sample, with the same result
    blocked = Plant(rig, truth)
    blocked.set_targets(target)
    for _ in range(50):
        sb = blocked.step_many([0.01] * 6)
    assert blocked.jams > 0
    np.testing.assert_allclose(_lengths(truth, sb.pose), sb.lengths_mm, atol=1e-6)
