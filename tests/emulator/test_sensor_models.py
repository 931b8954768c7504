"""MPU-9250 and potentiometer models against the rig's conventions and the kinematics."""

import math

import numpy as np
import pytest

from hil.devices.emulator.faults import ByteFaults
from hil.devices.emulator.imu_model import INT16_MAX, INT16_MIN, ImuBank, ImuModel, ImuNoise
from hil.devices.emulator.plant import Plant, PlantState
from hil.devices.emulator.pot_model import PotModel, PotNoise
from hil.devices.emulator.timing import PAPER_RATE_HZ, SampleScheduler, work_cost_us
from hil.core.kinematics import planar_3rpr
from hil.core.rig import STANDARD_GRAVITY_MPS2, accel_angle, body_rate, length_to_pot, resolve_rig


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("planar_3rpr_paper")


def _moving_state(rig):
    plant = Plant(rig)
    plant.set_targets(planar_3rpr.inverse(rig.mechanism, [228.0, 156.0, math.radians(40.0)])[0])
    return plant.step_many([0.005] * 60)


def test_static_ideal_imu_reads_gravity_and_eq3_recovers_the_true_body_angle(rig):
    state = Plant(rig).state
    angles, _, _ = planar_3rpr.body_motion(rig.mechanism, state.pose, state.pose_dot, state.pose_ddot)
    for i in range(4):
        model = ImuModel(rig, i, np.random.default_rng(i), ImuNoise().scaled(0.0))
        raw = model.read(state, 0.005)
        accel = raw[:3] * rig.imus[i].accel_lsb_mps2
        assert abs(np.linalg.norm(accel) - STANDARD_GRAVITY_MPS2) < 3 * rig.imus[i].accel_lsb_mps2
        angle = float(accel_angle(rig, i, accel))
        truth = angles[rig.imus[i].body_index]
        assert abs(math.remainder(angle - truth, 2 * math.pi)) < math.radians(0.02)
        assert np.all(raw[3:] == 0)


def test_bank_matches_each_model_computed_with_point_kinematics(rig):
    state = _moving_state(rig)
    models = [ImuModel(rig, i, np.random.default_rng(i)) for i in range(4)]
    for model, (f_s, w_s) in zip(models, ImuBank(models).ideal(state)):
        f_ref, w_ref = model.ideal(state)
        np.testing.assert_allclose(f_s, f_ref, atol=1e-9)
        np.testing.assert_allclose(w_s, w_ref, atol=1e-9)


def test_gyro_reads_the_body_rate_through_the_mounting(rig):
    state = _moving_state(rig)
    _, rate, _ = planar_3rpr.body_motion(rig.mechanism, state.pose, state.pose_dot, state.pose_ddot)
    for i in range(4):
        raw = ImuModel(rig, i, np.random.default_rng(0), ImuNoise().scaled(0.0)).read(state, 0.005)
        rate_dps = body_rate(rig, i, raw[:, 3:] * rig.imus[i].gyro_lsb_dps)
        np.testing.assert_allclose(rate_dps, np.degrees(rate[:, rig.imus[i].body_index]),
                                   atol=rig.imus[i].gyro_lsb_dps)


def test_white_noise_and_quantisation_have_the_configured_size(rig):
    state = Plant(rig).state
    noise = ImuNoise(accel_white_mps2=0.05, gyro_white_dps=0.2, accel_bias_mps2=0, gyro_bias_dps=0,
                     accel_drift_mps2_per_sqrt_s=0, gyro_drift_dps_per_sqrt_s=0, accel_scale_error=0,
                     gyro_scale_error=0)
    model = ImuModel(rig, 0, np.random.default_rng(3), noise)
    many = PlantState(**{**state.__dict__, "pose": np.tile(state.pose, (4000, 1)),
                         "pose_dot": np.zeros((4000, 3)), "pose_ddot": np.zeros((4000, 3)),
                         "length_rate_mm_s": np.zeros((4000, 3))})
    raw = model.read(many, np.full(4000, 0.005))
    assert raw.dtype == np.int16
    accel_std = raw[:, :3].std(axis=0) * rig.imus[0].accel_lsb_mps2
    gyro_std = raw[:, 3:].std(axis=0) * rig.imus[0].gyro_lsb_dps
    np.testing.assert_allclose(accel_std, 0.05, rtol=0.08)
    np.testing.assert_allclose(gyro_std, 0.2, rtol=0.08)


def test_readings_saturate_at_the_full_scale_range(rig):
    state = Plant(rig).state
    violent = PlantState(**{**state.__dict__, "pose_ddot": np.array([80000.0, -90000.0, 400.0]),
                            "pose_dot": np.array([0.0, 0.0, 9.0])})
    raw = ImuModel(rig, 3, np.random.default_rng(0), ImuNoise().scaled(0.0)).read(violent, 0.005)
    assert raw.min() >= INT16_MIN and raw.max() <= INT16_MAX
    imu = rig.imus[3]
    accel_full = min(32767, imu.accel_range_g * STANDARD_GRAVITY_MPS2 / imu.accel_lsb_mps2)
    gyro_full = min(32767, imu.gyro_range_dps / imu.gyro_lsb_dps)  # ±250 °/s = ±32750 LSB
    # the negative full scale of a register is one LSB larger (-32768)
    assert np.abs(raw[:3].astype(int)).max() in (math.floor(accel_full), math.floor(accel_full) + 1)  # ±2 g
    assert np.abs(raw[3:].astype(int)).max() in (math.floor(gyro_full), math.floor(gyro_full) + 1)  # 516 °/s


