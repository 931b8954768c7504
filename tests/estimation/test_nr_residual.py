"""NR's per-sample length residual (issue 15, item 8: every NR sample carries its residual and a
converged flag): max over actuators of |L(pose) - l| at the iterate NR stopped at, checked
against the kind's own inverse kinematics at the converged pose and, for unconverged samples,
at the iterate the array form of NR reaches from the same warm start; NaN for a count outside
the ADC; the streaming form equal to the batch form."""

import math

import numpy as np
import pytest
from synthetic_recording import make_recording

from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.pipeline import StreamingEstimator, estimate_batch

UNCLOSABLE_COUNTS = (1023, 0, 1023)  # no real assembly mode: NR cannot converge


def _recording(rig):
    rec = make_recording(rig, n=240, accel_noise_g=0.004, gyro_noise_dps=0.2, seed=5)
    rec["pot_raw"][(70, 71),] = UNCLOSABLE_COUNTS
    rec["pot_raw"][120, 2] = 1024 + 3  # outside the 10-bit ADC
    return rec


@pytest.mark.parametrize("iterations", [1, 3])
def test_the_residual_is_the_length_error_where_nr_stopped(rig, iterations):
    config = EstimatorConfig(nr_iterations=iterations)
    rec = _recording(rig)
    est = estimate_batch(rig, config, rec["t_us"], rec["imu_raw"], rec["pot_raw"])
    mech, res, conv, lengths = rig.mechanism, est.nr_residual_mm, est.nr_converged, est.pot_lengths_mm
    pose = est.pose["nr"]
    assert res.shape == conv.shape and math.isnan(res[120]) and not conv[120]
    # converged: the kind's inverse kinematics at the pose closes to the residual, below the tolerance
    direct = np.max(np.abs(mech.lengths(pose[conv]) - lengths[conv]), axis=1)
    np.testing.assert_allclose(res[conv], direct, rtol=0, atol=1e-9)
    assert np.all(res[conv] < config.nr_tol_mm)
    # every sample, unconverged ones included: the array form of NR from the same warm start
    # (the reference chain of the documented rule: the converged pose, or an iterate whose
    # length error is below nr.reuse_limit_mm), its residual from the kind's inverse kinematics
    cfg = config.bound(rig)
    guess, cold = cfg.initial_guess_pose(mech), True
    for i in range(len(conv)):
        if i == 120:
            continue
        it = mech.forward_nr(lengths[i], guess, cfg.nr_initial_iterations if cold else cfg.nr_iterations, cfg.nr_tol_mm)
        expected = float(np.max(np.abs(mech.lengths(it.pose) - lengths[i])))
        assert res[i] == pytest.approx(expected, rel=1e-9, abs=1e-12), i
        assert bool(it.status == 0) == conv[i] and (conv[i] or res[i] >= cfg.nr_tol_mm), i
        if conv[i] or expected < cfg.nr_reuse_limit_mm:
            guess = it.pose
        cold = cold and not conv[i]
    assert (~conv).sum() >= 4
    assert res[70] > 1.0  # no assembly closes these lengths: the loops stay open by millimetres


def test_streaming_carries_the_batch_residual(rig):
    config = EstimatorConfig(nr_iterations=1)
    rec = _recording(rig)
    est = estimate_batch(rig, config, rec["t_us"], rec["imu_raw"], rec["pot_raw"])
    s = StreamingEstimator(rig, config)
    stream = [s.update(int(t), list(imu), list(pot)) for t, imu, pot in zip(rec["t_us"], rec["imu_raw"], rec["pot_raw"])]
    got = np.array([e.nr[6] for e in stream])
    np.testing.assert_array_equal(np.isnan(got), np.isnan(est.nr_residual_mm))
    np.testing.assert_allclose(got, est.nr_residual_mm, rtol=0, atol=1e-12, equal_nan=True)
