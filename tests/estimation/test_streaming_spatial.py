"""The spatial streaming fast forms equal their references: the plain-float observation
(hil.core.estimation.observe_float) equals hil.core.estimation.observe's array forms, the 6-UPS's
multi-set orientation DK equals one `forward_orientation_float` call per set, and the whole
fast step (hil.core.estimation.streaming_spatial) equals the general spatial form of
`StreamingEstimator` sample by sample, through NaN samples, a dead IMU and time gaps."""

import math
import sys
import threading

import numpy as np
import pytest

from hil.core.estimation.chain import _layout
from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.observe import OBS_NO_GRAVITY, platform_rates, platform_tilt, ujoint_angles, ujoint_rates
from hil.core.estimation.observe_float import (
    platform_constants,
    platform_rates_float,
    platform_tilt_float,
    ujoint_angles_float,
    ujoint_constants,
    ujoint_rates_float,
)
from hil.core.estimation.pipeline import StreamingEstimator, estimate_batch
from hil.core.kinematics import _stewart_6ups_orientation_c as orientation_c
from tests.estimation.test_pipeline_6ups import _recording, rig6  # noqa: F401


def _same(a, b):
    """Equal floats, NaN equal to NaN."""
    return a == b or (a != a and b != b)


def test_float_observation_equals_the_array_forms(rig6):
    rng = np.random.default_rng(3)
    layout = _layout(rig6, EstimatorConfig.for_rig(rig6))
    readings = rng.normal(0, 1.0, (400, 3)) * rng.choice([1e-3, 1.0, 100.0], (400, 1))
    readings[:5] = [[0, 0, 0], [np.nan, 1, 1], [0, 0, 5], [1, 0, 0], [0, 1, 0]]
    gyro = rng.normal(0, 50.0, (400, 3))
    for b in layout:
        imu = rig6.imus[b.imu]
        if b.model == "ujoint":
            U, L = b.frames
            u1, u2, st = ujoint_angles(readings, imu.R_body_sensor, U, rig6.gravity_base, L)
            d1, d2, _ = ujoint_rates(gyro, imu.R_body_sensor, u2, L)
            consts = ujoint_constants(imu.R_body_sensor, U, rig6.gravity_base, L)
            for i, (f, w) in enumerate(zip(readings.tolist(), gyro.tolist())):
                a1, a2, s = ujoint_angles_float(consts, *f)
                r1, r2 = ujoint_rates_float(consts, *w, a2)
                assert math.isclose(a1, u1[i], abs_tol=1e-12) or (a1 != a1 and np.isnan(u1[i])), (b, i)
                assert math.isclose(a2, u2[i], abs_tol=1e-12) or (a2 != a2 and np.isnan(u2[i])), (b, i)
                assert math.isclose(r1, d1[i], abs_tol=1e-9) or (r1 != r1 and np.isnan(d1[i])), (b, i)
                assert math.isclose(r2, d2[i], abs_tol=1e-9), (b, i)
                # a dead reading carries only OBS_NO_GRAVITY (the chain reads no other bit of it)
                if st[i] & OBS_NO_GRAVITY:
                    assert s == OBS_NO_GRAVITY, (b, i)
                else:
                    assert s == st[i], (b, i)
        else:
            roll, pitch, st = platform_tilt(readings, imu.R_body_sensor, rig6.gravity_base)
            _, rates = platform_rates(gyro, imu.R_body_sensor, roll, pitch)
            consts = platform_constants(imu.R_body_sensor, rig6.gravity_base)
            for i, (f, w) in enumerate(zip(readings.tolist(), gyro.tolist())):
                r, p, s = platform_tilt_float(consts, *f)
                rr, pr = platform_rates_float(consts, *w, r, p)
                assert _same(r, roll[i]) or math.isclose(r, roll[i], abs_tol=1e-12)
                assert _same(p, pitch[i]) or math.isclose(p, pitch[i], abs_tol=1e-12)
                assert s == st[i]
                assert _same(rr, rates[i, 0]) or math.isclose(rr, rates[i, 0], abs_tol=1e-9)
                assert _same(pr, rates[i, 1]) or math.isclose(pr, rates[i, 1], abs_tol=1e-9)


@pytest.mark.parametrize("form", ["python", "c"])
def test_the_multi_set_orientation_dk_equals_one_reference_call_per_set(rig6, form):
    mech = rig6.mechanism
    rng = np.random.default_rng(4)
    poses = mech.sample_workspace(rng, 400, rig6.workspace, length_limits_mm=rig6.length_limits_mm())
    ang = mech.body_angles(poses) + rng.normal(0, 0.01, (len(poses), 14))
    ang[:3, 4] = np.nan  # leg 3's u1: the sets with leg 3 are invalid, the others solve
    ang[3, 13] = np.nan  # pitch: every set invalid
    lim = rig6.length_limits_mm()
    limt = tuple((float(a), float(b)) for a, b in np.broadcast_to(lim, (6, 2)))
    sets = [(0, 2, 4), (0, 1, 2, 3, 4, 5), (1, 3), (5, 0), (1, 2, 4)]
    statuses = set()
    for a in ang.tolist():
        guesses = rng.uniform(-1.5, 1.5, len(sets)).tolist()
        for limits, limits_ref in ((None, None), (limt, lim)):
            fast = mech.forward_orientation_sets_float(a, sets, guesses, length_limits_mm=limits, form=form)
            for legs, g, (pose, res, st) in zip(sets, guesses, fast):
                ref = mech.forward_orientation_float(a, legs, yaw_guess=g, length_limits_mm=limits_ref)
                assert all(_same(x, y) for x, y in zip(pose, ref[0])) and _same(res, ref[1]) and st == ref[2]
                statuses.add(st)
    assert len(statuses) >= 3  # solved, invalid and ambiguous samples were all compared


