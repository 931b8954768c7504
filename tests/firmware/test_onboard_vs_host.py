"""Work modes 5-7: the firmware's on-board single-precision orientations and poses (ONBOARD)
match hil.core.estimation run in double precision on the same raw samples (SAMPLE, or SAMPLE_POTS
in row 7, which reads no IMU)."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_proto import messages as m
from firmware_proto.samples import as_sample, is_sample
from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.pipeline import estimate_batch
from hil.core.kinematics import planar_3rpr

from .conftest import angle_diff_deg

pytestmark = pytest.mark.firmware

FILTER_OF = {0x5A: "accel", 0x5B: "complementary", 0x5C: "kalman", 0x6A: "accel", 0x6B: "complementary",
             0x6C: "kalman", 7: "kalman"}
# float32 has a 6e-8 relative step: atan2 and the filters keep angles within a few 1e-5 deg;
# the LLS solve and the iterated NR amplify that to ~1e-4 mm and ~1e-3 mm respectively.
ANGLE_TOL_DEG = 2e-4
LLS_TOL_MM = 2e-3
NR_TOL_MM = 1e-2
NR_TOL_DEG = 1e-2


def _moving_session(make_board, mode: int, duration_us: float):
    session = make_board(seed=5)
    board = session.board
    pose = board.plant.state.pose + np.array([-5.0, 3.0, np.radians(2.0)])
    targets = planar_3rpr.inverse(board.truth_geometry, pose)[0]
    session.send(m.SetTargets(length_um=tuple(int(round(t * 1000)) for t in targets)))
    frames = session.stream(mode=mode, period_us=8000, duration_us=duration_us)
    samples = [as_sample(f.msg, len(board.rig.imus)) for f in frames if is_sample(f.msg)]
    assert all(isinstance(f.msg, m.SamplePots if mode == 7 else m.Sample) for f in frames if is_sample(f.msg))
    onboard = {o.t_us: o for o in session.of(m.Onboard, frames)}
    assert len(samples) > 30 and all(s.t_us in onboard for s in samples)
    assert all(onboard[s.t_us].work_mode == mode for s in samples)
    t_us = np.array([s.t_us for s in samples], dtype=np.int64)
    imu = np.array([s.imu for s in samples]).reshape(-1, 4, 6)
    pot = np.array([s.pot for s in samples])
    ob = [onboard[t] for t in t_us]
    return t_us, imu, pot, ob


@pytest.mark.parametrize("mode", [0x5A, 0x5B, 0x5C, 0x6A, 0x6B, 0x6C], ids=lambda v: f"{v:x}")
def test_onboard_angles_and_lls_pose_match_the_host(make_board, rig, mode):
    t_us, imu, pot, ob = _moving_session(make_board, mode, 400_000)
    est = estimate_batch(rig, EstimatorConfig(filter=FILTER_OF[mode]), t_us, imu, pot)
    angles = np.array([o.angle_deg for o in ob])
    assert np.all(np.isfinite(angles))
    assert angle_diff_deg(angles, est.angle_deg).max() < ANGLE_TOL_DEG
    pose = np.array([o.pose for o in ob])
    if mode < 0x6A:
        assert np.all(np.isnan(pose))  # rows 5a-5c compute no pose
        return
    lls = est.lls["lls2"]  # the paper's legs 1 and 3 (Fig. 8), the estimator config's first set
    ok = np.isfinite(lls.x_mm)
    assert ok.mean() > 0.9
    assert np.array_equal(np.isfinite(pose[:, 0]), ok)
    assert np.abs(pose[ok, 0] - lls.x_mm[ok]).max() < LLS_TOL_MM
    assert np.abs(pose[ok, 1] - lls.y_mm[ok]).max() < LLS_TOL_MM
    assert angle_diff_deg(pose[ok, 2], lls.gamma_deg[ok]).max() < ANGLE_TOL_DEG


def test_onboard_newton_raphson_matches_the_host(make_board, rig):
    t_us, imu, pot, ob = _moving_session(make_board, 7, 300_000)
    est = estimate_batch(rig, EstimatorConfig(), t_us, imu, pot)
    pose = np.array([o.pose for o in ob])
    assert np.all(np.isnan([o.angle_deg for o in ob]))  # row 7 uses lengths only
    assert est.nr_converged.all()
    assert np.abs(pose[:, 0] - est.nr_x_mm).max() < NR_TOL_MM
    assert np.abs(pose[:, 1] - est.nr_y_mm).max() < NR_TOL_MM
    assert angle_diff_deg(pose[:, 2], est.nr_gamma_deg).max() < NR_TOL_DEG
    assert all(o.compute_us > 0 for o in ob)
