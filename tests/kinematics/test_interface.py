"""Every registered mechanism kind against the interface (hil/core/kinematics/interface.py), checked
by independent computations: finite differences, round trips and rotation invariants. The
tests are parametrised over MECHANISM_KINDS with each kind's shipped rig, so a new kind is
covered as soon as it registers and ships a rig."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from hil.core.kinematics import MECHANISM_KINDS, kind_modules
from hil.core.kinematics.interface import DK_OK, ForwardResult, InverseResult, Mechanism, pose_names
from hil.core.rig import load_rig

ROOT = Path(__file__).resolve().parents[2]


def _shipped_rigs():
    rigs = {}
    for path in sorted((ROOT / "rigs").glob("*.toml")):
        kind = re.search(r'^kind\s*=\s*"([^"]+)"', path.read_text(encoding="utf-8"), re.M)
        if kind and kind.group(1) in MECHANISM_KINDS:
            rigs.setdefault(kind.group(1), path)
    return rigs


RIGS = _shipped_rigs()


def test_every_registered_kind_ships_a_rig():
    assert set(RIGS) == set(MECHANISM_KINDS)


@pytest.fixture(params=sorted(RIGS), scope="module")
def rig(request):
    return load_rig(RIGS[request.param])


@pytest.fixture(scope="module")
def poses(rig):
    return rig.mechanism.sample_workspace(np.random.default_rng(7), 40, rig.workspace)


def test_kind_implements_the_protocol(rig):
    mech = rig.mechanism
    assert isinstance(mech, Mechanism)
    assert mech.dof == sum(c.independent for c in mech.pose_coordinates)
    assert len(mech.actuators) == len(rig.actuators)
    assert {imu.body for imu in rig.imus} <= {b.name for b in mech.bodies}
    assert set(rig.workspace) == set(pose_names(mech))


def test_workspace_samples_lie_in_the_box(rig, poses):
    lo = np.array([rig.workspace[n][0] for n in pose_names(rig.mechanism)])
    hi = np.array([rig.workspace[n][1] for n in pose_names(rig.mechanism)])
    edge = poses.copy()
    edge[:, [c.angular for c in rig.mechanism.pose_coordinates]] = np.degrees(
        edge[:, [c.angular for c in rig.mechanism.pose_coordinates]])
    assert poses.shape == (40, len(lo)) and np.all(edge >= lo - 1e-9) and np.all(edge <= hi + 1e-9)


def test_inverse_shapes_and_rotations_are_proper(rig, poses):
    mech = rig.mechanism
    ik = mech.inverse(poses)
    assert isinstance(ik, InverseResult)
    assert ik.actuators.shape == (40, len(mech.actuators)) and ik.reachable.all()
    R = ik.rotations
    assert R.shape == (40, len(mech.bodies), 3, 3)
    np.testing.assert_allclose(np.swapaxes(R, -1, -2) @ R, np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


def test_prismatic_values_are_joint_distances(rig, poses):
    mech = rig.mechanism
    ik = mech.inverse(poses)
    base = np.asarray(mech.base_joints_mm, dtype=float)
    base = np.concatenate([base, np.zeros(base.shape[:-1] + (3 - base.shape[-1],))], axis=-1)
    dist = np.linalg.norm(ik.platform_joints_mm - base, axis=-1)
    # rotary actuators (a 3-RRS's knee angles) are checked against eq. (1) in their kind's tests
    prismatic = [a.kind == "prismatic" for a in mech.actuators]
    np.testing.assert_allclose(ik.actuators[:, prismatic], dist[:, prismatic], rtol=1e-12)


def test_forward_nr_recovers_the_pose_from_a_warm_start(rig, poses):
    mech = rig.mechanism
    lengths = mech.inverse(poses).actuators
    guess = poses + 0.01 * np.where([c.angular for c in mech.pose_coordinates], 1.0, 50.0)
    fr = mech.forward_nr(lengths, guess, iterations=12)
    assert isinstance(fr, ForwardResult) and np.all(fr.status == DK_OK)
    np.testing.assert_allclose(fr.pose, poses, atol=1e-7)
    assert np.all(fr.residual < 1e-6)


def test_forward_nr_flags_non_finite_input(rig, poses):
    mech = rig.mechanism
    lengths = mech.inverse(poses[:2]).actuators
    lengths[1, 0] = np.nan
    fr = mech.forward_nr(lengths, poses[:2], iterations=5)
    assert fr.status[0] == DK_OK and fr.status[1] != DK_OK


def test_forward_all_contains_the_true_pose(rig, poses):
    mech = rig.mechanism
    if "forward_all" not in mech.capabilities:
        with pytest.raises(NotImplementedError):
            mech.forward_all(mech.inverse(poses[0]).actuators)
        return
    for pose in poses[:5]:
        modes = mech.forward_all(mech.inverse(pose).actuators)
        assert np.min(np.max(np.abs(modes.pose - pose), axis=1)) < 1e-6 and np.all(modes.residual < 1e-6)


def test_forward_orientation_inverts_the_true_angles(rig, poses):
    mech = rig.mechanism
    if "forward_orientation" not in mech.capabilities:
        # a kind without it says so when asked (as forward_all above), never answers wrongly
        with pytest.raises(NotImplementedError):
            mech.forward_orientation(mech.body_angles(poses))
        return
    fr = mech.forward_orientation(mech.body_angles(poses))
    assert np.all(fr.status == DK_OK)
    np.testing.assert_allclose(fr.pose, poses, atol=1e-6)


def test_jacobian_matches_finite_differences(rig, poses):
    mech = rig.mechanism
    h = 1e-5
    for pose in poses[:5]:
        J = mech.jacobian(pose)
        fd = np.empty_like(J)
        for j in range(len(pose)):
            step = np.zeros(len(pose))
            step[j] = h
            fd[:, j] = (mech.inverse(pose + step).actuators - mech.inverse(pose - step).actuators) / (2 * h)
        np.testing.assert_allclose(J, fd, atol=1e-6 * (1 + np.abs(fd).max()))


def test_body_motion_matches_differences_of_the_rotations(rig, poses):
    mech = rig.mechanism
    rng = np.random.default_rng(3)
    for pose in poses[:5]:
        rate = rng.normal(0, 1, len(pose)) * np.where([c.angular for c in mech.pose_coordinates], 0.3, 20.0)
        h = 1e-6
        R0 = mech.inverse(pose).rotations
        Rp, Rm = mech.inverse(pose + h * rate).rotations, mech.inverse(pose - h * rate).rotations
        motion = mech.body_motion(pose, rate, np.zeros_like(rate))
        np.testing.assert_allclose(motion.rotations, R0, atol=1e-12)
        # [ω]× = Ṙ Rᵀ, expressed in the base frame
        W = ((Rp - Rm) / (2 * h)) @ np.swapaxes(R0, -1, -2)
        omega = np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], axis=-1)
        np.testing.assert_allclose(motion.angular_velocity, omega, atol=1e-6)


def test_point_motion_matches_differences_of_the_position(rig, poses):
    mech = rig.mechanism
    pose = poses[0]
    rate = np.full(len(pose), 0.2) * np.where([c.angular for c in mech.pose_coordinates], 1.0, 50.0)
    point = np.array([30.0, -10.0, 5.0])
    h = 1e-6
    zero = np.zeros_like(rate)
    for body in range(len(mech.bodies)):
        pos, vel, _ = mech.point_motion(pose, rate, zero, body, point)
        pp = mech.point_motion(pose + h * rate, rate, zero, body, point)[0]
        pm = mech.point_motion(pose - h * rate, rate, zero, body, point)[0]
        np.testing.assert_allclose(vel, (pp - pm) / (2 * h), atol=1e-5)
        # the point is fixed on the body: its position is the body origin plus R · point
        R = mech.inverse(pose).rotations[body]
        origin = mech.point_motion(pose, rate, zero, body, np.zeros(3))[0]
        np.testing.assert_allclose(pos, origin + R @ point, atol=1e-9)


def test_singularity_is_zero_at_a_constructed_singular_pose(rig, poses):
    mech = rig.mechanism
    measure = mech.singularity(poses)
    assert np.all((measure > 0) & (measure <= 1))
    a = np.asarray(mech.base_joints_mm, dtype=float)
    b = np.asarray(mech.platform_joints_mm, dtype=float)
    singular = np.zeros(len(poses[0]))
    if mech.planar:
        # gamma = 0 and platform joint 1 at p: leg k's line passes through p when p lies on the
        # line through a_k along b_k − b_1. Where those lines of legs 2 and 3 meet, all three
        # legs' lines are concurrent: rotation about p is free to first order.
        d2, d3 = b[1] - b[0], b[2] - b[0]
        s = np.linalg.solve(np.column_stack([d2, -d3]), a[1] - a[2])
        singular[:2] = a[1] - s[0] * d2 - b[0]
    else:
        # both plates parallel and in one plane: every leg horizontal, z not held to first order
        assert np.ptp(a[:, 2]) == 0 and np.ptp(b[:, 2]) == 0
        singular[2] = a[0, 2] - b[0, 2]
    assert float(mech.singularity(singular)) < 1e-9


def test_no_module_outside_its_kind_names_a_kind_module():
    # Nothing outside a kind's module imports or looks up that module by name: the rest of the
    # bench reaches kinds through rig.mechanism (the interface) only.
    kinds = kind_modules()
    assert "planar_3rpr" in kinds
    pattern = re.compile(r"\b(?:hil\.kinematics\.|from hil\.kinematics import .*\b)(" + "|".join(kinds) + r")\b"
                         r"|import_module\(type\(")
    offenders = []
    for top in ("hil", "vision", "firmware_proto"):
        for path in (ROOT / top).rglob("*.py"):
            rel = path.relative_to(ROOT).as_posix()
            if rel in {f"hil/core/kinematics/{k}.py" for k in kinds}:
                continue
            for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                if pattern.search(line):
                    offenders.append(f"{rel}:{n}: {line.strip()}")
    assert offenders == []