def test_potentiometer_counts_quantise_the_true_length(rig):
    pots = PotModel(rig, np.random.default_rng(0), PotNoise(noise_lsb=0.0, offset_mm=0.0, gain_error=0.0, backlash_mm=0.0))
    lengths = np.array([[168.0, 218.0, 268.0], [200.04, 200.06, 250.0]])
    counts = pots.read(lengths)
    np.testing.assert_array_equal(counts, length_to_pot(rig, lengths))
    assert counts[0].tolist() == [0, 512, 1023] or counts[0].tolist() == [0, 511, 1023]
    noisy = PotModel(rig, np.random.default_rng(1), PotNoise(noise_lsb=1.0, offset_mm=0.0, gain_error=0.0, backlash_mm=0.0))
    reads = noisy.read(np.full((5000, 3), 218.03)).astype(float)
    assert 0.8 < reads.std(axis=0).min() and reads.std(axis=0).max() < 1.3


def test_byte_faults_count_exactly_what_they_do():
    rng = np.random.default_rng(5)
    faults = ByteFaults(rng, drop_rate=0.002, corrupt_rate=0.003)
    frame = bytes(range(1, 61)) + b"\0"
    changed = 0
    out_bytes = 0
    for _ in range(20000):
        out = faults.apply(frame)
        out_bytes += len(out)
        changed += out != frame
    c = faults.counters
    n = 20000 * len(frame)
    assert c.bytes_in == n
    assert out_bytes == n - c.dropped
    assert c.frames_hit == changed
    for count, rate in ((c.dropped, 0.002), (c.corrupted, 0.003)):
        assert abs(count - n * rate) < 5 * math.sqrt(n * rate)
    clean = ByteFaults(rng, 0.0, 0.0)
    assert clean.apply(frame) is frame


def test_scheduler_keeps_the_period_and_reports_overruns():
    rng = np.random.default_rng(0)
    fast = SampleScheduler(period_us=5000, cost_us=work_cost_us(4), jitter_us=0.0, rng=rng)
    times = [fast.next_sample() for _ in range(100)]
    assert np.allclose(np.diff([t for t, _ in times]), 5000)
    assert fast.overruns == 0
    # the paper's own Mega in mode 4 (57.85 Hz) cannot sample at 200 Hz: every loop overruns
    slow = SampleScheduler(period_us=5000, cost_us=work_cost_us(4, speedup=1.0), jitter_us=0.0, rng=rng)
    times = [slow.next_sample() for _ in range(100)]
    rate = 1e6 / np.mean(np.diff([t for t, _ in times]))
    assert abs(rate - PAPER_RATE_HZ[4]) < 0.01
    assert slow.overruns == 99 and all(o for _, o in times[1:])


def test_bank_read_draws_exactly_what_each_model_would(rig):
    state = _moving_state(rig)
    dts = np.full(state.pose.shape[0], 0.005)
    single = [ImuModel(rig, i, np.random.default_rng(10 + i)).read(state, dts) for i in range(4)]
    bank = ImuBank([ImuModel(rig, i, np.random.default_rng(10 + i)) for i in range(4)]).read(state, dts)
    for a, b in zip(single, bank):
        assert np.max(np.abs(a.astype(int) - b.astype(int))) <= 1  # identical up to float rounding at .5
        assert np.mean(a != b) < 0.01


# --- hil.core.imu: the one IMU model, against independent computations ---------------------------

from scipy.spatial.transform import Rotation  # noqa: E402

from hil.core.imu import angular_rate, planar_readings, rotate_transposed, specific_force  # noqa: E402


def test_reference_model_is_the_inverse_rotations_of_scipy():
    rng = np.random.default_rng(20)
    body, mount = Rotation.random(300, random_state=rng), Rotation.random(300, random_state=rng)
    a, omega = rng.normal(0, 5, (300, 3)), rng.normal(0, 2, (300, 3))
    g = np.array([0.3, -9.7, 1.1])
    f_s = specific_force(body.as_matrix(), a, g, mount.as_matrix())
    w_s = angular_rate(body.as_matrix(), omega, mount.as_matrix())
    np.testing.assert_allclose(f_s, mount.apply(body.apply(a - g, inverse=True), inverse=True), atol=1e-12)
    np.testing.assert_allclose(w_s, (body * mount).apply(omega, inverse=True), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(f_s, axis=-1), np.linalg.norm(a - g, axis=-1), rtol=1e-13)