def _with_faults(rec, rig):
    rec = {k: v.copy() for k, v in rec.items()}
    raw = rec["imu_raw"].astype(float)
    raw[20, 2, 1] = np.nan  # a NaN register on leg 3
    raw[21, rig.imu_index("platform"), 5] = np.nan
    raw[70:, rig.imu_index("leg5")] = raw[70, rig.imu_index("leg5")]  # leg 5's IMU freezes
    raw[90, 0, :3] = 0.0  # no gravity on leg 1 for one sample
    rec["imu_raw"] = raw
    rec["t_us"][40:] += 400_000  # a gap beyond max_dt_s
    return rec


@pytest.mark.parametrize("filt,attitude", [("accel", "angles"), ("complementary", "angles"), ("kalman", "angles"),
                                           ("kalman", "mahony")])
def test_the_fast_spatial_step_equals_the_general_form_and_the_batch(rig6, filt, attitude):
    rec = _with_faults(_recording(rig6, n=140), rig6)
    cfg = EstimatorConfig.for_rig(rig6, filter=filt, attitude=attitude)
    fast, general = StreamingEstimator(rig6, cfg), StreamingEstimator(rig6, cfg, fast=False)
    assert fast.update != general.update  # the fast form is the one installed
    out_f, out_g = [], []
    for t, imu, pot in zip(rec["t_us"], rec["imu_raw"], rec["pot_raw"]):
        out_f.append(fast.update(int(t), imu.tolist(), pot.tolist()))
        out_g.append(general.update(int(t), imu.tolist(), pot.tolist()))
    for a, b in zip(out_f, out_g):
        assert a.t_us == b.t_us and a.status == b.status
        for field in ("angle_acc_deg", "rate_dps", "angle_deg"):
            np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=0, atol=1e-9)
        assert a.lls.keys() == b.lls.keys() and a.pose.keys() == b.pose.keys()
        for name in a.lls:
            x_y_yaw_residual = [0, 1, 2, 4]
            np.testing.assert_allclose([a.lls[name][i] for i in x_y_yaw_residual],
                                       [b.lls[name][i] for i in x_y_yaw_residual], rtol=0, atol=1e-9)
            np.testing.assert_allclose(a.lls[name][3], b.lls[name][3], rtol=0, atol=1e-9)
            assert a.lls[name][5] == b.lls[name][5]
        for name in a.pose:
            np.testing.assert_allclose(a.pose[name], b.pose[name], rtol=0, atol=1e-9)
    statuses = {s.status for s in out_f}
    assert len(statuses) >= 3  # the faults were seen (NaN, dead IMU, gap)
    batch = estimate_batch(rig6, cfg, rec["t_us"], rec["imu_raw"], rec["pot_raw"])
    assert [s.status for s in out_f] == batch.status.tolist()
    for name, track in batch.lls.items():
        np.testing.assert_allclose([s.pose[name] for s in out_f], track.pose, rtol=0, atol=1e-9)


def test_the_c_form_is_built_and_a_missing_library_says_how_to_build_it(rig6, tmp_path, monkeypatch):
    assert orientation_c.available()  # `make build` (make test runs it) builds firmware_proto/orientation6
    with pytest.raises(orientation_c.OrientationLibraryError, match="liborientation6.so: orientation DK library "
                                                                    "not built; run `make build`"):
        monkeypatch.setattr(orientation_c, "_lib", None)
        orientation_c.load_library(tmp_path / "liborientation6.so")


def test_a_mahony_platform_without_a_first_reading_has_no_pitch_in_every_form(rig6):
    # a NaN register on the platform's first sample: the filter has not started, so its roll
    # and pitch are NaN in the batch form, the general and the fast step (never a clamped 90°)
    rec = _recording(rig6, n=20)
    raw = rec["imu_raw"].astype(float)
    raw[0, rig6.imu_index("platform"), 0] = np.nan
    cfg = EstimatorConfig.for_rig(rig6, filter="kalman", attitude="mahony")
    batch = estimate_batch(rig6, cfg, rec["t_us"], raw, rec["pot_raw"])
    assert np.isnan(batch.angle_deg[0, 12:]).all() and np.isfinite(batch.angle_deg[1:, 12:]).all()
    for fast in (True, False):
        est = StreamingEstimator(rig6, cfg, fast=fast)
        out = [est.update(int(t), r.tolist(), p.tolist()) for t, r, p in zip(rec["t_us"], raw, rec["pot_raw"])]
        np.testing.assert_allclose([o.angle_deg for o in out], batch.angle_deg, rtol=0, atol=1e-9)


def test_threads_solving_at_once_get_their_own_samples_answers(rig6):
    # the C form's buffers are per thread: two threads solving different samples at once
    # get exactly the single-threaded answers
    mech = rig6.mechanism
    rng = np.random.default_rng(5)
    poses = mech.sample_workspace(rng, 300, rig6.workspace, length_limits_mm=rig6.length_limits_mm())
    ang = (mech.body_angles(poses) + rng.normal(0, 0.01, (len(poses), 14))).tolist()
    sets = [(0, 2, 4), (0, 1, 2, 3, 4, 5)]
    want = [mech.forward_orientation_sets_float(a, sets, (0.0, 0.0), form="python") for a in ang]
    wrong = {}

    def work(name, order):
        wrong[name] = sum(mech.forward_orientation_sets_float(ang[i], sets, (0.0, 0.0), form="c") != want[i]
                          for _ in range(20) for i in order)

    threads = [threading.Thread(target=work, args=(n, o)) for n, o in (("a", range(300)), ("b", range(299, -1, -1)))]
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads often, inside the wrapper's copies too
    try:
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(interval)
    assert wrong == {"a": 0, "b": 0}
