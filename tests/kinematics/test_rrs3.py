"""The 3-RRS kind against independent computations: eq. (1) and (8) both ways, the crank and
coupler frames closing the leg loop A_i → knee → B_i with the knee angle between them, the
NR and all-solutions direct kinematics from knee angles, and the orientation-based direct
kinematics from the crank IMUs and the platform's roll and pitch."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hil.core.kinematics.interface import DK_OK
from hil.core.rig import load_rig

ROOT = Path(__file__).resolve().parents[2]
RIG = load_rig(ROOT / "rigs" / "rrs3_bench.toml")
MECH = RIG.mechanism
M = N = 130.0  # crank_length_mm, coupler_length_mm


def _poses(n, seed=4):
    return MECH.sample_workspace(np.random.default_rng(seed), n, RIG.workspace)


def test_eq_1_and_eq_8_round_trip():
    phi = np.radians(np.linspace(1, 179, 50))
    L = np.sqrt(M * M + N * N - 2 * M * N * np.cos(phi))  # eq. (1), written here
    np.testing.assert_allclose(MECH.actuator_values(L), phi, atol=1e-12)
    np.testing.assert_allclose(MECH._lengths_of(phi), L, rtol=1e-14)
    assert np.isnan(MECH.actuator_values(np.array([M + N + 1.0]))).all()


def test_crank_and_coupler_close_the_leg_loop_at_the_knee_angle():
    poses = _poses(20)
    ik = MECH.inverse(poses)
    a = MECH.base_joints_mm
    xc = ik.rotations[:, 0:3, :, 0]  # crank x axes
    xn = ik.rotations[:, 3:6, :, 0]  # coupler x axes
    np.testing.assert_allclose(a + M * xc + N * xn, ik.platform_joints_mm, atol=1e-9)
    # the knee angle between the links: cos φ = −x_crank · x_coupler
    np.testing.assert_allclose(np.cos(ik.actuators), -np.sum(xc * xn, axis=-1), atol=1e-12)
    # both turn about the base revolute axis: their z axes are t_i
    np.testing.assert_allclose(ik.rotations[:, 0:3, :, 2], ik.rotations[:, 3:6, :, 2], atol=1e-15)


def test_coupler_origin_moves_with_the_knee():
    pose = _poses(1)[0]
    rate = np.zeros(6)
    rate[[2, 3, 4]] = [20.0, 0.3, -0.2]
    rate, _ = MECH.complete_motion(pose, rate, np.zeros(6))
    h = 1e-6
    p, v, _ = MECH.point_motion(pose, rate, np.zeros(6), 3, [0.0, 0.0, 0.0])
    pp = MECH.point_motion(pose + h * rate, rate, np.zeros(6), 3, [0.0, 0.0, 0.0])[0]
    pm = MECH.point_motion(pose - h * rate, rate, np.zeros(6), 3, [0.0, 0.0, 0.0])[0]
    np.testing.assert_allclose(v, (pp - pm) / (2 * h), atol=1e-5)
    np.testing.assert_allclose(p, MECH.base_joints_mm[0] + M * MECH.inverse(pose).rotations[0, :, 0], atol=1e-9)


def test_direct_kinematics_from_knee_angles():
    poses = _poses(5)
    phi = MECH.inverse(poses).actuators
    fr = MECH.forward_nr(phi, poses + np.array([2, 2, 3, 0.03, -0.03, 0.01]), 10)
    assert np.all(fr.status == DK_OK)
    np.testing.assert_allclose(fr.pose, poses, atol=1e-8)
    modes = MECH.forward_all(phi[0])
    assert np.min(np.max(np.abs(modes.pose - poses[0]), axis=1)) < 1e-7
    np.testing.assert_allclose(MECH.inverse(modes.pose).actuators, np.broadcast_to(phi[0], modes.pose[:, :3].shape),
                               atol=1e-9)


def test_orientation_dk_from_crank_angles_and_tilt():
    poses = _poses(50)
    angles = MECH.body_angles(poses)
    angles[:, 3:6] = np.nan  # no IMU on the couplers: not used
    fr = MECH.forward_orientation(angles)
    assert np.all(fr.status == DK_OK)
    np.testing.assert_allclose(fr.pose, poses, atol=1e-8)


def test_a_close_pair_of_solutions_inside_one_scan_cell_is_found():
    # two pairs of solutions 0.15° apart in θ1 (a near-tangency), closer than the 0.5° scan:
    # no sign change on the grid, found from the local minimum of the distance's parabola
    phi = np.radians([44.77603873, 51.15652456, 133.25708165])
    coarse, fine = MECH.forward_all(phi), MECH.forward_all(phi, grid=23040)
    assert len(coarse.pose) == len(fine.pose) >= 8
    np.testing.assert_allclose(np.sort(coarse.pose[:, 0]), np.sort(fine.pose[:, 0]), atol=1e-7)
    np.testing.assert_allclose(MECH.inverse(coarse.pose).actuators, np.broadcast_to(phi, (len(coarse.pose), 3)),
                               atol=1e-9)
