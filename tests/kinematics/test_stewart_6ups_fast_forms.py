"""The 6-UPS batch forms laid out for speed give, bit for bit, the numbers of the same
equations evaluated pose by pose and leg by leg (so only the layout changed, not the maths)."""

from __future__ import annotations

import numpy as np
import pytest

from hil.core.kinematics.stewart_6ups import Stewart6UPS, _ArrayOps, _rpy_terms

GEOM = Stewart6UPS.semi_regular(150.0, 100.0, 30.0, 20.0)
# explicit, non-tangential U-joint axes: the y axis is then not a plain tangent
TILTED = Stewart6UPS(GEOM.base_joints_mm, GEOM.platform_joints_mm,
                     np.array([[np.cos(t), np.sin(t), 0.3] for t in np.linspace(0.2, 5.9, 6)]))


def _poses(rng, n):
    return np.column_stack([rng.uniform(-25, 25, (n, 2)), 200 + rng.uniform(-25, 25, n),
                            np.radians(rng.uniform(-15, 15, (n, 3)))])


def _inverse_one(geom, pose):
    """`inverse`'s equations for one pose, leg by leg in float64 scalars (the rotation terms
    from the same `_rpy_terms`, so the same cos and sin)."""
    R = [float(v[0]) for v in _rpy_terms(np.array([pose[3]]), np.array([pose[4]]), np.array([pose[5]]), _ArrayOps)]
    lengths, legs, joints, ok = [], [], [], True
    for (bx, by, bz), (px, py, pz), a in zip(geom.base_joints_mm, geom.platform_joints_mm, geom.u_axes):
        d = [pose[i] + ((R[3 * i] * px + R[3 * i + 1] * py) + R[3 * i + 2] * pz) - b
             for i, b in zip(range(3), (bx, by, bz))]
        L = np.sqrt((d[0] * d[0] + d[1] * d[1]) + d[2] * d[2])
        x = [c / L for c in d]
        y = [a[1] * x[2] - a[2] * x[1], a[2] * x[0] - a[0] * x[2], a[0] * x[1] - a[1] * x[0]]
        ny = np.sqrt((y[0] * y[0] + y[1] * y[1]) + y[2] * y[2])
        y = [c / ny for c in y]
        z = [x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]]
        lengths.append(L)
        legs.append([[x[i], y[i], z[i]] for i in range(3)])
        joints.append([d[0] + bx, d[1] + by, d[2] + bz])
        ok = ok and L > 0 and ny > 1e-9
    return np.array(lengths), np.array(legs + [np.reshape(R, (3, 3))]), np.array(joints), ok


@pytest.mark.parametrize("geom", [GEOM, TILTED], ids=["tangential axes", "tilted axes"])
@pytest.mark.parametrize("n", [1, 4, 64, 65, 1025, 2500])
def test_batch_inverse_is_bit_equal_to_the_pose_by_pose_equations(geom, n):
    rng = np.random.default_rng(40 + n)
    poses = _poses(rng, n)
    inv = geom.inverse(poses)
    for i in sorted(set(rng.choice(n, min(n, 12), replace=False).tolist()) | {0, n - 1}):
        lengths, rot, joints, ok = _inverse_one(geom, poses[i])
        np.testing.assert_array_equal(inv.actuators[i], lengths)
        np.testing.assert_array_equal(inv.rotations[i], rot)
        np.testing.assert_array_equal(inv.platform_joints_mm[i], joints)
        assert inv.reachable[i] == ok


def test_batch_inverse_keeps_the_leading_shape_and_flags_nan_poses_unreachable():
    poses = _poses(np.random.default_rng(5), 24).reshape(2, 3, 4, 6)
    poses[1, 2, 3, 4] = np.nan
    inv = GEOM.inverse(poses)
    assert inv.actuators.shape == (2, 3, 4, 6) and inv.rotations.shape == (2, 3, 4, 7, 3, 3)
    assert inv.platform_joints_mm.shape == (2, 3, 4, 6, 3) and inv.reachable.shape == (2, 3, 4)
    assert not inv.reachable[1, 2, 3] and inv.reachable.sum() == 23
    flat = GEOM.inverse(poses.reshape(-1, 6))
    np.testing.assert_array_equal(inv.rotations.reshape(-1, 7, 3, 3), flat.rotations)
    one = GEOM.inverse(poses[0, 0, 0])
    assert one.rotations.shape == (7, 3, 3)
    np.testing.assert_array_equal(one.rotations, flat.rotations[0])
