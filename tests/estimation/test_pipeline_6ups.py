"""The chain on the 6-UPS bench: IMU registers synthesised from a known trajectory with the kind's
body_motion / point_motion and hil.core.imu, quantised with the rig's LSBs; batch = streaming, and the
estimators recover the pose."""

from pathlib import Path

import numpy as np
import pytest

from hil.core.estimation.config import EstimatorConfig, EstimatorConfigError
from hil.core.estimation.observe import ujoint_angles, ujoint_frame
from hil.core.estimation.pipeline import STATUS_IMU_DEAD, StreamingEstimator, estimate_batch
from hil.core.imu import ideal_readings
from hil.core.rig import length_to_pot, load_rig

RIG = Path(__file__).resolve().parents[2] / "rigs" / "stewart_6ups_bench.toml"


@pytest.fixture(scope="module")
def rig6():
    return load_rig(RIG)


def _trajectory(t):
    amp = np.array([8.0, -6.0, 6.0, 0.05, -0.04, 0.08])
    w = np.array([0.7, 0.9, 0.5, 1.1, 0.8, 0.6])
    centre = np.array([0.0, 0.0, 202.0, 0.0, 0.0, 0.0])
    s, c = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
    return centre + amp * s, amp * w * c, -amp * w * w * s


def _recording(rig, n=240, rate_hz=100.0, noise=True, seed=2):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate_hz
    pose, pd, pdd = _trajectory(t)
    mech = rig.mechanism
    motion = mech.body_motion(pose, pd, pdd)
    raw = np.zeros((n, len(rig.imus), 6))
    for i, imu in enumerate(rig.imus):
        k = [b.name for b in mech.bodies].index(imu.body)
        acc = mech.point_motion(pose, pd, pdd, k, imu.mount_point_body_mm)[2]
        f, w = ideal_readings(motion, k, acc, rig.gravity_base, imu.R_body_sensor)
        if noise:
            f = f + rng.normal(0, 0.01 * 9.80665, f.shape)
            w = w + rng.normal(0, np.radians(0.3), w.shape)
        raw[:, i, :3] = f / imu.accel_lsb_mps2
        raw[:, i, 3:] = np.degrees(w) / imu.gyro_lsb_dps
    raw = np.clip(np.rint(raw), -32768, 32767).astype(np.int16)
    pot = length_to_pot(rig, mech.inverse(pose).actuators)
    return dict(t_us=np.rint(t * 1e6).astype(np.int64) + 1_000_000, imu_raw=raw, pot_raw=pot, pose=pose)


def test_observed_angles_from_the_kinds_ideal_imu_readings_are_its_body_angles(rig6):
    mech = rig6.mechanism
    rng = np.random.default_rng(0)
    pose = mech.sample_workspace(rng, 50, rig6.workspace)
    motion = mech.body_motion(pose, np.zeros_like(pose), np.zeros_like(pose))
    truth = mech.body_angles(pose)
    for k in range(6):
        imu = rig6.imus[rig6.imu_index(f"leg{k + 1}")]
        acc = mech.point_motion(pose, 0 * pose, 0 * pose, k, imu.mount_point_body_mm)[2]
        f, _ = ideal_readings(motion, k, acc, rig6.gravity_base, imu.R_body_sensor)
        U, L = ujoint_frame(mech, k)
        u1, u2, status = ujoint_angles(f, imu.R_body_sensor, U, rig6.gravity_base, L)
        assert not status.any()
        np.testing.assert_allclose(np.column_stack([u1, u2]), truth[:, 2 * k:2 * k + 2], rtol=0, atol=1e-12)


def _stream(rig, cfg, rec):
    est = StreamingEstimator(rig, cfg)
    return [est.update(int(t), imu.tolist(), p.tolist()) for t, imu, p in zip(rec["t_us"], rec["imu_raw"], rec["pot_raw"])]


@pytest.mark.parametrize("filt,attitude", [("accel", "angles"), ("complementary", "angles"), ("kalman", "angles"),
                                           ("kalman", "mahony")])
