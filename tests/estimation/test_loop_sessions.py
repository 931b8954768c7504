"""Sessions on a kind without orientation-based direct kinematics (a loop file, the tripod gimbal):
the chain runs the IMUs' attitude filters and the length-based DK through the kind's
warm-started forward solve, leaves the orientation poses out and says so; the batch and the
streaming forms agree; the length-based pose is the plant's (the emulator's truth)."""

from __future__ import annotations

import numpy as np
import pytest

from hil.core.estimation.chain import orientation_leg_sets, skipped_estimators
from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.pipeline import StreamingEstimator, estimate_batch
from hil.core.rig import resolve_rig
from hil.core.trajectory import trajectory_from_spec
from hil.devices.emulator.device import EmulatorConfig
from hil.devices.emulator.pot_model import PotNoise
from hil.host.replay import replay_session
from hil.sweep.freerun import record_free_run


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("tripod_gimbal")


@pytest.fixture(scope="module")
def session(rig, tmp_path_factory):
    path = tmp_path_factory.mktemp("tripod") / "s.mcap"
    record_free_run(rig, trajectory_from_spec(rig, "random", 1.0, 0), path,
                    emulator=EmulatorConfig(seed=3, joint_error_mm=0.0,
                                            pot_noise=PotNoise(offset_mm=0.0, gain_error=0.0, backlash_mm=0.0)),
                    rate_hz=100.0, work_mode=4, estimator=EstimatorConfig.for_rig(rig))
    return replay_session(path)


def test_a_kind_without_orientation_dk_has_no_leg_sets_to_solve_and_says_so(rig):
    config = EstimatorConfig.for_rig(rig)
    assert config.lls_leg_sets  # configured (the configuration's own checks) but not solved
    assert orientation_leg_sets(rig.mechanism, config) == ()
    assert "no orientation-based direct kinematics" in skipped_estimators(rig.mechanism)[0]
    planar = resolve_rig("planar_3rpr_paper")
    assert skipped_estimators(planar.mechanism) == ()
    assert orientation_leg_sets(planar.mechanism, EstimatorConfig.for_rig(planar)) == ((1, 3), (1, 2, 3))


def test_replay_evaluates_the_length_based_pose_and_the_platform_filters(session):
    metrics = session.session.metrics
    assert set(metrics["pose"]) == {"nr"}
    assert any("no orientation-based direct kinematics" in n for n in session.notes)
    # ideal potentiometers and joints: the length-based DK is the plant's pose to its
    # quantisation (12 bits over 35-60 mm strokes: ~0.01 mm of length)
    for axis, stats in metrics["pose"]["nr"].items():
        limit = 0.02 if axis.endswith("_mm") else 0.2
        assert stats["rmse"] < limit, (axis, stats)
    # the camera IMU's filtered roll and pitch follow the platform's
    for name in ("platform.roll", "platform.pitch"):
        assert metrics["orientation"]["kalman"][name]["rmse"] < 1.0


def test_batch_and_streaming_forms_agree_without_orientation_poses(rig, session):
    samples, config = session.samples, session.config
    imu_raw = samples.imu_raw.reshape(-1, len(rig.imus), 6)
    batch = estimate_batch(rig, config, samples.t_us, imu_raw, samples.pot_raw)
    assert batch.lls == {} and set(batch.pose) == {"nr"}
    stream = StreamingEstimator(rig, config)
    rows = [stream.update(int(t), imu, pot) for t, imu, pot in zip(samples.t_us, imu_raw, samples.pot_raw)]
    assert all(r.lls == {} for r in rows)
    np.testing.assert_allclose(np.array([r.pose["nr"] for r in rows]), batch.pose["nr"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.array([r.angle_deg for r in rows]), batch.angle_deg, rtol=0, atol=1e-9,
                               equal_nan=True)
