"""A frozen or dead IMU: its angles become NaN and flagged after dead_imu_hold_s, it stops
feeding the LLS (leg sets fall back to their live legs), the filter restarts when it comes
back, and the batch and streaming forms still give the same numbers."""

import numpy as np
import pytest

from hil.devices.emulator.device import EmulatedDevice
from hil.devices.emulator.faults import FaultConfig
from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.lls import lls_batch
from hil.core.estimation.pipeline import (
    STATUS_IMU_DEAD,
    STATUS_LLS_RANK,
    StreamingEstimator,
    estimate_batch,
    imu_dead_batch,
)

from synthetic_recording import make_recording

FILTERS = ["accel", "complementary", "kalman"]


def _stream(rig, cfg, rec):
    est = StreamingEstimator(rig, cfg)
    return [est.update(int(t), imu.tolist(), p.tolist()) for t, imu, p in zip(rec["t_us"], rec["imu_raw"], rec["pot_raw"])]


def _freeze(rig, rec, body, start, stop=None, zeros=False):
    """The body's IMU registers frozen (or zeroed, as the emulator's dead IMU) on [start, stop)."""
    rec = dict(rec)
    raw = rec["imu_raw"].copy()
    i = rig.imu_index(body)
    raw[start:stop, i, :] = 0 if zeros else raw[start, i, :]
    rec["imu_raw"] = raw
    return rec


def _assert_same(batch, stream):
    np.testing.assert_allclose([s.angle_acc_deg for s in stream], batch.angle_acc_deg, rtol=0, atol=1e-9)
    np.testing.assert_allclose([s.angle_deg for s in stream], batch.angle_deg, rtol=0, atol=1e-9)
    for name, track in batch.lls.items():
        np.testing.assert_allclose([s.lls[name][0] for s in stream], track.x_mm, rtol=0, atol=1e-9)
        np.testing.assert_allclose([s.lls[name][1] for s in stream], track.y_mm, rtol=0, atol=1e-9)
        assert [s.lls[name][5] for s in stream] == track.status.tolist()
    assert [s.status for s in stream] == batch.status.tolist()


def test_dead_is_registers_unchanged_for_the_hold_time():
    t = np.arange(10) * 100_000  # 10 Hz
    raw = np.arange(60).reshape(10, 6)
    raw[4:] = raw[3]  # frozen from sample 3 on
    dead = imu_dead_batch(t, raw, 300_000)
    assert dead.tolist() == [False] * 6 + [True] * 4  # 0.3 s after sample 3's time
    assert not imu_dead_batch(t, raw, 0).any()  # 0 disables the check


@pytest.mark.parametrize("filt", FILTERS)
@pytest.mark.parametrize("zeros", [False, True], ids=["frozen", "zeroed"])
def test_a_dead_leg_imu_gives_nan_angles_and_lls_without_it(rig, filt, zeros):
    rec = make_recording(rig, n=240, accel_noise_g=0.02, gyro_noise_dps=0.5, seed=5)
    start = 60
    rec = _freeze(rig, rec, "leg2", start, zeros=zeros)
    cfg = EstimatorConfig(filter=filt, dead_imu_hold_s=0.25, lls_leg_sets=((1, 3), (1, 2, 3), (2, 3)))
    batch = estimate_batch(rig, cfg, rec["t_us"], rec["imu_raw"], rec["pot_raw"])
    _assert_same(batch, _stream(rig, cfg, rec))

    # Independent of the pipeline: device time since the last changed reading.
    # (sample `start` still differs from the one before, whether frozen there or zeroed)
    dead = (rec["t_us"] - rec["t_us"][start]) >= 250_000
    assert batch.imu_dead[:, 1].tolist() == dead.tolist()
    assert not batch.imu_dead[:, [0, 2, 3]].any()
    assert np.all(np.isnan(batch.angle_deg[dead, 1])) and np.all(np.isfinite(batch.angle_deg[:start, 1]))
    assert np.all(np.isnan(batch.angle_acc_deg[dead, 1]))
    assert np.all(batch.status[dead] & STATUS_IMU_DEAD) and not np.any(batch.status[~dead] & STATUS_IMU_DEAD)
    # {1, 3} does not use leg 2: untouched. {1, 2, 3} falls back to legs 1 and 3. {2, 3} has one live leg left.
    l13, l123, l23 = batch.lls["lls2"], batch.lls["lls3"], batch.lls["lls_23"]
    assert not np.any(l13.status & STATUS_IMU_DEAD)
    np.testing.assert_allclose(l123.x_mm[dead], l13.x_mm[dead], rtol=0, atol=1e-9)
    np.testing.assert_allclose(l123.y_mm[dead], l13.y_mm[dead], rtol=0, atol=1e-9)
    assert np.all(l123.status[dead] & STATUS_IMU_DEAD) and not np.any(l123.status[~dead] & STATUS_IMU_DEAD)
    assert np.all(np.isnan(l23.x_mm[dead])) and np.all(l23.status[dead] == STATUS_IMU_DEAD)
    assert np.all(np.isfinite(l123.x_mm[:start])) and np.isfinite(l123.x_mm[dead]).all()
    # the fall-back pose is the LLS of legs {1, 3} on the same filtered angles
    gamma, phi = np.radians(batch.angle_deg[dead, 3]), np.radians(batch.angle_deg[dead, :3])
    x, y, _, _ = lls_batch(rig.mechanism, gamma, phi, (0, 2), cfg.lls_cond_limit)
    np.testing.assert_allclose(l123.x_mm[dead], x, rtol=0, atol=1e-9)


