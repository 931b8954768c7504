"""The 3-RPS kind against independent computations: the paper's eq. (4) in (u, v), the
constraints solved by scipy from scratch, random-start root finding for the complete solution
set, finite differences in time for the coupled rates, and the orientation-based direct
kinematics against NR on the lengths."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import fsolve

from hil.core.kinematics.interface import DK_OK, DK_SINGULAR, rotation_rpy
from hil.core.rig import load_rig

ROOT = Path(__file__).resolve().parents[2]
RIG = load_rig(ROOT / "rigs" / "rps3_bench.toml")
MECH = RIG.mechanism
R2, R1 = 100.0, 60.0  # the rig's base_radius_mm, platform_radius_mm
PSI = (2 * np.arange(1, 4) - 1) * np.pi / 3


def _poses(n, seed=5):
    return MECH.sample_workspace(np.random.default_rng(seed), n, RIG.workspace)


def _constraints(pose):
    """t_i · (B_i − a_i) for the tangential axes, written from eq. (2) directly."""
    R = rotation_rpy(*pose[3:])
    out = []
    for psi in PSI:
        b = pose[:3] + R @ (R1 * np.array([np.cos(psi), np.sin(psi), 0.0]))
        out.append(-np.sin(psi) * b[0] + np.cos(psi) * b[1])
    return np.array(out)


def test_coupled_coordinates_satisfy_the_constraints_as_scipy_solves_them():
    for z, roll, pitch in [(220, 0.1, -0.2), (212, -0.3, 0.25), (228, 0.33, 0.3)]:
        pose = MECH.complete_pose(z, roll, pitch)
        assert pose[2] == z and pose[3] == roll and pose[4] == pitch
        np.testing.assert_allclose(_constraints(pose), 0.0, atol=1e-10)

        def f(v):
            return _constraints(np.array([v[0], v[1], z, roll, pitch, v[2]]))
        ref = fsolve(f, [0.0, 0.0, 0.0], xtol=1e-14)
        np.testing.assert_allclose(pose[[0, 1, 5]], ref, atol=1e-9)


def test_inverse_lengths_are_eq_7_from_u_and_v():
    # eq. (2): b_i = (U cos ψ, U sin ψ, V); eq. (7): L = R1 √((u − ρ)² + v²), u = U/R1, ρ = R2/R1
    for pose in _poses(10):
        J = MECH.inverse(pose).platform_joints_mm
        U = J[:, 0] * np.cos(PSI) + J[:, 1] * np.sin(PSI)
        np.testing.assert_allclose(J[:, :2], U[:, None] * np.column_stack([np.cos(PSI), np.sin(PSI)]), atol=1e-9)
        u, v = U / R1, J[:, 2] / R1
        np.testing.assert_allclose(MECH.inverse(pose).actuators, R1 * np.sqrt((u - R2 / R1) ** 2 + v ** 2), rtol=1e-12)


def test_platform_normal_gives_the_pose_with_that_normal():
    a = np.linspace(0, np.pi, 7)
    k = np.stack([0.5 * np.cos(a), 0.5 * np.sin(a), np.full(7, np.sqrt(0.75))], axis=-1)
    pose = MECH.pose_from_normal(220.0, k)
    R = rotation_rpy(pose[:, 3], pose[:, 4], pose[:, 5])
    np.testing.assert_allclose(R[:, :, 2], k, atol=1e-12)
    for p in pose:
        np.testing.assert_allclose(_constraints(p), 0.0, atol=1e-10)


def _eq4(lengths, pose):
    """The six quadratics of eq. (4) at the pose's (u_i, v_i), regular geometry."""
    J = MECH.inverse(pose).platform_joints_mm
    u = (J[:, 0] * np.cos(PSI) + J[:, 1] * np.sin(PSI)) / R1
    v = J[:, 2] / R1
    rho, lam = R2 / R1, np.asarray(lengths) / R1
    first = (u - rho) ** 2 + v ** 2 - lam ** 2
    second = [u[i] ** 2 + u[j] ** 2 + u[i] * u[j] + (v[i] - v[j]) ** 2 - 3 for i, j in ((0, 1), (0, 2), (1, 2))]
    return np.concatenate([first, second])