def test_batch_and_streaming_give_the_same_numbers_on_the_6ups(rig6, filt, attitude):
    rec = _recording(rig6, n=150)
    cfg = EstimatorConfig.for_rig(rig6, filter=filt, attitude=attitude)
    batch = estimate_batch(rig6, cfg, rec["t_us"], rec["imu_raw"], rec["pot_raw"])
    stream = _stream(rig6, cfg, rec)
    assert batch.angle_deg.shape == (150, 14)
    np.testing.assert_allclose([s.angle_acc_deg for s in stream], batch.angle_acc_deg, rtol=0, atol=1e-9)
    np.testing.assert_allclose([s.rate_dps for s in stream], batch.rate_dps, rtol=0, atol=1e-9)
    np.testing.assert_allclose([s.angle_deg for s in stream], batch.angle_deg, rtol=0, atol=1e-9)
    for name, track in batch.lls.items():
        np.testing.assert_allclose([s.pose[name] for s in stream], track.pose, rtol=0, atol=1e-9)
        np.testing.assert_allclose([s.lls[name][3] for s in stream], track.lengths_mm, rtol=0, atol=1e-9)
        assert [s.lls[name][5] for s in stream] == track.status.tolist()
    np.testing.assert_allclose([s.pose["nr"] for s in stream], batch.pose["nr"], rtol=0, atol=1e-9)
    np.testing.assert_allclose([s.nr[6] for s in stream], batch.nr_residual_mm, rtol=0, atol=1e-12)
    assert np.all(batch.nr_residual_mm[batch.nr_converged] < cfg.nr_tol_mm)
    assert [s.status for s in stream] == batch.status.tolist()


def test_the_estimators_recover_the_6ups_pose(rig6):
    rec = _recording(rig6, n=300, noise=False)
    est = estimate_batch(rig6, EstimatorConfig.for_rig(rig6, filter="accel"), rec["t_us"], rec["imu_raw"],
                         rec["pot_raw"])
    truth = rec["pose"]
    for name, track in est.lls.items():
        err = track.pose - truth
        # quantised accelerometers and the legs' own acceleration: a few mm, a fraction of a degree
        assert np.nanmax(np.abs(err[:, :3])) < 6.0, name
        assert np.degrees(np.nanmax(np.abs(err[:, 3:]))) < 1.5, name
        assert np.isfinite(track.pose).all()
    nr = est.pose["nr"]
    assert est.nr_converged[5:].all()
    # 10-bit pots: ~0.1 mm resolution
    assert np.max(np.abs(nr[:, :3] - truth[:, :3])) < 1.0 and np.degrees(np.max(np.abs(nr[:, 3:] - truth[:, 3:]))) < 0.5


def test_a_dead_leg_imu_on_the_6ups_drops_that_leg_batch_equal_to_streaming(rig6):
    rec = _recording(rig6, n=150)
    rec["imu_raw"][60:, rig6.imu_index("leg3")] = 0
    cfg = EstimatorConfig.for_rig(rig6, filter="complementary")
    batch = estimate_batch(rig6, cfg, rec["t_us"], rec["imu_raw"], rec["pot_raw"])
    dead = batch.imu_dead[:, 2]
    assert dead[100:].all() and not dead[:60].any()
    full = batch.lls["lls_123456"]
    assert np.all(full.status[dead] & STATUS_IMU_DEAD) and np.isfinite(full.pose[dead]).all()
    stream = _stream(rig6, cfg, rec)
    np.testing.assert_allclose([s.pose["lls_123456"] for s in stream], full.pose, rtol=0, atol=1e-9)


def test_a_configuration_sized_for_another_kind_is_refused_naming_key_and_counts(rig6):
    with pytest.raises(EstimatorConfigError) as info:
        EstimatorConfig.from_toml("[complementary]\ntau = [0.9, 0.9, 0.9, 0.9]\n", "est.toml", rig6)
    assert str(info.value) == "est.toml: complementary.tau: expected shape [7], got [4]"
    with pytest.raises(EstimatorConfigError) as info:
        estimate_batch(rig6, EstimatorConfig(), np.zeros(1, dtype=np.int64), np.zeros((1, 7, 6)))
    assert info.value.key == "kind"
    cfg = EstimatorConfig.from_toml("[complementary]\ntau = 0.8\n", "est.toml", rig6)
    assert cfg.tau == (0.8,) * 7 and EstimatorConfig.from_toml(cfg.to_toml(), "x", rig6) == cfg