@pytest.mark.parametrize("filt", FILTERS)
def test_a_dead_platform_imu_leaves_no_lls_pose(rig, filt):
    rec = _freeze(rig, make_recording(rig, n=200, accel_noise_g=0.02, gyro_noise_dps=0.5, seed=6), "platform", 50)
    cfg = EstimatorConfig(filter=filt)
    batch = estimate_batch(rig, cfg, rec["t_us"], rec["imu_raw"], rec["pot_raw"])
    _assert_same(batch, _stream(rig, cfg, rec))
    dead = batch.imu_dead[:, 3]
    assert dead.sum() > 100
    for track in batch.lls.values():
        assert np.all(np.isnan(track.x_mm[dead])) and np.all(track.status[dead] == STATUS_IMU_DEAD)
        assert not np.any(track.status[~dead] & (STATUS_IMU_DEAD | STATUS_LLS_RANK))
    # NR uses the pots only: unaffected (an unconverged NR sample is NaN, with or without the IMU)
    live = make_recording(rig, n=200, accel_noise_g=0.02, gyro_noise_dps=0.5, seed=6)
    np.testing.assert_array_equal(batch.pose["nr"], estimate_batch(rig, cfg, live["t_us"], live["imu_raw"],
                                                                   live["pot_raw"]).pose["nr"])
    assert batch.nr_converged.sum() > 190


@pytest.mark.parametrize("filt", ["complementary", "kalman"])
def test_an_imu_that_comes_back_restarts_its_filter(rig, filt):
    base = make_recording(rig, n=300, accel_noise_g=0.02, gyro_noise_dps=0.5, seed=7)
    rec = _freeze(rig, base, "leg1", 80, 160)
    cfg = EstimatorConfig(filter=filt)
    batch = estimate_batch(rig, cfg, rec["t_us"], rec["imu_raw"], rec["pot_raw"])
    _assert_same(batch, _stream(rig, cfg, rec))
    back = int(np.flatnonzero(batch.imu_dead[:, 0])[-1]) + 1
    assert back == 160
    # from there on the filter runs as on a recording that starts at that sample
    tail = {k: v[back:] for k, v in rec.items()}
    alone = estimate_batch(rig, cfg, tail["t_us"], tail["imu_raw"], tail["pot_raw"])
    np.testing.assert_allclose(batch.angle_deg[back:, 0], alone.angle_deg[:, 0], rtol=0, atol=1e-9)


def test_a_noisy_live_imu_is_never_dead(rig):
    rec = make_recording(rig, n=400, accel_noise_g=0.01, gyro_noise_dps=0.2, seed=8)
    batch = estimate_batch(rig, EstimatorConfig(), rec["t_us"], rec["imu_raw"], rec["pot_raw"])
    assert not batch.imu_dead.any() and not np.any(batch.status & STATUS_IMU_DEAD)


def test_the_emulators_dead_imu_is_detected_in_both_forms(rig):
    """--fault-imu-dead 2 --fault-imu-dead-at 1.0: the emulator clears the valid bit and sends zeros."""
    from firmware_proto import StreamDecoder, encode_frame
    from firmware_proto import messages as m
    from hil.devices.emulator.device import EmulatorConfig

    dev = EmulatedDevice(rig, EmulatorConfig(seed=3, faults=FaultConfig(imu_dead=2, imu_dead_at_s=1.0)))
    for seq, msg in enumerate((m.Configure(period_us=10_000, sensor_mask=0x1F, work_mode=4, watchdog_ms=0),
                               m.Start())):
        dev.receive(encode_frame(msg, seq, 0))
    frames = StreamDecoder().feed(b"".join(dev.advance(2_000_000)))
    samples = [f.msg for f in frames if isinstance(f.msg, m.Sample)]
    t_us = np.array([s.t_us for s in samples], dtype=np.int64)
    imu = np.array([s.imu for s in samples]).reshape(-1, 4, 6)
    pot = np.array([s.pot for s in samples])
    body = [imu_i.body for imu_i in rig.imus][2]
    j = ["leg1", "leg2", "leg3", "platform"].index(body)
    cfg = EstimatorConfig(filter="kalman")
    batch = estimate_batch(rig, cfg, t_us, imu, pot)
    _assert_same(batch, _stream(rig, cfg, dict(t_us=t_us, imu_raw=imu, pot_raw=pot)))
    dead_at = 1_000_000 + 300_000  # device time of the first zero sample, plus the hold time (100 Hz)
    dead = batch.imu_dead[:, j]
    assert dead.any() and abs(int(t_us[np.argmax(dead)]) - dead_at) <= 20_000
    assert np.all(dead[np.argmax(dead):]) and np.all(np.isnan(batch.angle_deg[dead, j]))
