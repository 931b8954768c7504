"""Kinematic calibration (hil.core.calibration) against synthetic sessions whose true geometry
and potentiometer errors are known: recovery, identifiability guard, and the rig file it writes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hil.core.calibrated_rig import calibrated_rig_text
from hil.core.calibration import CalibrationError, calibrate, corrected_pot_mapping, rod_directions
from hil.core.kinematics import planar_3rpr
from hil.core.rig import loads_rig, pot_to_length_mm, resolve_rig
from hil.core.trajectory import random_trajectory


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("planar_3rpr_paper")


def _true_geometry(rig):
    nominal = rig.mechanism
    rng = np.random.default_rng(11)
    return dataclasses.replace(nominal, base_joints_mm=nominal.base_joints_mm + rng.normal(0, 1.0, (3, 2)),
                               platform_joints_mm=nominal.platform_joints_mm + rng.normal(0, 1.0, (3, 2)))


def _session(rig, truth, seed, offset, gain, play, noise_mm=0.0):
    """Poses along a random trajectory and what the potentiometers read there (the model of
    hil.devices.emulator.pot_model written out here: L + o + g·(L − L_min) + ½·b·side)."""
    traj = random_trajectory(rig, 14.0, seed)
    poses = traj.pose[::3]
    lengths = planar_3rpr.inverse(truth, poses)[0]
    lmin = np.array([a.min_length_mm for a in rig.actuators])
    side = np.ones_like(lengths)
    last = np.ones(3)
    for i in range(1, len(lengths)):
        step = lengths[i] - lengths[i - 1]
        last = np.where(np.abs(step) > 1e-9, np.sign(step), last)
        side[i] = last
    measured = lengths + offset + gain * (lengths - lmin) + 0.5 * play * side
    measured += np.random.default_rng(seed).normal(0, noise_mm, measured.shape)
    return poses, measured, lmin


def test_recovers_joints_gains_and_play_of_a_known_bench(rig):
    truth = _true_geometry(rig)
    gain, play = np.array([0.004, -0.003, 0.002]), np.array([0.25, 0.3, 0.2])
    poses, measured, lmin = _session(rig, truth, 1, np.zeros(3), gain, play)
    cal = calibrate(rig.mechanism, poses, measured, lmin, fixed=("offset",))
    np.testing.assert_allclose(cal.geometry.base_joints_mm, truth.base_joints_mm, atol=0.05)
    np.testing.assert_allclose(cal.geometry.platform_joints_mm, truth.platform_joints_mm, atol=0.05)
    np.testing.assert_allclose(cal.gain, gain, atol=2e-4)
    np.testing.assert_allclose(cal.backlash_mm, play, atol=0.02)
    assert np.all(cal.rms_after_mm < 0.02) and np.all(cal.rms_before_mm > 0.1)
    assert cal.fixed == ("offset[1]", "offset[2]", "offset[3]")


def test_uncertainties_cover_the_error_of_a_noisy_calibration(rig):
    truth = _true_geometry(rig)
    poses, measured, lmin = _session(rig, truth, 2, np.zeros(3), np.zeros(3), np.zeros(3), noise_mm=0.05)
    cal = calibrate(rig.mechanism, poses, measured, lmin, fixed=("offset",), backlash=False)
    names = [p.name for p in cal.parameters]
    true_values = np.concatenate([truth.base_joints_mm.ravel(), truth.platform_joints_mm.ravel(), np.zeros(3)])
    z = (cal.values - true_values) / cal.std
    assert names[0] == "base_joints_mm[1].x" and len(names) == 15
    assert np.mean(np.abs(z) < 3) >= 0.9
    assert np.all(cal.std > 0)


def test_free_zeros_are_refused_as_unidentifiable_with_the_joints_along_the_legs(rig):
    # in the paper's narrow workspace a potentiometer zero is nearly a joint moved along its leg
    truth = _true_geometry(rig)
    poses, measured, lmin = _session(rig, truth, 3, np.array([0.2, -0.1, 0.3]), np.zeros(3), np.zeros(3))
    with pytest.raises(CalibrationError, match=r"rank-deficient .*unidentifiable together: .*offset\[\d\]"):
        calibrate(rig.mechanism, poses, measured, lmin)


def test_unknown_fixed_parameter_names_the_parameters(rig):
    poses, measured, lmin = _session(rig, rig.mechanism, 4, np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(CalibrationError, match=r"--fix base1: no such parameter; the parameters are base_joints_mm\[1\.\.3\]"):
        calibrate(rig.mechanism, poses, measured, lmin, fixed=("base1",))


def test_too_few_samples_are_refused(rig):
    poses, measured, lmin = _session(rig, rig.mechanism, 4, np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(CalibrationError, match="more samples than parameters"):
        calibrate(rig.mechanism, poses[:10], measured[:10], lmin, fixed=("offset",))


def test_corrected_mapping_undoes_zero_and_slope_errors(rig):
    lmin = np.array([168.0, 168.0, 168.0])
    offset, gain = np.array([0.3, -0.2, 0.1]), np.array([0.01, -0.005, 0.0])
    true = np.array([[170.0, 200.0, 260.0], [250.0, 190.0, 180.0]])
    read = true + offset + gain * (true - lmin)  # what the potentiometer reports
    zero, stroke = corrected_pot_mapping(lmin, [100.0] * 3, offset, gain)
    counts = (read - lmin) / 100.0  # the nominal mapping's fraction of the stroke
    np.testing.assert_allclose(zero + counts * stroke, true, atol=1e-9)


def test_calibrated_rig_file_loads_and_maps_counts_to_true_lengths(rig):
    truth = _true_geometry(rig)
    gain = np.array([0.004, -0.003, 0.002])
    poses, measured, lmin = _session(rig, truth, 1, np.zeros(3), gain, np.zeros(3))
    cal = calibrate(rig.mechanism, poses, measured, lmin, fixed=("offset",), backlash=False)
    text = calibrated_rig_text(rig, cal, note="test calibration\nsecond line")
    assert text.startswith("# test calibration\n# second line\n")
    calibrated = loads_rig(text, "calibrated.toml")
    np.testing.assert_allclose(calibrated.mechanism.base_joints_mm, cal.geometry.base_joints_mm, atol=1e-4)
    assert calibrated.rig_id == rig.rig_id and len(calibrated.imus) == len(rig.imus)
    raw = np.array([[100, 500, 900]])
    nominal_length = pot_to_length_mm(rig, raw)
    expected = lmin + (nominal_length - lmin) / (1 + cal.gain)
    np.testing.assert_allclose(pot_to_length_mm(calibrated, raw), expected, atol=1e-3)


def test_rod_directions_hold_through_pauses_and_flip_on_reversal():
    up = np.linspace(200, 210, 50)
    pause = np.full(20, 210.0)
    down = np.linspace(210, 205, 30)
    d = rod_directions(np.concatenate([up, pause, down])[:, None])[:, 0]
    assert np.all(d[:68] == 1) and np.all(d[-25:] == -1)