def _random_start_solutions(lengths, starts=300, seed=2):
    """Eq. (4) solved by fsolve in (U_i, V_i) from random starts: an independent sample of the
    solution set."""
    rng = np.random.default_rng(seed)
    rho, lam = R2 / R1, np.asarray(lengths) / R1
    found = []

    def f(x):
        u, v = x[:3], x[3:]
        return np.concatenate([(u - rho) ** 2 + v ** 2 - lam ** 2,
                               [u[i] ** 2 + u[j] ** 2 + u[i] * u[j] + (v[i] - v[j]) ** 2 - 3
                                for i, j in ((0, 1), (0, 2), (1, 2))]])
    for _ in range(starts):
        th = rng.uniform(-np.pi, np.pi, 3)
        x0 = np.concatenate([rho + lam * np.sin(th), lam * np.cos(th)])
        x, _, ok, _ = fsolve(f, x0, full_output=True, xtol=1e-13)
        if ok == 1 and np.max(np.abs(f(x))) < 1e-10:
            found.append(x)
    return np.array(found)


@pytest.mark.parametrize("pose_index", [0, 1])
def test_forward_all_finds_every_real_solution_of_eq_4(pose_index):
    pose = _poses(2, seed=11)[pose_index]
    lengths = MECH.inverse(pose).actuators
    modes = MECH.forward_all(lengths)
    assert np.all(modes.status == DK_OK) and np.all(modes.residual < 1e-6)
    for p in modes.pose:
        np.testing.assert_allclose(_eq4(lengths, p), 0.0, atol=1e-9)
        np.testing.assert_allclose(_constraints(p), 0.0, atol=1e-8)
    # mirrored pairs: (u, v) → (u, −v) is the platform reflected in the base plane
    uv = []
    for p in modes.pose:
        J = MECH.inverse(p).platform_joints_mm
        uv.append(np.concatenate([(J[:, 0] * np.cos(PSI) + J[:, 1] * np.sin(PSI)) / R1, J[:, 2] / R1]))
    uv = np.array(uv)
    mirrored = uv * np.array([1, 1, 1, -1, -1, -1])
    assert all(np.min(np.max(np.abs(uv - m), axis=1)) < 1e-8 for m in mirrored)
    # every solution random starts find is among them
    sample = _random_start_solutions(lengths)
    assert len(sample) > 50
    for x in sample:
        assert np.min(np.max(np.abs(uv - x), axis=1)) < 1e-7


def test_forward_nr_float_equals_the_batch_form():
    poses = _poses(5)
    lengths = MECH.inverse(poses).actuators
    guess = poses + np.array([3, -3, 4, 0.05, -0.04, 0.02])
    batch = MECH.forward_nr(lengths, guess, 3)
    for k in range(5):
        one = MECH.forward_nr_float(tuple(lengths[k]), tuple(guess[k]), 3)
        assert one.status == batch.status[k] and one.iterations == batch.iterations[k]
        np.testing.assert_array_equal(one.pose, batch.pose[k])


