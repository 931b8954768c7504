"""The MPU-9250's digital low-pass filters and the sequential IMU reads (imu_timing), against the
register map's table, the filter's own frequency response and the I²C bit count."""

import dataclasses

import numpy as np
import pytest

from hil.core.rig import resolve_rig
from hil.devices.emulator.device import EmulatedDevice, EmulatorConfig, free_run
from hil.devices.emulator.imu_timing import (ACCEL_DLPF, GYRO_DLPF, ImuTiming, ImuTimingConfig, ideal_at_reads,
                                             read_offsets_us)
from hil.devices.emulator.plant import PlantState
from hil.core.trajectory import sine_trajectory

FREQ_HZ = 0.2  # far below every bandwidth: phase delay = group delay


def _run(timing, times, signal):
    out = [timing.filter(times[:, b:b + 64], signal(times[:, b:b + 64])) for b in range(0, times.shape[1], 64)]
    return np.concatenate(out, axis=1)


def _reads(count, period_s, rng, imus=2):
    t = np.cumsum(rng.uniform(0.9 * period_s, 1.1 * period_s, count))
    return np.vstack([t + 0.003 * k for k in range(imus)])


def _sine(t):
    return np.repeat(np.sin(2 * np.pi * FREQ_HZ * t)[..., None], 6, axis=-1)


@pytest.mark.parametrize("cfg", range(8))
def test_each_setting_delays_a_slow_signal_by_the_register_maps_delay(cfg):
    """Delay at low frequency: the phase of the output's least-squares sine, against the
    table's delay column."""
    config = ImuTimingConfig(dlpf_cfg=cfg, accel_dlpf_cfg=cfg, smplrt_div=0)
    times = _reads(500, 1 / 57.85, np.random.default_rng(cfg))
    out = _run(ImuTiming(config, 2), times, _sine)
    w = 2 * np.pi * FREQ_HZ
    for column, table in ((0, ACCEL_DLPF), (3, GYRO_DLPF)):
        for k in range(2):
            settled = times[k] > 1.5  # the filters start at rest, on a signal that was not
            basis = np.stack([np.sin(w * times[k][settled]), np.cos(w * times[k][settled])], axis=1)
            s, c = np.linalg.lstsq(basis, out[k, settled, column], rcond=None)[0]
            # A sin(w(t − d)) = A cos(wd) sin(wt) − A sin(wd) cos(wt)
            assert np.arctan2(-c, s) / w * 1e3 == pytest.approx(table[cfg][1], abs=0.03)


@pytest.mark.parametrize("cfg", [3, 4, 5, 6])
def test_the_filter_passes_its_bandwidth_at_minus_3_db(cfg):
    """A sine at the table's bandwidth comes out at 1/√2 of its amplitude (least-squares fit)."""
    f = GYRO_DLPF[cfg][0]
    t = np.arange(0.0, 2.0, 1 / 997.0)[None, :]  # reads at about the internal rate
    timing = ImuTiming(ImuTimingConfig(dlpf_cfg=cfg, accel_dlpf_cfg=cfg, smplrt_div=0), 1)
    out = _run(timing, t, lambda tt: np.repeat(np.sin(2 * np.pi * f * tt)[..., None], 6, axis=-1))[0, 1000:, 3]
    tt = t[0, 1000:]
    basis = np.stack([np.sin(2 * np.pi * f * tt), np.cos(2 * np.pi * f * tt)], axis=1)
    amplitude = np.hypot(*np.linalg.lstsq(basis, out, rcond=None)[0])
    assert amplitude == pytest.approx(2 ** -0.5, abs=0.03)


def test_a_constant_signal_passes_unchanged_and_off_is_the_identity():
    times = _reads(200, 0.01, np.random.default_rng(1), imus=3)
    const = np.broadcast_to(np.arange(6.0), times.shape + (6,))
    out = _run(ImuTiming(ImuTimingConfig(dlpf_cfg=6, accel_dlpf_cfg=6), 3), times, lambda t: const[:, :t.shape[1]])
    np.testing.assert_allclose(out, const, rtol=0, atol=1e-9)
    ideal = np.random.default_rng(2).normal(size=(3, 10, 6))
    assert ImuTiming(ImuTimingConfig(dlpf=False), 3).filter(times[:, :10], ideal) is ideal


