"""The whole chain: batch and streaming give the same numbers; accuracy on synthetic
recordings from the rig model; per-sample status flags on bad input."""

import numpy as np
import pytest

from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.pipeline import (
    STATUS_ACCEL_INVALID,
    STATUS_DT_GAP,
    STATUS_LENGTH_RANGE,
    STATUS_LLS_RANK,
    StreamingEstimator,
    estimate_batch,
    status_names,
)

from synthetic_recording import make_recording


def wrap(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def run_streaming(rig, config, rec, with_pots=True):
    est = StreamingEstimator(rig, config)
    pots = rec["pot_raw"] if with_pots else [None] * len(rec["t_us"])
    return [est.update(int(t), imu.tolist(), None if p is None else p.tolist()) for t, imu, p in zip(rec["t_us"], rec["imu_raw"], pots)]


@pytest.mark.parametrize("filt", ["accel", "complementary", "kalman"])
def test_batch_and_streaming_give_the_same_numbers(rig, filt):
    rec = make_recording(rig, n=300, accel_noise_g=0.02, gyro_noise_dps=0.5, seed=3)
    cfg = EstimatorConfig(filter=filt)
    batch = estimate_batch(rig, cfg, rec["t_us"], rec["imu_raw"], rec["pot_raw"])
    stream = run_streaming(rig, cfg, rec)
    np.testing.assert_allclose([s.angle_acc_deg for s in stream], batch.angle_acc_deg, rtol=0, atol=1e-9)
    np.testing.assert_allclose([s.rate_dps for s in stream], batch.rate_dps, rtol=0, atol=1e-9)
    np.testing.assert_allclose([s.angle_deg for s in stream], batch.angle_deg, rtol=0, atol=1e-9)
    for name, track in batch.lls.items():
        np.testing.assert_allclose([s.lls[name][0] for s in stream], track.x_mm, rtol=0, atol=1e-9)
        np.testing.assert_allclose([s.lls[name][1] for s in stream], track.y_mm, rtol=0, atol=1e-9)
        np.testing.assert_allclose([s.lls[name][3] for s in stream], track.lengths_mm, rtol=0, atol=1e-9)
        assert [s.lls[name][5] for s in stream] == track.status.tolist()
    np.testing.assert_allclose([s.nr[0] for s in stream], batch.nr_x_mm, rtol=0, atol=1e-9)
    np.testing.assert_allclose([s.nr[2] for s in stream], batch.nr_gamma_deg, rtol=0, atol=1e-9)
    assert [s.nr[3] for s in stream] == batch.nr_converged.tolist()
    np.testing.assert_allclose([s.nr[6] for s in stream], batch.nr_residual_mm, rtol=0, atol=1e-12, equal_nan=True)
    assert [s.status for s in stream] == batch.status.tolist()


def test_static_noise_free_chain_recovers_truth(rig):
    rec = make_recording(rig, n=100, static=True)
    est = estimate_batch(rig, EstimatorConfig(filter="accel"), rec["t_us"], rec["imu_raw"], rec["pot_raw"])
    assert np.all(est.status == 0), status_names(np.bitwise_or.reduce(est.status))
    for track in est.lls.values():
        err = np.hypot(track.x_mm - rec["pose"][:, 0], track.y_mm - rec["pose"][:, 1])
        assert np.max(err) < 0.5  # int16 quantisation of the accelerometer only
        assert np.max(np.abs(track.lengths_mm - rec["lengths"])) < 0.5
    # NR on 10-bit pots: errors of the order of the 0.0977 mm resolution.
    assert np.max(np.hypot(est.nr_x_mm - rec["pose"][:, 0], est.nr_y_mm - rec["pose"][:, 1])) < 1.0
    assert np.all(est.nr_converged)


def test_filters_beat_raw_accelerometer_angles_under_motion_and_noise(rig):
    rec = make_recording(rig, n=800, accel_noise_g=0.04, gyro_noise_dps=0.3, seed=5)
    truth = np.degrees(rec["angle_rad"])
    rms = {}
    for filt in ("accel", "complementary", "kalman"):
        est = estimate_batch(rig, EstimatorConfig(filter=filt), rec["t_us"], rec["imu_raw"])
        e = wrap(est.angle_deg - truth)[50:]
        track = est.lls["lls3"]
        rms[filt] = (np.sqrt(np.mean(e**2)), np.sqrt(np.nanmean((track.x_mm - rec["pose"][:, 0]) ** 2)))
    assert rms["complementary"][0] < 0.5 * rms["accel"][0], rms
    assert rms["kalman"][0] < 0.5 * rms["accel"][0], rms
    assert rms["kalman"][1] < rms["accel"][1], rms


def test_bad_samples_are_flagged_not_hidden(rig):
    rec = make_recording(rig, n=60, static=True)
    imu = rec["imu_raw"].copy()
    imu[10, 0, :3] = 0  # dead accelerometer on leg 1
    t = rec["t_us"].copy()
    t[20:] += 2_000_000  # 2 s gap
    pot = rec["pot_raw"].copy()
    pot[30, 1] = 4000  # impossible 10-bit count
    for est_status in (
        estimate_batch(rig, EstimatorConfig(filter="accel"), t, imu, pot).status,
        [s.status for s in run_streaming(rig, EstimatorConfig(filter="accel"), dict(rec, t_us=t, imu_raw=imu, pot_raw=pot))],
    ):
        est_status = np.asarray(est_status)
        assert est_status[10] & STATUS_ACCEL_INVALID
        assert est_status[20] & STATUS_DT_GAP
        assert est_status[30] & STATUS_LENGTH_RANGE
        clean = np.setdiff1d(np.arange(60), [10, 20, 30])
        assert np.all(est_status[clean] == 0)


def test_parallel_leg_angles_flag_the_lls_track(rig):
    rec = make_recording(rig, n=5, static=True)
    imu = rec["imu_raw"].copy()
    imu[:, 2, :3] = imu[:, 0, :3]  # leg 3 reads leg 1's orientation: parallel lines
    imu[:, 2, 2] *= 1  # same direction
    cfg = EstimatorConfig(filter="accel", lls_leg_sets=((1, 3), (1, 2, 3)))
    est = estimate_batch(rig, cfg, rec["t_us"], imu)
    stream = run_streaming(rig, cfg, dict(rec, imu_raw=imu), with_pots=False)
    assert [s.status for s in stream] == est.status.tolist()
    assert [s.lls["lls2"][5] for s in stream] == est.lls["lls2"].status.tolist()
    assert np.all(est.lls["lls2"].status == STATUS_LLS_RANK)
    assert np.isnan(est.lls["lls2"].x_mm).all()
    assert not np.any(est.lls["lls3"].status & STATUS_LLS_RANK)


@pytest.mark.parametrize("filt", ["complementary", "kalman"])
def test_a_dead_accelerometer_sample_is_skipped_by_the_filters(rig, filt):
    rec = make_recording(rig, n=80, static=True)
    imu = rec["imu_raw"].copy()
    imu[40, 1, :3] = 0  # leg 2 reads nothing: atan2(0, 0) would claim 90°
    cfg = EstimatorConfig(filter=filt)
    est = estimate_batch(rig, cfg, rec["t_us"], imu)
    assert np.isnan(est.angle_acc_deg[40, 1]) and est.status[40] & STATUS_ACCEL_INVALID
    assert est.angle_deg[40, 1] == pytest.approx(est.angle_deg[39, 1], abs=1e-9)  # held, not pulled to 90°
    stream = run_streaming(rig, cfg, dict(rec, imu_raw=imu), with_pots=False)
    np.testing.assert_allclose([s.angle_deg for s in stream], est.angle_deg, rtol=0, atol=1e-9)
    assert [s.status for s in stream] == est.status.tolist()


def test_imu_order_in_the_rig_file_does_not_matter(rig):
    from hil.core.rig import loads_rig

    text = rig.source_text
    first = text.index("[[imus]]")
    blocks = text[first : text.index("# 60 fps")].split("[[imus]]")[1:]
    reordered = text[:first] + "".join("[[imus]]" + b for b in [blocks[3], blocks[1], blocks[0], blocks[2]]) + text[text.index("# 60 fps") :]
    rig2 = loads_rig(reordered, "reordered.toml")
    assert [i.name for i in rig2.imus] == ["platform", "leg2", "leg1", "leg3"]
    rec = make_recording(rig, n=120, accel_noise_g=0.02, seed=7)
    perm = [3, 1, 0, 2]
    a = estimate_batch(rig, EstimatorConfig(), rec["t_us"], rec["imu_raw"], rec["pot_raw"])
    b = estimate_batch(rig2, EstimatorConfig(), rec["t_us"], rec["imu_raw"][:, perm], rec["pot_raw"])
    np.testing.assert_array_equal(a.angle_deg, b.angle_deg)
    np.testing.assert_array_equal(a.lls["lls3"].x_mm, b.lls["lls3"].x_mm)


def test_bench_kin_smoke(capsys):
    import json

    from hil.cli import main

    assert main(["bench", "kin", "--n", "3000", "--repeat", "1", "--stream-samples", "50", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    for key in ("lls_2_legs_poses_per_s", "lls_3_legs_poses_per_s", "nr_3_iterations_poses_per_s",
                "all_modes_poses_per_s", "stream_chain_complementary_us", "stream_chain_kalman_us"):
        assert report["results"][key] > 0


@pytest.mark.parametrize("filt", ["accel", "complementary", "kalman"])
def test_batch_and_streaming_agree_on_a_recording_full_of_faults(rig, filt):
    rng = np.random.default_rng(13)
    rec = make_recording(rig, n=400, accel_noise_g=0.03, gyro_noise_dps=0.5, seed=14)
    imu = rec["imu_raw"].astype(float)
    t = rec["t_us"].copy()
    pot = rec["pot_raw"].copy()
    rows = rng.choice(np.arange(1, 400), 40, replace=False)
    imu[rows[:8], rng.integers(0, 4, 8), :3] = 0  # dead accelerometers
    imu[rows[8:14], rng.integers(0, 4, 6), rng.integers(0, 6, 6)] = np.nan  # NaN counts
    imu[rows[14:20], 2, :3] = imu[rows[14:20], 0, :3]  # leg 3 parallel to leg 1
    t[rows[20]:] += 1_500_000  # a gap
    t[rows[21]] = t[rows[21] - 1]  # a repeated timestamp
    pot[rows[22:26], 1] = 5000  # impossible pot counts
    cfg = EstimatorConfig(filter=filt)
    batch = estimate_batch(rig, cfg, t, imu, pot)
    stream = run_streaming(rig, cfg, dict(rec, t_us=t, imu_raw=imu, pot_raw=pot))
    assert [s.status for s in stream] == batch.status.tolist()
    np.testing.assert_allclose([s.angle_deg for s in stream], batch.angle_deg, rtol=0, atol=1e-9)
    for name, track in batch.lls.items():
        np.testing.assert_allclose([s.lls[name][0] for s in stream], track.x_mm, rtol=0, atol=1e-9)
        np.testing.assert_allclose([s.lls[name][1] for s in stream], track.y_mm, rtol=0, atol=1e-9)
    np.testing.assert_allclose([s.nr[0] for s in stream], batch.nr_x_mm, rtol=0, atol=1e-9)
    # Every fault is flagged on its sample, and the clean rest still gives poses.
    flagged = batch.status != 0
    assert flagged[rows[:14]].all() and flagged[rows[20:26]].all()
    if filt == "accel":  # the filters smooth a few parallel readings away; raw angles do not
        assert flagged[rows[14:20]].all()
    clean = ~flagged
    assert clean.sum() > (100 if filt == "accel" else 250), clean.sum()
    assert np.all(np.isfinite(batch.lls["lls3"].x_mm[clean]))
