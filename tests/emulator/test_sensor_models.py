"""MPU-9250 and potentiometer models against the rig's conventions and the kinematics."""

import math

import numpy as np
import pytest

from hil.emulator.faults import ByteFaults
from hil.emulator.imu_model import INT16_MAX, INT16_MIN, ImuBank, ImuModel, ImuNoise
from hil.emulator.plant import Plant, PlantState
from hil.emulator.pot_model import PotModel, PotNoise
from hil.emulator.timing import PAPER_RATE_HZ, SampleScheduler, work_cost_us
from hil.kinematics import planar_3rpr
from hil.rig import STANDARD_GRAVITY_MPS2, accel_angle, body_rate, length_to_pot, resolve_rig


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
    pots = PotModel(rig, np.random.default_rng(0), PotNoise(noise_lsb=0.0, offset_mm=0.0))
    lengths = np.array([[168.0, 218.0, 268.0], [200.04, 200.06, 250.0]])
    counts = pots.read(lengths)
    np.testing.assert_array_equal(counts, length_to_pot(rig, lengths))
    assert counts[0].tolist() == [0, 512, 1023] or counts[0].tolist() == [0, 511, 1023]
    noisy = PotModel(rig, np.random.default_rng(1), PotNoise(noise_lsb=1.0, offset_mm=0.0))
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