def test_the_smplrt_divider_holds_the_registers_between_updates():
    """DLPF_CFG 1..6 with SMPLRT_DIV 9: 100 Hz updates, so reads within one 10 ms step agree."""
    t = np.arange(0.5, 0.6, 0.001)[None, :]
    out = ImuTiming(ImuTimingConfig(dlpf_cfg=1, accel_dlpf_cfg=1, smplrt_div=9), 1).filter(t, _sine(t * 50))
    steps = np.floor(t[0] * 1000 + 1e-9).astype(int) // 10
    for s in np.unique(steps):
        assert np.ptp(out[0, steps == s, 3]) == 0.0


def test_read_offsets_are_the_i2c_bit_times_of_each_transaction():
    """19 bits of register pointer, then 137 of burst per IMU, at 100 kHz: 10 µs per bit."""
    np.testing.assert_allclose(read_offsets_us(ImuTimingConfig(), 4), [190.0, 1750.0, 3310.0, 4870.0])
    np.testing.assert_allclose(read_offsets_us(ImuTimingConfig(i2c_clock_khz=400.0), 2), [47.5, 437.5])
    np.testing.assert_array_equal(read_offsets_us(ImuTimingConfig(sequential_reads=False), 4), np.zeros(4))


def test_each_imu_is_evaluated_at_its_own_read_instant():
    """Under constant acceleration the extrapolated state is exact: IMU k's ideal readings at
    t + δ_k equal the bank's readings of the state at that instant."""
    rig = resolve_rig("planar_3rpr_paper")
    device = EmulatedDevice(rig, EmulatorConfig(seed=1))
    geom = device.truth
    p0 = np.array([[212.0, 152.0, np.radians(28.0)]] * 3)
    v = np.array([30.0, -20.0, 0.6])
    a = np.array([-400.0, 250.0, 5.0])
    t = np.array([0.0, 0.01, 0.02])

    def state(dt):
        tt = (t + dt)[:, None]
        pose = p0 + v * tt + 0.5 * a * tt * tt
        lengths = geom.inverse(pose).actuators
        return PlantState(t_s=t + dt, pose=pose, pose_dot=v + a * tt, pose_ddot=np.broadcast_to(a, pose.shape).copy(),
                          lengths_mm=lengths, length_rate_mm_s=np.zeros_like(lengths), drive=np.zeros((3, 3)),
                          targets_mm=lengths, stopped=np.zeros(3, bool), geometry=geom)
    offsets = np.array([0.0, 0.002, 0.004, 0.006])
    got = ideal_at_reads(device.imu_bank, state(0.0), offsets)
    for k, d in enumerate(offsets):
        np.testing.assert_allclose(got[k], device.imu_bank.ideal_arrays(state(d))[k], rtol=1e-9, atol=1e-9)


def test_the_emulator_with_timing_off_reads_what_it_read_without_the_model():
    """`dlpf` and `sequential_reads` off give the instantaneous readings (bank.read without ideal)."""
    rig = resolve_rig("planar_3rpr_paper")
    off = ImuTimingConfig(dlpf=False, sequential_reads=False)
    frames = []
    for config in (EmulatorConfig(imu_timing=off), EmulatorConfig(imu_timing=off)):
        device = EmulatedDevice(rig, config)
        if not frames:
            device._timed_imus = True  # through the timing path, which must then change nothing
        frames.append(b"".join(b"".join(f) for f in free_run(device, sine_trajectory(rig, 1.0), 100, 0.5, 20)))
    assert frames[0] == frames[1]


def test_the_default_emulator_filters_and_skews_its_imu_readings():
    rig = resolve_rig("planar_3rpr_paper")
    base = EmulatorConfig(seed=2)
    plain = dataclasses.replace(base, imu_timing=ImuTimingConfig(dlpf=False, sequential_reads=False))
    outs = [b"".join(b"".join(f) for f in free_run(EmulatedDevice(rig, c), sine_trajectory(rig, 1.0), 100, 0.5, 20))
            for c in (base, plain)]
    assert outs[0] != outs[1]