def test_spatial_body_reading_matches_finite_differences_of_its_motion():
    # a body moving on a smooth spatial path: the point's acceleration and the body's angular
    # velocity by central differences of positions and rotations feed the reference
    mount = Rotation.from_euler("zyx", [0.3, -0.5, 1.2]).as_matrix()
    p_body = np.array([30.0, -12.0, 8.0])  # mm
    g = np.array([0.0, 0.0, -9.80665])

    def pose(t):
        rot = Rotation.from_euler("xyz", [0.4 * np.sin(2 * t), 0.3 * np.cos(1.3 * t), 0.8 * t]).as_matrix()
        origin = np.array([100 * np.sin(t), 50 * np.cos(2 * t), 20 * t * t])
        return rot, origin + rot @ p_body

    t, h = 0.7, 1e-4
    (r_m, p_m), (r_0, p_0), (r_p, p_p) = pose(t - h), pose(t), pose(t + h)
    acc_mm = (p_p - 2 * p_0 + p_m) / (h * h)
    omega = Rotation.from_matrix(r_p @ r_m.T).as_rotvec() / (2 * h)
    f_s = specific_force(r_0, acc_mm * 1e-3, g, mount)
    np.testing.assert_allclose(f_s, mount.T @ r_0.T @ (acc_mm * 1e-3 - g), atol=1e-12)
    # against an independent spin: gravity read at rest, rotated by scipy
    np.testing.assert_allclose(specific_force(r_0, np.zeros(3), g, mount),
                               Rotation.from_matrix(r_0 @ mount).apply(-g, inverse=True), atol=1e-12)
    # the gyro reads the body rate whatever the frames; its magnitude is |omega|
    w_s = angular_rate(r_0, omega, mount)
    assert abs(np.linalg.norm(w_s) - np.linalg.norm(omega)) < 1e-12
    # the analytic rate of the path in the body frame: R^T dR/dt by differences, unskewed
    skew = r_0.T @ (r_p - r_m) / (2 * h)
    np.testing.assert_allclose(mount @ w_s, [skew[2, 1], skew[0, 2], skew[1, 0]], atol=1e-6)


def test_planar_point_acceleration_matches_finite_differences_of_positions(rig):
    mech = rig.mechanism
    pose = np.array([212.0, 152.0, 0.5])
    vel, acc = np.array([15.0, -8.0, 0.7]), np.array([-30.0, 12.0, 2.0])
    h = 1e-4
    ps = [pose + vel * t + 0.5 * acc * t * t for t in (-h, 0.0, h)]
    for imu in rig.imus:
        k, m = imu.body_index, imu.mount_point_body_mm
        pos = [mech.point_motion(p, vel + acc * t, acc, k, m)[0] for p, t in zip(ps, (-h, 0, h))]
        fd = (pos[2] - 2 * pos[1] + pos[0]) / (h * h)
        np.testing.assert_allclose(mech.point_motion(pose, vel, acc, k, m)[2], fd, atol=1e-3)


def test_planar_fast_form_is_the_reference_bit_for_bit_on_the_paper_rig(rig):
    state = _moving_state(rig)
    models = [ImuModel(rig, i, np.random.default_rng(i)) for i in range(4)]
    fast = ImuBank(models).ideal_arrays(state)
    for j, model in enumerate(models):
        f_ref, w_ref = model.ideal(state)  # the reference through the kind's body_motion/point_motion
        np.testing.assert_array_equal(fast[j, :, :3], f_ref)
        np.testing.assert_array_equal(fast[j, :, 3:], w_ref)


def test_planar_fast_form_equals_the_reference_for_any_mounting_and_gravity():
    rng = np.random.default_rng(22)
    n, k = 200, 5
    theta, rate, alpha = rng.uniform(-3, 3, (n, k)), rng.normal(0, 2, (n, k)), rng.normal(0, 5, (n, k))
    origin = rng.normal(0, 100, (2, n, k))
    mount = rng.normal(0, 40, (2, k))
    R = Rotation.random(k, random_state=rng).as_matrix()
    g = np.array([0.5, -9.7, 1.3])
    fast = planar_readings(theta, rate, alpha, origin, mount, g, R)
    c, s = np.cos(theta), np.sin(theta)
    rot = np.zeros((n, k, 3, 3))
    rot[..., 0, 0], rot[..., 0, 1], rot[..., 1, 0], rot[..., 1, 1], rot[..., 2, 2] = c, -s, s, c, 1.0
    r = np.stack([c * mount[0] - s * mount[1], s * mount[0] + c * mount[1], 0 * c], -1)
    omega = np.stack([0 * rate, 0 * rate, rate], -1)
    a0 = np.stack([origin[0], origin[1], 0 * c], -1)
    # rigid body: a_P = a_O + alpha x r + omega x (omega x r), by numpy's cross products
    a_p = a0 + np.cross(np.stack([0 * alpha, 0 * alpha, alpha], -1), r) + np.cross(omega, np.cross(omega, r))
    f_ref = specific_force(rot, a_p * 1e-3, g, R[None])
    w_ref = angular_rate(rot, omega, R[None])
    np.testing.assert_allclose(fast[..., :3], f_ref.transpose(1, 0, 2), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fast[..., 3:], w_ref.transpose(1, 0, 2), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(rotate_transposed(R, np.ones(3)), np.einsum("kji,j->ki", R, np.ones(3)), atol=1e-15)
