"""An NR sample that does not converge is an invalid estimate (issue 15, item 8): NaN pose plus
nr_not_converged, the same in the batch and streaming forms, and its iterate never becomes the
next sample's guess unless it nearly closes the loops (nr.reuse_limit_mm)."""

import math

import numpy as np
import pytest
from synthetic_recording import make_recording

from hil.core.estimation.config import EstimatorConfig
from hil.core.evaluation.metrics import pose_invalid_counts
from hil.core.estimation.pipeline import (
    STATUS_LENGTH_RANGE,
    STATUS_NR_NOT_CONVERGED,
    StreamingEstimator,
    estimate_batch,
)
from hil.core.kinematics.interface import DK_OK
from hil.core.rig import pot_to_length_mm

UNCLOSABLE_COUNTS = (1023, 0, 1023)  # 268, 168, 268 mm: no real assembly mode (forward_all)


def _streamed(rig, config, rec):
    s = StreamingEstimator(rig, config)
    return [s.update(int(t), list(imu), list(pot)) for t, imu, pot in zip(rec["t_us"], rec["imu_raw"], rec["pot_raw"])]


def _recording(rig, n=240, garbage_at=(), bad_count_at=()):
    rec = make_recording(rig, n=n, accel_noise_g=0.004, gyro_noise_dps=0.2, seed=3)
    for i in garbage_at:
        rec["pot_raw"][i] = UNCLOSABLE_COUNTS
    for i in bad_count_at:
        rec["pot_raw"][i, 1] = 1024 + 7  # outside the 10-bit ADC
    return rec


@pytest.mark.parametrize("iterations", [1, 3])
def test_unconverged_samples_are_nan_and_flagged_the_same_in_both_forms(rig, iterations):
    # 1 iteration from the previous pose leaves most samples above the 1e-6 mm tolerance
    config = EstimatorConfig(nr_iterations=iterations)
    rec = _recording(rig, garbage_at=(60, 61, 150), bad_count_at=(100,))
    est = estimate_batch(rig, config, rec["t_us"], rec["imu_raw"], rec["pot_raw"])
    stream = _streamed(rig, config, rec)
    conv = est.nr_converged
    assert (~conv).sum() >= 4 and conv.sum() > 0
    pose = est.pose["nr"]
    np.testing.assert_array_equal(np.isnan(pose).all(axis=1), ~conv)
    np.testing.assert_array_equal(np.isfinite(pose).all(axis=1), conv)
    np.testing.assert_array_equal((est.nr_status & STATUS_NR_NOT_CONVERGED) != 0, ~conv)
    assert est.nr_status[100] == STATUS_NR_NOT_CONVERGED | STATUS_LENGTH_RANGE
    assert np.all((est.status & est.nr_status) == est.nr_status)
    for i, e in enumerate(stream):
        assert e.nr[3] == conv[i] and e.nr[5] == est.nr_status[i]
        assert (e.status & STATUS_NR_NOT_CONVERGED != 0) == (not conv[i])
        if conv[i]:
            np.testing.assert_allclose(e.pose["nr"], pose[i], rtol=0, atol=1e-9)
        else:
            assert all(math.isnan(v) for v in e.pose["nr"]) and all(math.isnan(v) for v in e.nr[:3])
    # metrics.json's count of them, by status (the bad count is both)
    counts = pose_invalid_counts(est.nr_status, pose)
    assert counts == {"excluded": int((~conv).sum()), "nr_not_converged": int((~conv).sum()), "length_out_of_range": 1}
    # the converged poses close every leg to the tolerance (inverse kinematics, not NR's own residual)
    lengths = pot_to_length_mm(rig, rec["pot_raw"])
    err = np.abs(rig.mechanism.lengths(pose[conv]) - lengths[conv])
    assert err.max() < config.nr_tol_mm


def test_the_unclosable_sample_has_no_real_mode(rig):
    lengths = pot_to_length_mm(rig, np.array(UNCLOSABLE_COUNTS))
    assert rig.mechanism.forward_all(lengths).pose.shape[0] == 0


def test_a_garbage_sample_is_not_the_next_guess(rig):
    config = EstimatorConfig()
    k = 80
    rec = _recording(rig, garbage_at=(k,))
    lengths = pot_to_length_mm(rig, rec["pot_raw"])
    est = estimate_batch(rig, config, rec["t_us"], rec["imu_raw"], rec["pot_raw"])
    mech = rig.mechanism
    pose = est.pose["nr"]
    assert est.nr_converged[k - 1] and not est.nr_converged[k]
    # what the garbage sample's NR iterate was: far from closing the loops
    iterate, residual, status, _ = mech.forward_nr_float(tuple(lengths[k]), tuple(pose[k - 1]), config.nr_iterations,
                                                         config.nr_tol_mm)
    assert status != DK_OK and residual > config.nr_reuse_limit_mm
    # the next sample starts from the last converged pose, not from that iterate
    expected = mech.forward_nr_float(tuple(lengths[k + 1]), tuple(pose[k - 1]), config.nr_iterations, config.nr_tol_mm)
    assert expected.status == DK_OK
    np.testing.assert_allclose(pose[k + 1], expected.pose, rtol=0, atol=1e-12)
    from_garbage = mech.forward_nr_float(tuple(lengths[k + 1]), iterate, config.nr_iterations, config.nr_tol_mm)
    assert from_garbage.status != DK_OK or np.max(np.abs(np.subtract(from_garbage.pose, expected.pose))) > 1e-6
    # and the track is the one without the garbage sample from there on (both converged to the
    # same lengths at 1e-6 mm, from guesses one sample apart)
    clean = _recording(rig)
    ref = estimate_batch(rig, config, clean["t_us"], clean["imu_raw"], clean["pot_raw"]).pose["nr"]
    np.testing.assert_allclose(pose[k + 1:], ref[k + 1:], rtol=0, atol=1e-5)


def test_a_near_miss_iterate_keeps_the_track_up_with_the_motion(rig):
    """The documented rule, sample by sample: converged → its pose is the next guess; unconverged
    → NaN, and its iterate is the next guess only below reuse_limit_mm."""
    config = EstimatorConfig(nr_iterations=1)
    rec = _recording(rig, garbage_at=(50,))
    lengths = pot_to_length_mm(rig, rec["pot_raw"])
    mech = rig.mechanism
    est = estimate_batch(rig, config, rec["t_us"], rec["imu_raw"], rec["pot_raw"])
    guess, cold, reused = tuple(config.initial_guess_pose(mech)), True, 0
    for i, L in enumerate(lengths):
        r = mech.forward_nr_float(tuple(L), guess, config.nr_initial_iterations if cold else 1, config.nr_tol_mm)
        if r.status == DK_OK:
            np.testing.assert_allclose(est.pose["nr"][i], r.pose, rtol=0, atol=1e-12)
            guess, cold = r.pose, False
        else:
            assert np.isnan(est.pose["nr"][i]).all()
            if r.residual < config.nr_reuse_limit_mm:
                guess, reused = r.pose, reused + 1
    assert reused > 10