@pytest.mark.parametrize("cfg", [0, 3, 6])
def test_the_banks_form_equals_the_per_imu_reference(cfg):
    """filter_at_offsets (one knot array, every IMU at once) against filter (each IMU alone)."""
    config = ImuTimingConfig(dlpf_cfg=cfg, accel_dlpf_cfg=cfg, smplrt_div=3)
    rng = np.random.default_rng(cfg)
    t = np.cumsum(rng.uniform(0.004, 0.02, 300))
    fast, ref = ImuTiming(config, 4), ImuTiming(config, 4)
    reads = t[None, :] + fast.offsets_us[:, None] * 1e-6
    signal = np.sin(reads[..., None] * np.arange(1, 7) * 3.0) + rng.normal(0, 0.01, reads.shape + (6,))
    edges = [0, 1, 5, 64, 100, 300]  # blocks of 1, 4, 59, 36 and 200 reads
    for a, b in zip(edges[:-1], edges[1:]):
        got = fast.filter_at_offsets(t[a:b], signal[:, a:b])
        want = ref.filter(reads[:, a:b], signal[:, a:b])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


@pytest.mark.parametrize("cfg", [0, 1, 7])
def test_the_closed_form_equals_the_taps_with_dense_knots_on_the_tick_grid(cfg):
    """filter_at_offsets sums the taps per knot interval in closed form: against filter's taps
    with many knots inside the filter's memory, knots exactly on the internal clock's ticks
    (a tap on a knot belongs to either interval) and a read block of one sample."""
    config = ImuTimingConfig(dlpf_cfg=cfg, accel_dlpf_cfg=cfg, i2c_clock_khz=400.0)
    rng = np.random.default_rng(10 + cfg)
    ticks = np.cumsum(rng.integers(1, 9, 400))  # 0.125-1 ms apart, on the 8 kHz grid
    t = ticks / 8000.0
    fast, ref = ImuTiming(config, 3), ImuTiming(config, 3)
    reads = t[None, :] + fast.offsets_us[:, None] * 1e-6
    signal = 50.0 * np.sin(reads[..., None] * np.arange(1, 7) * 7.0) + rng.normal(0, 0.5, reads.shape + (6,))
    edges = [0, 1, 2, 90, 91, 400]
    for a, b in zip(edges[:-1], edges[1:]):
        got = fast.filter_at_offsets(t[a:b], signal[:, a:b])
        want = ref.filter(reads[:, a:b], signal[:, a:b])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-11)


@pytest.mark.parametrize("rig_name", ["planar_3rpr_paper", "stewart_6ups_bench"])
@pytest.mark.parametrize("reference", [False, True])
def test_each_imus_own_rows_are_its_rows_of_every_imu_at_every_instant(rig_name, reference):
    """ideal_arrays_own_rows (the kinematics over every row, each IMU's readings on its own
    rows) gives bit for bit the rows of ideal_arrays (every IMU at every instant) that each IMU
    reads; `reference`: through the bank's per-model reference path."""
    rig = resolve_rig(rig_name)
    device = EmulatedDevice(rig, EmulatorConfig(seed=4))
    bank = device.imu_bank
    k = len(rig.imus)
    for _ in free_run(device, sine_trajectory(rig, 0.3), 100, 0.25, 20):
        pass
    state = device.plant.state
    rng = np.random.default_rng(5)
    n = 3
    rows = k * n
    pose = np.atleast_2d(state.pose)[-1] + rng.normal(0.0, 0.01, (rows, state.pose.shape[-1]))
    shifted = dataclasses.replace(state, pose=pose, pose_dot=rng.normal(0.0, 20.0, pose.shape),
                                  pose_ddot=rng.normal(0.0, 300.0, pose.shape))
    if reference:
        bank._origin_check = (state.geometry, None)
    every = bank.ideal_arrays(shifted)  # (K, K·N, 6)
    got = bank.ideal_arrays_own_rows(state, shifted.pose, shifted.pose_dot, shifted.pose_ddot)
    assert got.shape == (k, n, 6)
    for j in range(k):
        np.testing.assert_array_equal(got[j], every[j, j * n:(j + 1) * n])
