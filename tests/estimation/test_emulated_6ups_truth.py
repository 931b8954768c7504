"""The estimators on the emulator's own 6-UPS sensor path recover the plant's true pose.

With ideal sensors (no IMU noise or errors, exact potentiometers, truth geometry = nominal) the
only error left is the registers' quantisation, so every estimator must land within what half
an LSB explains: accelerometer-only angles, the orientation-based LLS of every leg set, and NR.
A convention mismatch between the emulator and the estimators (U-joint angles, IMU mounting,
gravity, roll/pitch order, truth units) or a wrong direct-kinematics branch shows up as errors
orders of magnitude larger. The bound is derived per sample: the first-order sensitivity of
each angle to ±½ LSB on each accelerometer axis (from the ideal, unquantised readings), of each
LLS pose to those angle bounds, and of the NR pose (J⁻¹) to ±½ LSB of the potentiometers.
"""

from pathlib import Path

import numpy as np
import pytest

from firmware_proto import StreamDecoder
from firmware_proto import messages as m
from hil.devices.emulator import EmulatedDevice, EmulatorConfig, ImuBank, ImuModel, ImuNoise, Plant, PlantState
from hil.devices.emulator import PotModel, PotNoise
from hil.devices.emulator.device import free_run
from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.observe import platform_tilt, ujoint_angles, ujoint_frame
from hil.core.estimation.pipeline import STATUS_AMBIGUOUS, StreamingEstimator, estimate_batch, leg_set_name
from hil.core.kinematics.interface import pose_from_edge
from hil.core.rig import load_rig
from hil.core.trajectory import random_trajectory

RIG = Path(__file__).resolve().parents[2] / "rigs" / "stewart_6ups_bench.toml"
LEG_SETS = ((1, 3, 5), (2, 4, 6), (1, 2, 3), (1, 2), (1, 2, 3, 4, 5, 6))


@pytest.fixture(scope="module")
def rig6():
    return load_rig(RIG)


def _rest_poses(rig, n=40, seed=3):
    """The workspace centre (the symmetric pose, where legs 1, 3, 5 have two exact fits), poses a
    hair away from it, then random poses of the workspace."""
    mech = rig.mechanism
    centre = pose_from_edge(mech, [sum(rig.workspace[k]) / 2 for k in mech.pose_names])
    rng = np.random.default_rng(seed)
    near = centre + rng.normal(0, 1, (8, 6)) * [0.2, 0.2, 0.2, 1e-4, 1e-4, 1e-4]
    return np.vstack([centre, near, mech.sample_workspace(rng, n, rig.workspace, rig.length_limits_mm())])


def _at_rest(rig, truth, poses) -> PlantState:
    """The plant at rest at each pose (its own forward kinematics of the lengths), stacked."""
    states = [Plant(rig, truth, start_pose=p).state for p in poses]
    n = len(states)
    return PlantState(t_s=np.arange(1, n + 1) * 0.005, pose=np.array([s.pose for s in states]),
                      pose_dot=np.zeros((n, 6)), pose_ddot=np.zeros((n, 6)),
                      lengths_mm=np.array([s.lengths_mm for s in states]), length_rate_mm_s=np.zeros((n, 6)),
                      drive=np.zeros((n, 6), dtype=np.int64), targets_mm=np.array([s.lengths_mm for s in states]),
                      stopped=np.zeros(n, dtype=bool), geometry=truth)


def _observed(rig, f_counts):
    """Accelerometer-only angles (N, 14) rad from readings (K, N, 3) in counts (any scale)."""
    mech = rig.mechanism
    out = []
    for b in mech.bodies:
        imu = rig.imus[rig.imu_index(b.name)]
        f = f_counts[rig.imu_index(b.name)]
        if b.role == "leg":
            U, L = ujoint_frame(mech, b.leg)
            u1, u2, _ = ujoint_angles(f, imu.R_body_sensor, U, rig.gravity_base, L)
            out += [u1, u2]
        else:
            roll, pitch, _ = platform_tilt(f, imu.R_body_sensor, rig.gravity_base)
            out += [roll, pitch]
    return np.column_stack(out)


def _angle_bounds(rig, f_counts):
    """|angle error| that ±½ LSB on each accelerometer axis can cause, first order (N, 14)."""
    base = _observed(rig, f_counts)
    bound = np.zeros_like(base)
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = 0.5
        bound += np.abs(_observed(rig, f_counts + step) - base)
    return bound


def _pose_bounds(mech, angles, angle_bounds, legs0, yaw, lim):
    """|pose error| of forward_orientation that the angle bounds can cause, first order (N, 6)."""
    kw = dict(yaw_guess=yaw, length_limits_mm=lim)
    base = mech.forward_orientation(angles, legs0, **kw).pose
    bound = np.zeros_like(base)
    for c in range(14):
        step = np.zeros(14)
        step[c] = 1.0
        bound += np.abs(mech.forward_orientation(angles + step * angle_bounds[:, c:c + 1], legs0, **kw).pose - base)
    return bound