def test_coupled_rates_and_accelerations_match_differences_in_time():
    def s(t):
        return np.stack([220 + 5 * np.sin(t), 0.2 * np.sin(1.3 * t), 0.25 * np.cos(0.7 * t)], axis=-1)
    t, h = 0.8, 1e-4
    pose = MECH.complete_independent(s(t))
    rates = np.zeros(6)
    accs = np.zeros(6)
    rates[[2, 3, 4]] = (s(t + h) - s(t - h)) / (2 * h)
    accs[[2, 3, 4]] = (s(t + h) - 2 * s(t) + s(t - h)) / h ** 2
    rates, accs = MECH.complete_motion(pose, rates, accs)
    p = [MECH.complete_independent(s(t + k * h)) for k in (-1, 0, 1)]
    np.testing.assert_allclose(rates, (p[2] - p[0]) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(accs, (p[2] - 2 * p[1] + p[0]) / h ** 2, atol=2e-3)


def test_orientation_dk_inverts_the_true_angles_and_three_legs_beat_one_under_noise():
    poses = _poses(200, seed=9)
    angles = MECH.body_angles(poses)
    exact = MECH.forward_orientation(angles)
    assert np.all(exact.status == DK_OK)
    np.testing.assert_allclose(exact.pose, poses, atol=1e-8)
    # 0.1° noise on the IMU angles: the fused height stays within a few mm; one leg alone is
    # worse on average (the fusion's point), and the residual is the legs' disagreement
    rng = np.random.default_rng(1)
    noisy = angles + np.radians(0.1) * rng.normal(size=angles.shape)
    fused = MECH.forward_orientation(noisy)
    single = MECH.forward_orientation(noisy, legs=(0,))
    err_fused = np.abs(fused.pose[:, 2] - poses[:, 2])
    err_single = np.abs(single.pose[:, 2] - poses[:, 2])
    assert np.median(err_fused) < np.median(err_single) and np.median(err_fused) < 5.0
    assert np.all(single.residual < 1e-9) and np.all(fused.residual > 0)


def test_vertical_legs_leave_the_height_unobservable():
    # every leg vertical: B_i straight above a_i needs R1 = R2; with this rig a leg angle of 0
    # for all three legs asks for the impossible, and the sum of sin² vanishes: singular
    fr = MECH.forward_orientation(np.zeros(5))
    assert fr.status == DK_SINGULAR and np.all(np.isnan(fr.pose))


def test_the_solution_count_does_not_depend_on_the_scan_grid():
    # roots between the last grid point and a branch's turning point are found too
    rng = np.random.default_rng(3)
    for lengths in rng.uniform(168, 268, (25, 3)):
        coarse, fine = MECH.forward_all(lengths), MECH.forward_all(lengths, grid=11520)
        assert len(coarse.pose) == len(fine.pose)
        if len(fine.pose):
            np.testing.assert_allclose(np.sort(coarse.pose[:, 2]), np.sort(fine.pose[:, 2]), atol=1e-7)


def test_kin_ik_from_height_and_normal_gives_that_normal(capfd):
    import json
    from hil.cli import main
    assert main(["kin", "ik", "--rig", "rps3_bench", "--pose", "220", "--normal", "0.5", "0.25", "0.9", "--compact"]) == 0
    out = json.loads(capfd.readouterr().out)
    p = out["pose"]
    R = rotation_rpy(*np.radians([p["roll_deg"], p["pitch_deg"], p["yaw_deg"]]))
    k = np.array([0.5, 0.25, 0.9])
    np.testing.assert_allclose(R[:, 2], k / np.linalg.norm(k), atol=1e-8)
    pose = np.array([p["x_mm"], p["y_mm"], p["z_mm"], *np.radians([p["roll_deg"], p["pitch_deg"], p["yaw_deg"]])])
    np.testing.assert_allclose(_constraints(pose), 0.0, atol=1e-6)
    np.testing.assert_allclose(out["lengths_mm"], MECH.inverse(pose).actuators, atol=1e-6)


def test_coinciding_joints_are_refused_naming_the_pair():
    """The geometry check shared with the 6-UPS (interface.coincident_joints), relative to the
    geometry's size: 1e-7 of it is the same joint, 1e-5 is another."""
    base = np.array(MECH.base_joints_mm, dtype=float)
    twin = base.copy()
    twin[2] = twin[0] + 1e-7 * np.abs(base).max()
    with pytest.raises(ValueError, match=r"base_joints_mm: joints 1 and 3 coincide"):
        type(MECH)(base_joints_mm=twin, platform_joints_mm=MECH.platform_joints_mm)
    apart = base.copy()
    apart[2] = apart[0] + np.array([1e-5, 0.0, 0.0]) * np.abs(base).max()
    near = type(MECH)(base_joints_mm=apart, platform_joints_mm=MECH.platform_joints_mm)  # accepted
    np.testing.assert_array_equal(near.base_joints_mm, apart)
