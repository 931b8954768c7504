"""The planar chain's streaming step (StreamingEstimator._update_planar, plain floats in one
method) against the batch form and against itself fed the same registers in other forms, and
the planar kind's plain-float lengths against the NR terms they are written from."""

import math

import numpy as np
import pytest

from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.pipeline import STATUS_DT_GAP, STATUS_IMU_DEAD, StreamingEstimator, estimate_batch
from hil.core.kinematics.planar_3rpr import _nr_evaluate

from synthetic_recording import make_recording


def _faulty(rig):
    """A recording with a frozen leg IMU, a NaN register, a repeated time stamp and a gap."""
    rec = make_recording(rig, n=200, accel_noise_g=0.01, gyro_noise_dps=0.2, seed=4)
    raw = rec["imu_raw"].astype(float)
    leg = rig.imu_index("leg2")
    raw[40:90, leg, :] = raw[40, leg, :]
    raw[120, rig.imu_index("platform"), 3] = np.nan
    t = rec["t_us"].copy()
    t[60] = t[59]
    t[100:] += 400_000
    return dict(rec, imu_raw=raw, t_us=t)


def _run(rig, cfg, rec, form):
    est = StreamingEstimator(rig, cfg)
    out = []
    for t, imu in zip(rec["t_us"], rec["imu_raw"]):
        rows = {"lists": imu.tolist(), "tuples": [tuple(r) for r in imu.tolist()], "arrays": list(imu)}[form]
        out.append(est.update(int(t), rows))
    return out


@pytest.mark.parametrize("filt", ["complementary", "kalman"])
def test_the_planar_step_equals_the_batch_form_with_every_leg_set_and_faults(rig, filt):
    cfg = EstimatorConfig(filter=filt, lls_leg_sets=((1, 2, 3), (1, 3), (2, 3)), dead_imu_hold_s=0.05)
    rec = _faulty(rig)
    batch = estimate_batch(rig, cfg, rec["t_us"], rec["imu_raw"])
    stream = _run(rig, cfg, rec, "lists")
    status = np.array([s.status for s in stream])
    assert (status & STATUS_IMU_DEAD).any() and (status & STATUS_DT_GAP).any()  # the faults are exercised
    assert status.tolist() == batch.status.tolist()
    np.testing.assert_allclose([s.angle_deg for s in stream], batch.angle_deg, rtol=0, atol=1e-9)
    for name, track in batch.lls.items():
        got = np.array([s.lls[name][:3] + (s.lls[name][4],) for s in stream])
        want = np.column_stack([track.x_mm, track.y_mm, track.gamma_deg, track.residual_mm])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
        np.testing.assert_allclose([s.lls[name][3] for s in stream], track.lengths_mm, rtol=0, atol=1e-9)
        assert [s.lls[name][5] for s in stream] == track.status.tolist()
        np.testing.assert_allclose([s.pose[name] for s in stream], batch.pose[name], rtol=0, atol=1e-9)


@pytest.mark.parametrize("form", ["tuples", "arrays"])
def test_registers_as_tuples_or_numpy_rows_give_the_same_estimates_as_lists(rig, form):
    cfg = EstimatorConfig(filter="kalman", dead_imu_hold_s=0.05)
    rec = _faulty(rig)
    ref = _run(rig, cfg, rec, "lists")
    got = _run(rig, cfg, rec, form)
    assert repr(got) == repr(ref)  # bit for bit, NaN where NaN
    assert all(type(v) is float for e in got for v in e.angle_deg)


def test_no_hold_means_no_imu_is_ever_dead(rig):
    rec = _faulty(rig)
    rec["imu_raw"][:, 0, :] = rec["imu_raw"][0, 0, :]  # frozen for the whole recording
    stream = _run(rig, EstimatorConfig(dead_imu_hold_s=0.0), rec, "lists")
    assert not any(s.status & STATUS_IMU_DEAD for s in stream)


def test_plain_float_lengths_are_the_nr_terms_bit_for_bit(rig):
    geom = rig.mechanism
    rng = np.random.default_rng(2)
    for pose in rng.normal([0.0, 0.0, 0.0], [300.0, 300.0, 2.0], (2000, 3)).tolist():
        _, _, errs = _nr_evaluate(geom._floats, *pose, (0.0, 0.0, 0.0), math.cos, math.sin)
        assert geom.lengths_float(pose) == tuple(errs)
    assert all(math.isnan(v) for v in geom.lengths_float((math.nan, 0.0, 0.0)))
