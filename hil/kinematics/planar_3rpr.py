"""Planar 3-RPR parallel mechanism: inverse kinematics, body motion, Newton-Raphson
and all assembly modes of the direct kinematics.

Pose ``(x_mm, y_mm, gamma_rad)``: position of the platform frame origin {2} in the
base frame {1} and the platform rotation (radians inside the maths, degrees only at
the edges). Every function is vectorised over leading axes of its array arguments.

Bodies: ``leg1..leg3`` (frame origin at base joint J_k,1, x axis towards J_k,2, i.e.
{1} rotated by phi_k) and ``platform`` (origin {2}, {1} rotated by gamma).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hil.kinematics import register_kind

BODY_NAMES = ("leg1", "leg2", "leg3", "platform")


@register_kind
@dataclass(frozen=True)
class Planar3RPR:
    """Geometry of a planar 3-RPR: base joints in {1}, platform joints in {2}, mm."""

    base_joints_mm: np.ndarray  # (3, 2): 1p_1J_k,1
    platform_joints_mm: np.ndarray  # (3, 2): 2p_2J_k,2

    kind = "planar_3rpr"
    pose_names = ("x_mm", "y_mm", "gamma_deg")
    body_names = BODY_NAMES
    n_actuators = 3
    # Values the streaming estimators read as plain floats (no per-sample numpy).
    _floats: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        a = np.array(self.base_joints_mm, dtype=float).reshape(3, 2)
        b = np.array(self.platform_joints_mm, dtype=float).reshape(3, 2)
        a.setflags(write=False)
        b.setflags(write=False)
        object.__setattr__(self, "base_joints_mm", a)
        object.__setattr__(self, "platform_joints_mm", b)
        object.__setattr__(self, "_floats", (tuple(map(float, a.ravel())), tuple(map(float, b.ravel()))))

    @classmethod
    def from_table(cls, reader) -> "Planar3RPR":
        a = reader.matrix("base_joints_mm", (3, 2), limit_abs=1e5)
        b = reader.matrix("platform_joints_mm", (3, 2), limit_abs=1e5)
        geom = cls(a, b)
        # A degenerate (collinear) platform or base makes every pose singular.
        for key, pts in (("base_joints_mm", a), ("platform_joints_mm", b)):
            d1, d2 = pts[1] - pts[0], pts[2] - pts[0]
            area2 = abs(d1[0] * d2[1] - d1[1] * d2[0])
            scale = max(np.dot(d1, d1), np.dot(d2, d2), 1e-300)
            if area2 < 1e-6 * scale:
                reader.fail(key, "the three joints are collinear (degenerate triangle)")
        return geom

    def body_index(self, body: str | int) -> int:
        if isinstance(body, (int, np.integer)):
            if not 0 <= int(body) < 4:
                raise ValueError(f"body index {body} not in 0..3")
            return int(body)
        try:
            return BODY_NAMES.index(body)
        except ValueError:
            raise ValueError(f"unknown body {body!r}; expected one of {BODY_NAMES}") from None


def _rot(gamma):
    c, s = np.cos(gamma), np.sin(gamma)
    return c, s


def platform_joints(geom: Planar3RPR, pose) -> np.ndarray:
    """1p_J_k,2 = 1p_12 + 1R_2 · 2p_2J_k,2 for k = 1..3, shape (..., 3, 2), mm."""
    pose = np.asarray(pose, dtype=float)
    c, s = _rot(pose[..., 2])
    b = geom.platform_joints_mm
    jx = pose[..., 0, None] + c[..., None] * b[:, 0] - s[..., None] * b[:, 1]
    jy = pose[..., 1, None] + s[..., None] * b[:, 0] + c[..., None] * b[:, 1]
    return np.stack([jx, jy], axis=-1)


def inverse(geom: Planar3RPR, pose):
    """Inverse kinematics.

    Returns ``lengths_mm`` (..., 3) by eq. (20), the leg orientation angles
    ``phi_rad`` (..., 3) (direction J_k,1 -> J_k,2 from the base x axis) and the
    platform joint positions ``platform_joints_mm`` (..., 3, 2) in {1}.
    """
    joints = platform_joints(geom, pose)
    d = joints - geom.base_joints_mm
    lengths = np.hypot(d[..., 0], d[..., 1])
    phi = np.arctan2(d[..., 1], d[..., 0])
    return lengths, phi, joints


def body_motion(geom: Planar3RPR, pose, pose_dot, pose_ddot):
    """Angle, angular rate and angular acceleration of the four bodies.

    Returns three arrays (..., 4) in the order leg1, leg2, leg3, platform (rad,
    rad/s, rad/s²) from the pose and its first two time derivatives
    (mm, mm/s, mm/s²; rad, rad/s, rad/s²).
    """
    pose = np.asarray(pose, dtype=float)
    pd = np.asarray(pose_dot, dtype=float)
    pdd = np.asarray(pose_ddot, dtype=float)
    c, s = _rot(pose[..., 2])
    b = geom.platform_joints_mm
    # R·b_k and its derivative direction J·R·b_k (J = 90° rotation).
    rbx = c[..., None] * b[:, 0] - s[..., None] * b[:, 1]
    rby = s[..., None] * b[:, 0] + c[..., None] * b[:, 1]
    dx = pose[..., 0, None] + rbx - geom.base_joints_mm[:, 0]
    dy = pose[..., 1, None] + rby - geom.base_joints_mm[:, 1]
    w = pd[..., 2, None]
    al = pdd[..., 2, None]
    # d' = v + w J R b ; d'' = a + al J R b - w² R b
    ddx = pd[..., 0, None] - w * rby
    ddy = pd[..., 1, None] + w * rbx
    dddx = pdd[..., 0, None] - al * rby - w * w * rbx
    dddy = pdd[..., 1, None] + al * rbx - w * w * rby
    rho2 = dx * dx + dy * dy
    cross1 = dx * ddy - dy * ddx
    cross2 = dx * dddy - dy * dddx
    dot1 = dx * ddx + dy * ddy
    phi = np.arctan2(dy, dx)
    phi_dot = cross1 / rho2
    # d/dt (d x d' / |d|²) = (d x d'')/|d|² - 2 (d x d')(d·d')/|d|⁴
    phi_ddot = cross2 / rho2 - 2.0 * cross1 * dot1 / (rho2 * rho2)
    angle = np.concatenate([phi, pose[..., 2, None]], axis=-1)
    rate = np.concatenate([phi_dot, w], axis=-1)
    accel = np.concatenate([phi_ddot, al], axis=-1)
    return angle, rate, accel


def point_kinematics(geom: Planar3RPR, pose, pose_dot, pose_ddot, body, point_body_mm):
    """Position, velocity and acceleration in {1} of a point fixed on a body.

    ``body`` is ``"leg1".."leg3"``, ``"platform"`` or its index 0..3;
    ``point_body_mm`` is (..., 2) or (..., 3) in the body frame (a z offset is
    carried through: the motion is planar). Returns three arrays (..., 3) in mm,
    mm/s and mm/s²; the z components of velocity and acceleration are zero.
    """
    k = geom.body_index(body)
    pose = np.asarray(pose, dtype=float)
    point = np.asarray(point_body_mm, dtype=float)
    pz = point[..., 2] if point.shape[-1] == 3 else np.zeros(point.shape[:-1])
    angle, rate, accel = body_motion(geom, pose, pose_dot, pose_ddot)
    th, w, al = angle[..., k], rate[..., k], accel[..., k]
    if k == 3:
        ox, oy = pose[..., 0], pose[..., 1]
        pd = np.asarray(pose_dot, dtype=float)
        pdd = np.asarray(pose_ddot, dtype=float)
        ovx, ovy, oax, oay = pd[..., 0], pd[..., 1], pdd[..., 0], pdd[..., 1]
    else:
        ox, oy = geom.base_joints_mm[k]
        ovx = ovy = oax = oay = 0.0
    c, s = np.cos(th), np.sin(th)
    rx = c * point[..., 0] - s * point[..., 1]
    ry = s * point[..., 0] + c * point[..., 1]
    pos = np.stack(np.broadcast_arrays(ox + rx, oy + ry, pz), axis=-1)
    vel = np.stack(np.broadcast_arrays(ovx - w * ry, ovy + w * rx, 0.0 * rx), axis=-1)
    acc = np.stack(
        np.broadcast_arrays(oax - al * ry - w * w * rx, oay + al * rx - w * w * ry, 0.0 * rx), axis=-1
    )
    return pos, vel, acc