def test_ideal_emulated_6ups_sensors_give_every_estimator_the_true_pose_to_the_lsbs(rig6):
    mech = rig6.mechanism
    ideal = ImuNoise().scaled(0.0)
    bank = ImuBank([ImuModel(rig6, i, np.random.default_rng(i), ideal) for i in range(len(rig6.imus))])
    pots = PotModel(rig6, np.random.default_rng(0), PotNoise(noise_lsb=0.0, offset_mm=0.0, gain_error=0.0, backlash_mm=0.0))
    state = _at_rest(rig6, mech, _rest_poses(rig6))
    truth, n = state.pose, len(state.pose)
    raw = np.stack(bank.read(state, np.full(n, 0.005)), axis=1)  # (N, K, 6) int16 registers
    lsb = np.array([imu.accel_lsb_mps2 for imu in rig6.imus])[:, None, None]
    f_ideal = bank.ideal_arrays(state)[..., :3] / lsb  # (K, N, 3) counts, unquantised

    # the conventions: the unquantised readings give the kind's true body angles exactly
    np.testing.assert_allclose(_observed(rig6, f_ideal), mech.body_angles(truth), rtol=0, atol=1e-9)

    cfg = EstimatorConfig.for_rig(rig6, filter="accel", lls_leg_sets=LEG_SETS, nr_iterations=20,
                                  dead_imu_hold_s=0.0)  # ideal registers may repeat: not a dead IMU here
    est = estimate_batch(rig6, cfg, np.arange(1, n + 1, dtype=np.int64) * 5000, raw, pots.read(state.lengths_mm))
    ang_bound = _angle_bounds(rig6, f_ideal)
    assert ang_bound.max() < np.radians(0.02)  # half an LSB is a few thousandths of a degree
    err = np.radians(est.angle_acc_deg) - mech.body_angles(truth)
    assert np.all(np.abs(err) <= 1.25 * ang_bound + 1e-12), np.degrees(np.abs(err).max(axis=0))

    lim = rig6.length_limits_mm()
    for legs in LEG_SETS:
        legs0 = tuple(k - 1 for k in legs)
        bound = _pose_bounds(mech, mech.body_angles(truth), ang_bound, legs0, truth[:, 5], lim)
        # the bound itself is that of quantisation, not of a branch jump
        assert bound[:, :3].max() < 1.0 and np.degrees(bound[:, 3:].max()) < 0.1, legs
        track = est.lls[leg_set_name(legs)]
        e = np.abs(track.pose - truth)
        assert np.all(e <= 1.25 * bound + 1e-9), (legs, e.max(axis=0))
        assert not np.any(track.status & STATUS_AMBIGUOUS), legs  # the actuator range rules the other branch out

    # NR: ½ LSB of every potentiometer through J⁻¹ (the lengths' sensitivity), plus NR's tolerance
    half = np.array([a.resolution_mm for a in rig6.actuators]) / 2
    jinv = np.linalg.inv(mech.jacobian(truth))
    nr_bound = np.abs(jinv) @ half + cfg.nr_tol_mm
    assert est.nr_converged.all()
    assert np.all(np.abs(est.pose["nr"] - truth) <= 1.25 * nr_bound), np.abs(est.pose["nr"] - truth).max(axis=0)


def test_an_ideal_emulated_6ups_session_keeps_every_leg_set_on_the_true_branch(rig6):
    """The free-running device (plant, IMU bank, pots, SAMPLE and SIM_TRUTH on the wire) along a
    random trajectory that starts at the symmetric pose, through the streaming estimator: legs
    1, 3, 5 used to jump to their second branch (z +186 mm, yaw −43°). Moving, the accelerometers
    also see the bodies' acceleration (up to ~0.3° of tilt here), so the bound is the physical one
    of this trajectory, far below a branch's distance."""
    seconds = 3.0
    dev = EmulatedDevice(rig6, EmulatorConfig(joint_error_mm=0.0, imu_noise=ImuNoise().scaled(0.0),
                                             pot_noise=PotNoise(noise_lsb=0.0, offset_mm=0.0, gain_error=0.0, backlash_mm=0.0), jitter_us=0.0))
    decoder = StreamDecoder()
    frames = [f.msg for step in free_run(dev, random_trajectory(rig6, seconds, seed=0), 200.0, seconds, 20.0)
              for f in decoder.feed(b"".join(step))]
    samples = [f for f in frames if isinstance(f, m.Sample)]
    truth = {f.t_us: pose_from_edge(rig6.mechanism, f.pose) for f in frames if isinstance(f, m.SimTruth)}
    assert len(samples) > 500 and len(truth) == len(samples)
    cfg = EstimatorConfig.for_rig(rig6, filter="kalman", lls_leg_sets=LEG_SETS, dead_imu_hold_s=0.0)
    est = StreamingEstimator(rig6, cfg)
    n_imu = len(rig6.imus)
    for s in samples:
        out = est.update(s.t_us, [s.imu[6 * i:6 * i + 6] for i in range(n_imu)], s.pot)
        pose = truth[s.t_us]
        for legs in LEG_SETS:
            name = leg_set_name(legs)
            e = np.abs(np.array(out.pose[name]) - pose)
            assert e[:3].max() < 1.5 and np.degrees(e[3:].max()) < 0.5, (s.t_us, name, e)
            assert not out.lls[name][5] & STATUS_AMBIGUOUS
        e = np.abs(np.array(out.pose["nr"]) - pose)
        assert e[:3].max() < 0.3 and np.degrees(e[3:].max()) < 0.1, (s.t_us, e)
