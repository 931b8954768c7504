"""6-UPS Stewart–Gough platform: inverse kinematics, body motion, Jacobian, Newton-Raphson
and the orientation-based direct kinematics (leg directions + platform roll and pitch).

Pose (mm, rad), `SPATIAL_POSE`: t = (x, y, z), the platform frame origin in the base frame,
and R = Rz(yaw)·Ry(pitch)·Rx(roll). Leg k joins the base joint b_k (base frame) to the
platform joint p_k (platform frame): d_k = t + R p_k − b_k, length |d_k|.

Leg frames and the U joint (one convention, used by `inverse`, `body_angles` and
`forward_orientation`): a_k is the U joint's first, base-fixed axis (unit; default the
horizontal tangent a_k = e_z × b_k / |e_z × b_k|). The leg's zero frame R0_k has columns
(x0, y0, a_k) with x0 = the vertical e_z made perpendicular to a_k and y0 = a_k × x0. The
leg's body frame is R_k = R0_k · Rz(u1) · Ry(u2): u1 turns about the base-fixed axis a_k,
u2 about the second axis, the leg's y axis, which the first rotation carries. The leg's x
axis is its direction: d_k/|d_k| = R0_k (cos u1 cos u2, sin u1 cos u2, −sin u2). With the
default axes, positive u1 tilts the leg outwards, positive u2 tilts it against a_k. The
spin about the leg axis is fixed by the U joint (the leg's angular velocity lies in the span
of a_k and its y axis); |u2| < 90° (the leg never lies along a_k, the U joint's own
singularity).

The batch forms work on blocks of `_BLOCK` samples in explicit component arithmetic; the
same term functions serve the plain-float streaming forms (`forward_nr_float`,
`forward_orientation_float`), tested equal to the batch forms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from hil.core.kinematics import register_kind
from hil.core.kinematics.interface import (
    GeometryByValue,
    DK_AMBIGUOUS,
    DK_INCONSISTENT,
    DK_INVALID_INPUT,
    DK_NOT_CONVERGED,
    DK_SINGULAR,
    SPATIAL_POSE,
    Actuator,
    Body,
    BodyMotion,
    ForwardResult,
    ForwardSample,
    InverseResult,
    pose_from_edge,
    rotation_rpy,
    wrap_angle,
)

N_LEGS = 6
DEFAULT_TOL_MM = 1e-6
_BLOCK = 4096  # samples per block: the component temporaries stay in cache
_IK_BLOCK = 1024  # samples per block of `inverse`: its (legs, samples) temporaries stay in L2
_SMALL_BLOCK = 64  # up to this many samples (the emulator's blocks) numpy's per-call set-up dominates
_PIVOT_LIMIT = 1e-10  # smallest / largest pivot of the length-scaled Newton system
_RANK_LIMIT = 1e-10  # normalised determinant of the leg-line system (orientation DK)
_SECULAR_STEPS = 12


class _FloatOps:
    cos, sin, sqrt, atan2, copysign = math.cos, math.sin, math.sqrt, math.atan2, math.copysign

    @staticmethod
    def where(c, a, b):
        return a if c else b

    @staticmethod
    def maximum(a, b):
        return a if a > b else b

    @staticmethod
    def minimum(a, b):
        return a if a < b else b


class _ArrayOps:
    cos, sin, sqrt, atan2, copysign = np.cos, np.sin, np.sqrt, np.arctan2, np.copysign
    where, maximum, minimum = np.where, np.maximum, np.minimum


def _rpy_terms(roll, pitch, yaw, ops):
    """R = Rz(yaw)·Ry(pitch)·Rx(roll) as nine components (row-major), floats or arrays;
    tested equal to `interface.rotation_rpy`, the convention's reference."""
    cr, sr, cp, sp, cy, sy = ops.cos(roll), ops.sin(roll), ops.cos(pitch), ops.sin(pitch), ops.cos(yaw), ops.sin(yaw)
    return (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
            sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
            -sp, cp * sr, cp * cr)


def _geometry_problem(base, platform, axes):
    """(key, problem) for geometry no pose can use, else None."""
    for key, pts in (("base_joints_mm", base), ("platform_joints_mm", platform)):
        scale = max(float(np.abs(pts).max()), 1e-300)
        for i in range(N_LEGS):
            for j in range(i + 1, N_LEGS):
                if np.linalg.norm(pts[i] - pts[j]) < 1e-6 * scale:
                    return key, f"joints {i + 1} and {j + 1} coincide"
        sv = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
        if sv[1] < 1e-6 * sv[0]:
            return key, "all six joints are collinear (degenerate: the platform could spin about that line)"
    for k in range(N_LEGS):
        if axes is None:
            if math.hypot(base[k, 0], base[k, 1]) < 1e-9 * max(float(np.abs(base).max()), 1e-300):
                return "u_axis", f"leg {k + 1}: the base joint is on the z axis, so it has no tangent; give u_axis"
            continue
        n = float(np.linalg.norm(axes[k]))
        if not n > 0:
            return "u_axis", f"leg {k + 1}: the axis is the zero vector"
        if abs(axes[k, 2]) / n > 1 - 1e-9:
            return "u_axis", f"leg {k + 1}: a vertical first axis leaves the leg's zero direction undefined"
    return None


@register_kind
@dataclass(frozen=True, eq=False)
class Stewart6UPS(GeometryByValue):
    """Geometry of a 6-UPS: `base_joints_mm` (6, 3) in the base frame, `platform_joints_mm`
    (6, 3) in the platform frame, `u_axes` (6, 3) the U joints' first axes (None: tangential)."""

    base_joints_mm: np.ndarray
    platform_joints_mm: np.ndarray
    u_axes: np.ndarray | None = None

    kind: ClassVar[str] = "6ups"
    planar: ClassVar[bool] = False
    pose_coordinates: ClassVar[tuple] = SPATIAL_POSE
    bodies: ClassVar[tuple] = tuple(Body(f"leg{k + 1}", "leg", ("u1", "u2"), k) for k in range(N_LEGS)) + (
        Body("platform", "platform", ("roll", "pitch")),
    )
    actuators: ClassVar[tuple] = tuple(Actuator(f"L{k + 1}", "prismatic") for k in range(N_LEGS))
    # Names of the pre-interface registry (hil.core.kinematics' docstring).
    pose_names: ClassVar[tuple] = tuple(c.edge_name for c in SPATIAL_POSE)
    body_names: ClassVar[tuple] = tuple(b.name for b in bodies)
    n_actuators: ClassVar[int] = N_LEGS
    capabilities: ClassVar[frozenset] = frozenset({"forward_orientation"})
    estimator_defaults_origin: ClassVar[str] = "the 6ups kind's documented choices, Stewart6UPS.estimator_defaults"

    @classmethod
    def estimator_defaults(cls, workspace: dict | None = None) -> dict:
        """Documented choices, not from a paper (tune them with ``hil tune``): tau = 0.93 and
        Q = diag(0.001, 0.005) for every body, R = 1.5 deg² for every body (the planar paper's
        platform value); leg sets [1, 3, 5] and all six legs; NR from the centre of the rig's
        [workspace], else x = y = 0, z = 200 mm, level."""
        n, names = len(cls.bodies), [c.edge_name for c in cls.pose_coordinates]
        if workspace and all(k in workspace for k in names):
            guess = tuple(float(sum(workspace[k]) / 2) for k in names)
        else:
            guess = tuple(200.0 if k == "z_mm" else 0.0 for k in names)
        return dict(tau=(0.93,) * n, kalman_q=((0.001, 0.005),) * n, kalman_r=(1.5,) * n,
                    lls_leg_sets=(tuple(range(1, N_LEGS + 1, 2)), tuple(range(1, N_LEGS + 1))),
                    nr_initial_guess=guess)
    dof: ClassVar[int] = 6

    _floats: tuple = field(init=False, repr=False, compare=False)
    _frames: np.ndarray = field(init=False, repr=False, compare=False)
    _char_mm: float = field(init=False, repr=False, compare=False)
    # per-geometry constants of the component forms: each (6,) over the legs, contiguous
    _frame_columns: tuple = field(init=False, repr=False, compare=False)
    # `inverse`'s constants over (legs, 1): the platform joints' and base joints' components, the axes'
    _ik_columns: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        b = np.array(self.base_joints_mm, dtype=float)
        p = np.array(self.platform_joints_mm, dtype=float)
        a = None if self.u_axes is None else np.array(self.u_axes, dtype=float)
        for name, arr in (("base_joints_mm", b), ("platform_joints_mm", p), ("u_axes", a)):
            if arr is not None and (arr.shape != (N_LEGS, 3) or not np.all(np.isfinite(arr))):
                raise ValueError(f"6ups: {name} must be 6×3 finite numbers, got shape {arr.shape}")
        problem = _geometry_problem(b, p, a)
        if problem:
            raise ValueError(f"6ups: {problem[0]}: {problem[1]}")
        if a is None:
            a = np.column_stack([-b[:, 1], b[:, 0], np.zeros(N_LEGS)])
        a = a / np.linalg.norm(a, axis=1, keepdims=True)
        x0 = np.array([0.0, 0.0, 1.0]) - a[:, 2:3] * a
        x0 /= np.linalg.norm(x0, axis=1, keepdims=True)
        frames = np.stack([x0, np.cross(a, x0), a], axis=-1)  # (6, 3, 3): columns x0, y0, a
        for arr in (b, p, a, frames):
            arr.setflags(write=False)
        object.__setattr__(self, "base_joints_mm", b)
        object.__setattr__(self, "platform_joints_mm", p)
        object.__setattr__(self, "u_axes", a)
        object.__setattr__(self, "_frames", frames)
        object.__setattr__(self, "_ik_columns", tuple(tuple(np.ascontiguousarray(v[:, i, None]) for i in range(3))
                                                      for v in (p, b, a)))
        # R0_k[i, j] at index 3 j + i: column j of every leg's zero frame, component by component
        object.__setattr__(self, "_frame_columns", tuple(np.ascontiguousarray(frames[:, i, j])
                                                         for j in range(3) for i in range(3)))
        # The length that makes the Jacobian's angular columns comparable with its
        # translational ones: the platform's RMS joint radius.
        object.__setattr__(self, "_char_mm", float(np.sqrt(np.mean(np.sum(p * p, axis=1)))))
        object.__setattr__(self, "_floats", (
            tuple(tuple(map(float, r)) for r in b), tuple(tuple(map(float, r)) for r in p),
            tuple(tuple(map(float, f.ravel())) for f in frames),
        ))

    @classmethod
    def from_table(cls, reader) -> "Stewart6UPS":
        b = reader.matrix("base_joints_mm", (N_LEGS, 3), limit_abs=1e5)
        p = reader.matrix("platform_joints_mm", (N_LEGS, 3), limit_abs=1e5)
        a = reader.matrix("u_axis", (N_LEGS, 3), required=False, limit_abs=1e5)
        problem = _geometry_problem(b, p, a)
        if problem:
            reader.fail(*problem)
        return cls(b, p, a)

    @staticmethod
    def check_rig(rig, reader) -> None:
        """The workspace centre must be reachable with the actuators (catches m vs mm)."""
        ws = getattr(rig, "workspace", None)
        names = Stewart6UPS.pose_names
        if not ws or not all(n in ws for n in names):
            return
        centre = pose_from_edge(rig.mechanism, [sum(ws[n]) / 2 for n in names])
        lengths = rig.mechanism.lengths(centre)
        lim = rig.length_limits_mm()
        for k in range(N_LEGS):
            if not lim[k, 0] <= lengths[k] <= lim[k, 1]:
                reader.fail("workspace", f"its centre needs {rig.actuators[k].name} at {lengths[k]:.1f} mm, outside "
                            f"the actuator range [{lim[k, 0]:g}, {lim[k, 1]:g}] mm (geometry, workspace and actuators in mm?)")

    @classmethod
    def semi_regular(cls, base_radius_mm=150.0, platform_radius_mm=100.0, base_gap_deg=30.0,
                              platform_gap_deg=30.0) -> "Stewart6UPS":
        """The classic semi-regular hexagons: base joint pairs `base_gap_deg` apart around 0°,
        120°, 240°; platform pairs around 60°, 180°, 300°; leg k from a base pair to the
        neighbouring platform pair (the legs lean alternately)."""
        tb, tp = [], []
        for k in range(3):
            c = 120.0 * k
            tb += [c - base_gap_deg / 2, c + base_gap_deg / 2]
            tp += [c - 60.0 + platform_gap_deg / 2, c + 60.0 - platform_gap_deg / 2]
        tb, tp = np.radians(tb), np.radians(tp)
        b = np.column_stack([base_radius_mm * np.cos(tb), base_radius_mm * np.sin(tb), np.zeros(6)])
        p = np.column_stack([platform_radius_mm * np.cos(tp), platform_radius_mm * np.sin(tp), np.zeros(6)])
        return cls(b, p)

    # --- inverse kinematics ----------------------------------------------------------------

    def _legs_block(self, pose):
        """Components of d_k (m, 6) each, R p_k and R for a block of poses (m, 6)."""
        R = _rpy_terms(pose[:, 3], pose[:, 4], pose[:, 5], _ArrayOps)
        R = [c[:, None] for c in R]
        p, b = self.platform_joints_mm, self.base_joints_mm
        rp = [R[3 * i] * p[:, 0] + R[3 * i + 1] * p[:, 1] + R[3 * i + 2] * p[:, 2] for i in range(3)]
        d = [pose[:, i, None] + rp[i] - b[:, i] for i in range(3)]
        return d, rp, R

    def lengths(self, pose) -> np.ndarray:
        """Leg lengths |t + R p_k − b_k| (..., 6), mm: the fast part of `inverse`."""
        pose = _poses(pose)
        flat = pose.reshape(-1, 6)
        out = np.empty((len(flat), N_LEGS))
        for i in range(0, len(flat), _BLOCK):
            d, _, _ = self._legs_block(flat[i:i + _BLOCK])
            np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2], out=out[i:i + _BLOCK])
        return out.reshape(pose.shape[:-1] + (N_LEGS,))

    def lengths_float(self, pose) -> tuple:
        """`lengths` for one pose in plain floats (streaming), the same arithmetic."""
        x, y, z, roll, pitch, yaw = (float(v) for v in pose)
        R = _rpy_terms(roll, pitch, yaw, _FloatOps)
        out = []
        for (bx, by, bz), (px, py, pz) in zip(*self._floats[:2]):
            d0 = x + (R[0] * px + R[1] * py + R[2] * pz) - bx
            d1 = y + (R[3] * px + R[4] * py + R[5] * pz) - by
            d2 = z + (R[6] * px + R[7] * py + R[8] * pz) - bz
            out.append(math.sqrt(d0 * d0 + d1 * d1 + d2 * d2))
        return tuple(out)

    def inverse(self, pose) -> InverseResult:
        """Lengths (..., 6) mm, rotations (..., 7, 3, 3) of leg1..leg6 and the platform, the
        platform joints in the base frame (..., 6, 3) and `reachable` (finite, positive
        lengths, no leg along its U joint's first axis).

        Component arithmetic over (legs, samples) arrays, so every numpy call runs along the
        samples: each component is computed once into a (63, m) block laid out as a sample's
        63 rotation entries, which one transposed copy writes out (tests/kinematics check it
        bit-equal to the same expressions evaluated pose by pose)."""
        pose = _poses(pose)
        flat = pose.reshape(-1, 6)
        n = len(flat)
        lengths = np.empty((n, N_LEGS))
        rot = np.empty((n, N_LEGS + 1, 3, 3))
        joints = np.empty((n, N_LEGS, 3))
        reach = np.empty(n, dtype=bool)
        block = min(n, _IK_BLOCK)
        work = np.empty((9 * (N_LEGS + 1), block))  # a sample's rotation entries, in rot's order
        work_j = np.empty((3 * N_LEGS, block))  # a sample's joint coordinates, in joints' order
        columns = self._ik_columns
        if block > _SMALL_BLOCK:
            # numpy's inner loop along the samples is about twice as fast when neither operand
            # repeats along it: the per-leg constants, laid out over the block once per call
            columns = [[np.repeat(c, block, axis=1) for c in v] for v in columns]
        with np.errstate(invalid="ignore", divide="ignore"):
            for i in range(0, n, _IK_BLOCK):
                blk = slice(i, i + _IK_BLOCK)
                q = flat[blk].T
                m = q.shape[1]
                if m < block:  # the last block of a long batch
                    columns = [[c[:, :m] for c in v] for v in columns]
                (p0, p1, p2), bc, (a0, a1, a2) = columns
                w = work[:, :m]
                R = w[9 * N_LEGS:]
                R[...] = _rpy_terms(q[3], q[4], q[5], _ArrayOps)
                # d_k = t + R p_k − b_k, component i over (legs, samples)
                d = []
                for c in range(3):
                    rp = R[3 * c, None] * p0
                    rp += R[3 * c + 1, None] * p1
                    rp += R[3 * c + 2, None] * p2
                    dc = q[c, None] + rp
                    dc -= bc[c]
                    d.append(dc)
                L = d[0] * d[0]
                L += d[1] * d[1]
                L += d[2] * d[2]
                np.sqrt(L, out=L)
                axes = w[:9 * N_LEGS].reshape(N_LEGS, 3, 3, m)  # (leg, row, column, sample)
                x = [np.divide(d[c], L, out=axes[:, c, 0]) for c in range(3)]
                # The leg's y axis is the U joint's second axis: a_k × x normalised.
                y = [axes[:, c, 1] for c in range(3)]
                for c, (u, xv, v, xu) in enumerate(((a1, x[2], a2, x[1]), (a2, x[0], a0, x[2]),
                                                    (a0, x[1], a1, x[0]))):
                    np.multiply(u, xv, out=y[c])
                    y[c] -= v * xu
                ny = y[0] * y[0]
                ny += y[1] * y[1]
                ny += y[2] * y[2]
                np.sqrt(ny, out=ny)
                for c in range(3):
                    y[c] /= ny
                for c, (xu, yv, xv, yu) in enumerate(((x[1], y[2], x[2], y[1]), (x[2], y[0], x[0], y[2]),
                                                      (x[0], y[1], x[1], y[0]))):
                    z = np.multiply(xu, yv, out=axes[:, c, 2])
                    z -= xv * yu
                rot[blk].reshape(m, 9 * (N_LEGS + 1))[...] = w.T
                lengths[blk] = L.T
                wj = work_j[:, :m].reshape(N_LEGS, 3, m)
                for c in range(3):
                    np.add(d[c], bc[c], out=wj[:, c])
                joints[blk].reshape(m, 3 * N_LEGS)[...] = work_j[:, :m].T
                ok = (L > 0) & (ny > 1e-9)
                reach[blk] = ok[0] & ok[1] & ok[2] & ok[3] & ok[4] & ok[5]
        shape = pose.shape[:-1]
        return InverseResult(lengths.reshape(shape + (N_LEGS,)), rot.reshape(shape + (N_LEGS + 1, 3, 3)),
                             joints.reshape(shape + (N_LEGS, 3)), reach.reshape(shape))

    def body_angles(self, pose) -> np.ndarray:
        """(u1, u2) of each leg, then the platform's (roll, pitch): (..., 14) rad;
        `body_angles_reference` from the leg vectors alone (no rotations built; tested equal)."""
        pose = _poses(pose)
        flat = pose.reshape(-1, 6)
        out = np.empty((len(flat), 2 * N_LEGS + 2))
        f = self._frame_columns
        with np.errstate(invalid="ignore", divide="ignore"):
            for i in range(0, len(flat), _BLOCK):
                d, _, _ = self._legs_block(flat[i:i + _BLOCK])
                L = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
                x = [c / L for c in d]
                # the leg direction in R0_k: R0_kᵀ x, f[3 j + i] = R0_k[i, j] over the legs
                xr = [f[3 * j] * x[0] + f[3 * j + 1] * x[1] + f[3 * j + 2] * x[2] for j in range(3)]
                o = out[i:i + _BLOCK]
                o[:, 0:2 * N_LEGS:2] = np.arctan2(xr[1], xr[0])
                o[:, 1:2 * N_LEGS:2] = np.arctan2(-xr[2], np.hypot(xr[0], xr[1]))
        out[:, 2 * N_LEGS:] = wrap_angle(flat[:, 3:5])
        return out.reshape(pose.shape[:-1] + (2 * N_LEGS + 2,))

    def body_angles_reference(self, pose) -> np.ndarray:
        """(u1, u2) of each leg, then the platform's (roll, pitch): (..., 14) rad."""
        pose = _poses(pose)
        rot = self.inverse(pose).rotations
        xr = np.einsum("kji,...kj->...ki", self._frames, rot[..., :N_LEGS, :, 0])  # leg direction in R0_k
        u1 = np.arctan2(xr[..., 1], xr[..., 0])
        u2 = np.arctan2(-xr[..., 2], np.hypot(xr[..., 0], xr[..., 1]))
        legs = np.stack([u1, u2], axis=-1).reshape(pose.shape[:-1] + (2 * N_LEGS,))
        return np.concatenate([legs, wrap_angle(pose[..., 3:5])], axis=-1)

    def leg_directions(self, leg_angles) -> np.ndarray:
        """Unit leg directions (..., 6, 3) in the base frame from (u1, u2) per leg (..., 12)."""
        u = np.asarray(leg_angles, dtype=float).reshape(np.shape(leg_angles)[:-1] + (N_LEGS, 2))
        c2 = np.cos(u[..., 1])
        local = np.stack([np.cos(u[..., 0]) * c2, np.sin(u[..., 0]) * c2, -np.sin(u[..., 1])], axis=-1)
        return np.einsum("kij,...kj->...ki", self._frames, local)

    # --- velocities and accelerations --------------------------------------------------------

    def body_motion(self, pose, pose_dot, pose_ddot) -> BodyMotion:
        """Rotations, angular velocities and accelerations (base frame) of the six legs and
        the platform from the pose and its first two time derivatives: the equations of
        `body_motion_reference` in component arithmetic over (samples, legs) arrays (a block
        of a few samples costs a few hundred small array operations instead of fourteen
        `np.cross` calls with their axis handling; tested equal to the reference)."""
        pose, pd, pdd = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (pose, pose_dot, pose_ddot)))
        shape = pose.shape[:-1]
        pose, pd, pdd = (v.reshape(-1, 6) for v in (pose, pd, pdd))
        inv = self.inverse(pose)
        rot = inv.rotations
        R = rot[:, N_LEGS]
        ux0, ux1, ux2 = R[:, 0, 0], R[:, 1, 0], R[:, 2, 0]
        uy0, uy1 = -np.sin(pose[:, 5]), np.cos(pose[:, 5])
        r0, r1, r2 = pd[:, 3], pd[:, 4], pd[:, 5]
        c0, c1, c2 = pdd[:, 3], pdd[:, 4], pdd[:, 5]
        w0, w1, w2 = r0 * ux0 + r1 * uy0, r0 * ux1 + r1 * uy1, r0 * ux2 + r2
        v0, v1 = r1 * uy0, r1 * uy1  # (v0, v1, r2): the rate about u_y and e_z, which turns u_x
        uxd = (v1 * ux2 - r2 * ux1, r2 * ux0 - v0 * ux2, v0 * ux1 - v1 * ux0)
        uyd0, uyd1 = -(r2 * uy1), r2 * uy0  # (e_z yaw') × u_y
        a0 = c0 * ux0 + c1 * uy0 + r0 * uxd[0] + r1 * uyd0
        a1 = c0 * ux1 + c1 * uy1 + r0 * uxd[1] + r1 * uyd1
        a2 = c0 * ux2 + c2 + r0 * uxd[2]
        wp = (w0[:, None], w1[:, None], w2[:, None])
        ap = (a0[:, None], a1[:, None], a2[:, None])
        J = inv.platform_joints_mm
        b, ax = self.base_joints_mm, self.u_axes
        rp = [J[:, :, i] - pose[:, i, None] for i in range(3)]
        d = [J[:, :, i] - b[:, i] for i in range(3)]
        wr = _cross3(wp, rp)
        dd = [pd[:, i, None] + wr[i] for i in range(3)]
        ar, wwr = _cross3(ap, rp), _cross3(wp, wr)
        ddd = [pdd[:, i, None] + ar[i] + wwr[i] for i in range(3)]
        rho2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        rho = np.sqrt(rho2)
        dh = [c / rho for c in d]
        ddx = _cross3(d, dd)
        w_perp = [c / rho2 for c in ddx]
        d_dd = d[0] * dd[0] + d[1] * dd[1] + d[2] * dd[2]
        rho4 = rho2 * rho2
        w_perp_dot = [c / rho2 - 2 * e * d_dd / rho4 for c, e in zip(_cross3(d, ddd), ddx)]
        y = [rot[:, :N_LEGS, i, 1] for i in range(3)]
        a = [ax[:, i] for i in range(3)]
        nv = _cross3(a, y)
        dn = dh[0] * nv[0] + dh[1] * nv[1] + dh[2] * nv[2]
        sigma = -(w_perp[0] * nv[0] + w_perp[1] * nv[1] + w_perp[2] * nv[2]) / dn
        w_leg = [w_perp[i] + sigma * dh[i] for i in range(3)]
        dh_dot = _cross3(w_leg, dh)
        n_dot = _cross3(a, _cross3(w_leg, y))
        sigma_dot = (-(w_leg[0] * n_dot[0] + w_leg[1] * n_dot[1] + w_leg[2] * n_dot[2])
                     - (w_perp_dot[0] * nv[0] + w_perp_dot[1] * nv[1] + w_perp_dot[2] * nv[2])
                     - sigma * (dh_dot[0] * nv[0] + dh_dot[1] * nv[1] + dh_dot[2] * nv[2])) / dn
        n = len(pose)
        omega, alpha = np.empty((n, N_LEGS + 1, 3)), np.empty((n, N_LEGS + 1, 3))
        for i in range(3):
            omega[:, :N_LEGS, i] = w_leg[i]
            alpha[:, :N_LEGS, i] = w_perp_dot[i] + sigma * dh_dot[i] + sigma_dot * dh[i]
        omega[:, N_LEGS] = np.column_stack([w0, w1, w2])
        alpha[:, N_LEGS] = np.column_stack([a0, a1, a2])
        return BodyMotion(rot.reshape(shape + (N_LEGS + 1, 3, 3)), omega.reshape(shape + (N_LEGS + 1, 3)),
                          alpha.reshape(shape + (N_LEGS + 1, 3)))

    def body_motion_reference(self, pose, pose_dot, pose_ddot) -> BodyMotion:
        """Rotations, angular velocities and accelerations (base frame) of the six legs and
        the platform from the pose and its first two time derivatives (the readable form;
        `body_motion` is its component form).

        Platform: ω = roll' u_x + pitch' u_y + yaw' e_z with u_x = R e_x, u_y = Rz(yaw) e_y.
        Leg: its direction turns at ω⊥ = (d × d')/|d|²; the U joint adds the spin σ d̂ that
        keeps ω in the span of a_k and the leg's y axis y_k, i.e. ω·n = 0 with n = a_k × y_k:
        σ = −(ω⊥·n)/(d̂·n). Differentiating, α = ω⊥' + σ d̂' + σ' d̂ with α·n = −ω·n' and
        n' = a_k × (ω × y_k) (y_k is fixed on the leg)."""
        pose, pd, pdd = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (pose, pose_dot, pose_ddot)))
        inv = self.inverse(pose)
        R = inv.rotations[..., N_LEGS, :, :]
        ux = R[..., :, 0]
        cy, sy = np.cos(pose[..., 5]), np.sin(pose[..., 5])
        uy = np.stack([-sy, cy, np.zeros_like(cy)], axis=-1)
        ez = np.broadcast_to(np.array([0.0, 0.0, 1.0]), ux.shape)
        rates = pd[..., 3:, None]
        w_p = rates[..., 0, :] * ux + rates[..., 1, :] * uy + rates[..., 2, :] * ez
        ux_dot = np.cross(rates[..., 1, :] * uy + rates[..., 2, :] * ez, ux)
        uy_dot = np.cross(rates[..., 2, :] * ez, uy)
        acc = pdd[..., 3:, None]
        a_p = (acc[..., 0, :] * ux + acc[..., 1, :] * uy + acc[..., 2, :] * ez
               + rates[..., 0, :] * ux_dot + rates[..., 1, :] * uy_dot)
        rp = inv.platform_joints_mm - pose[..., None, :3]
        d = inv.platform_joints_mm - self.base_joints_mm
        wp, ap = w_p[..., None, :], a_p[..., None, :]
        dd = pd[..., None, :3] + np.cross(wp, rp)
        ddd = pdd[..., None, :3] + np.cross(ap, rp) + np.cross(wp, np.cross(wp, rp))
        rho2 = np.sum(d * d, axis=-1, keepdims=True)
        dh = d / np.sqrt(rho2)
        w_perp = np.cross(d, dd) / rho2
        w_perp_dot = np.cross(d, ddd) / rho2 - 2 * np.cross(d, dd) * np.sum(d * dd, axis=-1, keepdims=True) / rho2**2
        y = inv.rotations[..., :N_LEGS, :, 1]
        nvec = np.cross(self.u_axes, y)
        dn = np.sum(dh * nvec, axis=-1, keepdims=True)
        sigma = -np.sum(w_perp * nvec, axis=-1, keepdims=True) / dn
        w_leg = w_perp + sigma * dh
        dh_dot = np.cross(w_leg, dh)
        n_dot = np.cross(self.u_axes, np.cross(w_leg, y))
        sigma_dot = (-np.sum(w_leg * n_dot, axis=-1, keepdims=True) - np.sum(w_perp_dot * nvec, axis=-1, keepdims=True)
                     - sigma * np.sum(dh_dot * nvec, axis=-1, keepdims=True)) / dn
        a_leg = w_perp_dot + sigma * dh_dot + sigma_dot * dh
        return BodyMotion(inv.rotations, np.concatenate([w_leg, wp], axis=-2), np.concatenate([a_leg, ap], axis=-2))

    def point_motion(self, pose, pose_dot, pose_ddot, body: int, point_body_mm):
        """Position, velocity and acceleration (mm, mm/s, mm/s², base frame) of a point fixed
        on body `body` (0..5 legs, whose frames sit at their base joints; 6 the platform)."""
        k = int(body)
        if not 0 <= k <= N_LEGS:
            raise ValueError(f"body index {body} not in 0..{N_LEGS}")
        pose, pd, pdd = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (pose, pose_dot, pose_ddot)))
        m = self.body_motion(pose, pd, pdd)
        R, w, a = m.rotations[..., k, :, :], m.angular_velocity[..., k, :], m.angular_acceleration[..., k, :]
        r = np.einsum("...ij,...j->...i", R, np.asarray(point_body_mm, dtype=float))
        if k == N_LEGS:
            o, ov, oa = pose[..., :3], pd[..., :3], pdd[..., :3]
        else:
            o, ov, oa = self.base_joints_mm[k], 0.0, 0.0
        wr = np.cross(w, r)
        return o + r, ov + wr, oa + np.cross(a, r) + np.cross(w, wr)

    # --- Jacobian and singularity ----------------------------------------------------------

    def _twist_jacobian(self, pose):
        """Rows [n_k, (R p_k) × n_k]: d length / d(t, ω), ω the platform's angular velocity."""
        inv = self.inverse(pose)
        rp = inv.platform_joints_mm - np.asarray(pose, dtype=float)[..., None, :3]
        n = (inv.platform_joints_mm - self.base_joints_mm) / inv.actuators[..., None]
        return np.concatenate([n, np.cross(rp, n)], axis=-1), inv

    def jacobian(self, pose) -> np.ndarray:
        """d lengths / d(x, y, z, roll, pitch, yaw) (..., 6, 6): `jacobian_reference` in
        component arithmetic from the legs' vectors (no rotations built; tested equal)."""
        pose = _poses(pose)
        flat = pose.reshape(-1, 6)
        out = np.empty((len(flat), N_LEGS, 6))
        for i in range(0, len(flat), _BLOCK):
            blk = flat[i:i + _BLOCK]
            d, rp, R = self._legs_block(blk)
            L = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            n = [c / L for c in d]
            m = _cross3(rp, n)
            o = out[i:i + _BLOCK]
            o[..., 0], o[..., 1], o[..., 2] = n
            o[..., 3] = m[0] * R[0] + m[1] * R[3] + m[2] * R[6]
            o[..., 4] = m[0] * -np.sin(blk[:, 5, None]) + m[1] * np.cos(blk[:, 5, None])
            o[..., 5] = m[2]
        return out.reshape(pose.shape[:-1] + (N_LEGS, 6))

    def jacobian_reference(self, pose) -> np.ndarray:
        """d lengths / d(x, y, z, roll, pitch, yaw) (..., 6, 6): the twist rows times
        E = [u_x, u_y, e_z] (ω = E · (roll', pitch', yaw'))."""
        pose = _poses(pose)
        jt, inv = self._twist_jacobian(pose)
        R = inv.rotations[..., N_LEGS, :, :]
        cy, sy = np.cos(pose[..., 5]), np.sin(pose[..., 5])
        E = np.stack([R[..., :, 0], np.stack([-sy, cy, np.zeros_like(cy)], -1),
                      np.broadcast_to([0.0, 0.0, 1.0], R.shape[:-1])], axis=-1)
        return np.concatenate([jt[..., :3], np.einsum("...ki,...ij->...kj", jt[..., 3:], E)], axis=-1)

    def singularity(self, pose) -> np.ndarray:
        """σ_min/σ_max of the twist Jacobian with its angular columns divided by the
        platform's RMS joint radius, in [0, 1] (0: singular); NaN for a non-finite pose.
        The twist form keeps the Euler angles' own singularity (pitch ±90°) out."""
        pose = _poses(pose)
        out = np.full(pose.shape[:-1], np.nan)
        ok = np.all(np.isfinite(pose), axis=-1)
        if ok.any():
            jt, _ = self._twist_jacobian(pose[ok])
            jt[..., 3:] /= self._char_mm
            sv = np.linalg.svd(jt, compute_uv=False)
            out[ok] = sv[..., -1] / sv[..., 0]
        return out

    # --- direct kinematics -----------------------------------------------------------------

    def forward_nr(self, actuators, guess, iterations: int = 3, tol_mm: float = DEFAULT_TOL_MM) -> ForwardResult:
        """Newton-Raphson on the six lengths from `guess` (..., 6): F_k = (|d_k|² − L_k²)/2,
        stopped when every length error is below `tol_mm` or after `iterations` steps.
        Status: DK_INVALID_INPUT (NaN, non-positive length, NaN guess; pose NaN, no step
        taken), DK_SINGULAR (a pivot below 1e-10 of the largest in the length-scaled system;
        pose NaN), DK_NOT_CONVERGED (the last iterate is kept with its residual)."""
        L = np.asarray(actuators, dtype=float)
        g = np.asarray(guess, dtype=float)
        shape = np.broadcast_shapes(L.shape[:-1], g.shape[:-1])
        L = np.broadcast_to(L, shape + (N_LEGS,)).reshape(-1, N_LEGS)
        g = np.broadcast_to(g, shape + (6,)).reshape(-1, 6)
        n = len(L)
        pose, res = np.empty((n, 6)), np.empty(n)
        status, steps = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
        with np.errstate(all="ignore"):
            for i in range(0, n, _BLOCK):
                b = slice(i, i + _BLOCK)
                pose[b], res[b], status[b], steps[b] = _nr_block(self, L[b], g[b], int(iterations), tol_mm)
        return ForwardResult(pose.reshape(shape + (6,)), res.reshape(shape), status.reshape(shape), steps.reshape(shape))

    def forward_nr_float(self, lengths, guess, iterations: int = 3, tol_mm: float = DEFAULT_TOL_MM) -> ForwardSample:
        """`forward_nr` for one sample in plain floats (streaming): the interface's
        `ForwardSample`, the same terms and stopping rule as the batch form."""
        rho = tuple(float(v) for v in lengths)
        q = [float(v) for v in guess]
        if len(rho) != N_LEGS or len(q) != 6:
            raise ValueError("6ups forward_nr_float: 6 lengths and a 6-coordinate guess")
        if not (all(r > 0 for r in rho) and all(math.isfinite(r) for r in rho + tuple(q))):
            return ForwardSample((math.nan,) * 6, math.nan, DK_INVALID_INPUT, 0)
        steps = 0
        while True:
            rows, fs, err = _nr_system_float(self._floats, q, rho, self._char_mm)
            if err < tol_mm:
                status = 0
                break
            if steps >= iterations or not err == err:
                status = DK_NOT_CONVERGED
                break
            try:
                delta, rc = _solve6_float(rows, fs)
            except ZeroDivisionError:
                delta, rc = None, 0.0
            if not rc > _PIVOT_LIMIT:
                return ForwardSample((math.nan,) * 6, err, DK_SINGULAR, steps)
            q = [q[j] - delta[j] / (self._char_mm if j >= 3 else 1.0) for j in range(6)]
            steps += 1
        if not all(math.isfinite(v) for v in q):
            return ForwardSample((math.nan,) * 6, math.nan, DK_NOT_CONVERGED, steps)
        return ForwardSample(tuple(q[:3]) + tuple(float(wrap_angle(v)) for v in q[3:]), err, status, steps)

    def forward_all(self, actuators) -> ForwardResult:
        raise NotImplementedError("6ups: every assembly mode (`hil kin fk --method all`) is issue 11; "
                                  "use --method nr or the orientation-based direct kinematics")

    def forward_orientation(self, angles, legs=None, *, yaw_guess=0.0, inconsistent_mm: float = 20.0,
                            ambiguity_mm: float = 5.0, length_limits_mm=None) -> ForwardResult:
        """The pose from the legs' U-joint angles and the platform's roll and pitch (..., 14),
        in `body_angles` order, fusing the legs in `legs` (≥ 2, default all six).

        For known roll and pitch, R p_k = Rz(yaw) q_k with q_k = Ry(pitch) Rx(roll) p_k, and
        [r_k]× (t + R p_k − b_k) = 0 is linear in (t, cos yaw, sin yaw). Its least squares is
        Σ_k |P_k (t + R p_k − b_k)|², P_k = I − r_k r_kᵀ: the squared distances of the platform
        joints from their measured leg lines. Eliminating t leaves a quadratic form in
        w = (cos yaw, sin yaw), minimised on the unit circle exactly (its secular equation,
        solved by monotone Newton steps); t follows.

        Two branches: where the form has a second local minimum on the circle (always with two
        legs; over the whole workspace for alternate legs 1, 3, 5 or 2, 4, 6 of a semi-regular
        hexapod, whose second pose sits some 60-380 mm higher, turned 20-60°), and its sum of
        squared distances is within `ambiguity_mm`² per leg of the best, the data do not tell
        the two apart: the pose whose yaw is nearest `yaw_guess` (rad, scalar or (...); the
        streaming warm start) is returned, flagged DK_AMBIGUOUS. With `length_limits_mm`
        ((6, 2) or (2,) mm, the actuators' range) a branch with a leg outside the range does
        not fit: if only the other is reachable, that one is the pose (not flagged).

        Status: DK_INVALID_INPUT (NaN; pose NaN), DK_SINGULAR (all leg lines parallel, or the
        yaw does not enter; pose NaN), DK_INCONSISTENT (a joint farther than `inconsistent_mm`
        from its leg line, or behind its base joint), DK_AMBIGUOUS (above). Residual: the
        largest joint-to-line distance, mm."""
        legs = _leg_subset(legs)
        limits = _limits(length_limits_mm)
        a = np.asarray(angles, dtype=float)
        if a.shape[-1] != 2 * N_LEGS + 2:
            raise ValueError(f"6ups forward_orientation: angles must have 14 entries, got {a.shape[-1]}")
        shape = np.broadcast_shapes(a.shape[:-1], np.shape(yaw_guess))
        a = np.broadcast_to(a, shape + (14,)).reshape(-1, 14)
        yg = np.broadcast_to(np.asarray(yaw_guess, dtype=float), shape).reshape(-1)
        n = len(a)
        pose, res, status = np.empty((n, 6)), np.empty(n), np.empty(n, dtype=np.int64)
        with np.errstate(all="ignore"):
            for i in range(0, n, _BLOCK):
                b = slice(i, i + _BLOCK)
                cols = [a[b, j] for j in range(14)]
                p, r, s = _orientation_terms(self._floats, cols, legs, yg[b], inconsistent_mm, ambiguity_mm, limits,
                                             _ArrayOps)
                pose[b] = np.column_stack(p)
                res[b], status[b] = r, s
        return ForwardResult(pose.reshape(shape + (6,)), res.reshape(shape), status.reshape(shape),
                             np.zeros(shape, dtype=np.int64))

    def forward_orientation_float(self, angles, legs=None, *, yaw_guess=0.0, inconsistent_mm: float = 20.0,
                                  ambiguity_mm: float = 5.0, length_limits_mm=None):
        """`forward_orientation` for one sample in plain floats (streaming):
        (pose tuple, residual_mm, status)."""
        cols = [float(v) for v in angles]
        if len(cols) != 14:
            raise ValueError(f"6ups forward_orientation_float: 14 angles, got {len(cols)}")
        p, r, s = _orientation_terms(self._floats, cols, _leg_subset(legs), float(yaw_guess), inconsistent_mm,
                                     ambiguity_mm, _limits(length_limits_mm), _FloatOps)
        return tuple(p), r, s

    # --- workspace -------------------------------------------------------------------------

    def sample_workspace(self, rng: np.random.Generator, n: int, workspace: dict, length_limits_mm=None) -> np.ndarray:
        """n poses (n, 6), mm and rad, uniform in the box `workspace` (edge units: keys
        x_mm .. yaw_deg, each [low, high]) and kept where `inverse` is reachable and, if
        `length_limits_mm` ((6, 2) or (2,), mm) is given, every length is within its limits.
        Raises ValueError if fewer than 1 in 10⁵ draws are kept."""
        names = self.pose_names
        missing = [k for k in names if k not in workspace]
        if missing:
            raise ValueError(f"6ups workspace: missing {', '.join(missing)}")
        lim = None if length_limits_mm is None else np.broadcast_to(np.asarray(length_limits_mm, float), (N_LEGS, 2))
        lo = pose_from_edge(self, [workspace[k][0] for k in names])
        hi = pose_from_edge(self, [workspace[k][1] for k in names])
        out, kept, drawn = [], 0, 0
        while kept < n:
            m = max(2 * (n - kept), 1024)
            p = lo + (hi - lo) * rng.random((m, 6))
            inv = self.inverse(p)
            ok = inv.reachable
            if lim is not None:
                ok &= np.all((inv.actuators >= lim[:, 0]) & (inv.actuators <= lim[:, 1]), axis=1)
            out.append(p[ok])
            kept += int(ok.sum())
            drawn += m
            if kept < n and drawn > 1e5 * max(kept, 1) and drawn > 1e6:
                raise ValueError(f"6ups workspace: only {kept} of {drawn} poses in the box are within the actuator range")
        return np.concatenate(out)[:n]


def _poses(pose) -> np.ndarray:
    pose = np.asarray(pose, dtype=float)
    if pose.ndim == 0 or pose.shape[-1] != 6:
        raise ValueError(f"6ups: a pose has 6 coordinates (x, y, z, roll, pitch, yaw), got shape {pose.shape}")
    return pose


def _leg_subset(legs) -> tuple:
    legs = tuple(range(N_LEGS)) if legs is None else tuple(int(k) for k in legs)
    if len(legs) < 2 or len(set(legs)) != len(legs) or not all(0 <= k < N_LEGS for k in legs):
        raise ValueError(f"6ups orientation DK: legs must be ≥ 2 distinct indices in 0..5, got {legs}")
    return legs


def _limits(length_limits_mm):
    """Per-leg (low, high) length limits as plain floats, or None."""
    if length_limits_mm is None:
        return None
    lim = np.broadcast_to(np.asarray(length_limits_mm, dtype=float), (N_LEGS, 2))
    return tuple((float(lo), float(hi)) for lo, hi in lim)


# --- Newton-Raphson terms, written once for floats and arrays ---------------------------------


def _nr_system(geom_floats, q, rho, char_mm, ops):
    """Rows of the length-scaled Newton system (angular columns times 1/char_mm), the right
    side F_k = (|d_k|² − rho_k²)/2 and the largest length error (mm). The gradient of F_k is
    (d_k, ((R p_k) × d_k)·E), E = [u_x, u_y, e_z]."""
    base, plat, _ = geom_floats
    R = _rpy_terms(q[3], q[4], q[5], ops)
    ux = (R[0], R[3], R[6])
    uy0, uy1 = -ops.sin(q[5]), ops.cos(q[5])
    rows, fs, err = [], [], None
    for k in range(N_LEGS):
        px, py, pz = plat[k]
        r0 = R[0] * px + R[1] * py + R[2] * pz
        r1 = R[3] * px + R[4] * py + R[5] * pz
        r2 = R[6] * px + R[7] * py + R[8] * pz
        d0, d1, d2 = q[0] + r0 - base[k][0], q[1] + r1 - base[k][1], q[2] + r2 - base[k][2]
        m0, m1, m2 = r1 * d2 - r2 * d1, r2 * d0 - r0 * d2, r0 * d1 - r1 * d0
        s = 1.0 / char_mm
        rows.append((d0, d1, d2, (m0 * ux[0] + m1 * ux[1] + m2 * ux[2]) * s, (m0 * uy0 + m1 * uy1) * s, m2 * s))
        dd = d0 * d0 + d1 * d1 + d2 * d2
        fs.append(0.5 * (dd - rho[k] * rho[k]))
        e = abs(ops.sqrt(dd) - rho[k])
        err = e if err is None else ops.maximum(err, e)
    return rows, fs, err


def _solve6(rows, f, ops):
    """Gaussian elimination with partial pivoting of the 6×6 system rows·δ = f, floats or
    arrays (per-sample pivots via `ops.where`); returns (δ, smallest/largest |pivot|).
    Hand-written: on arrays of samples it costs less than batched np.linalg.solve."""
    a = [list(r) + [fi] for r, fi in zip(rows, f)]
    pmin = pmax = None
    for k in range(N_LEGS):
        for i in range(k + 1, N_LEGS):
            swap = abs(a[i][k]) > abs(a[k][k])
            for j in range(k, N_LEGS + 1):
                ak, ai = a[k][j], a[i][j]
                a[k][j], a[i][j] = ops.where(swap, ai, ak), ops.where(swap, ak, ai)
        piv = abs(a[k][k])
        pmin = piv if pmin is None else ops.minimum(pmin, piv)
        pmax = piv if pmax is None else ops.maximum(pmax, piv)
        inv = 1.0 / a[k][k]
        for i in range(k + 1, N_LEGS):
            m = a[i][k] * inv
            for j in range(k + 1, N_LEGS + 1):
                a[i][j] = a[i][j] - m * a[k][j]
    x = [None] * N_LEGS
    for k in range(N_LEGS - 1, -1, -1):
        s = a[k][N_LEGS]
        for j in range(k + 1, N_LEGS):
            s = s - a[k][j] * x[j]
        x[k] = s / a[k][k]
    return x, pmin / pmax


def _nr_system_float(geom_floats, q, rho, char_mm):
    """`_nr_system` for plain floats, bit-equal: the same expressions without the ops
    indirection (the plant's per-sample solve)."""
    base, plat, _ = geom_floats
    R0, R1, R2, R3, R4, R5, R6, R7, R8 = _rpy_terms(q[3], q[4], q[5], _FloatOps)
    uy0, uy1 = -math.sin(q[5]), math.cos(q[5])
    q0, q1, q2 = q[0], q[1], q[2]
    s = 1.0 / char_mm
    sqrt = math.sqrt
    rows, fs, err = [], [], None
    for (px, py, pz), (bx, by, bz), r in zip(plat, base, rho):
        r0 = R0 * px + R1 * py + R2 * pz
        r1 = R3 * px + R4 * py + R5 * pz
        r2 = R6 * px + R7 * py + R8 * pz
        d0, d1, d2 = q0 + r0 - bx, q1 + r1 - by, q2 + r2 - bz
        m0, m1, m2 = r1 * d2 - r2 * d1, r2 * d0 - r0 * d2, r0 * d1 - r1 * d0
        rows.append((d0, d1, d2, (m0 * R0 + m1 * R3 + m2 * R6) * s, (m0 * uy0 + m1 * uy1) * s, m2 * s))
        dd = d0 * d0 + d1 * d1 + d2 * d2
        fs.append(0.5 * (dd - r * r))
        e = abs(sqrt(dd) - r)
        err = e if err is None else (err if err > e else e)
    return rows, fs, err


def _solve6_float(rows, f):
    """`_solve6` for plain floats, bit-equal: the same pivots and arithmetic, with a row
    swap where `_solve6` swaps the columns ≥ k per element (no later step reads the others)."""
    a = [list(r) + [fi] for r, fi in zip(rows, f)]
    pmin = pmax = None
    for k in range(N_LEGS):
        for i in range(k + 1, N_LEGS):
            if abs(a[i][k]) > abs(a[k][k]):
                a[k], a[i] = a[i], a[k]
        ak = a[k]
        piv = abs(ak[k])
        pmin = piv if pmin is None else (pmin if pmin < piv else piv)
        pmax = piv if pmax is None else (pmax if pmax > piv else piv)
        inv = 1.0 / ak[k]
        tail = ak[k + 1:]
        for i in range(k + 1, N_LEGS):
            ai = a[i]
            m = ai[k] * inv
            ai[k + 1:] = [v - m * w for v, w in zip(ai[k + 1:], tail)]
    x = [0.0] * N_LEGS
    for k in range(N_LEGS - 1, -1, -1):
        ak = a[k]
        s = ak[N_LEGS]
        for j in range(k + 1, N_LEGS):
            s = s - ak[j] * x[j]
        x[k] = s / ak[k]
    return x, pmin / pmax


def _cross3(a, b):
    """a × b on 3-tuples of components (floats or broadcastable arrays)."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _nr_block(geom, L, g, iterations, tol_mm):
    m = len(L)
    invalid = ~(np.all(np.isfinite(L) & (L > 0), axis=1) & np.all(np.isfinite(g), axis=1))
    rho = [L[:, k] for k in range(N_LEGS)]
    q = [g[:, j].copy() for j in range(6)]
    done = np.zeros(m, dtype=bool)
    failed = invalid.copy()
    singular = np.zeros(m, dtype=bool)
    steps = np.zeros(m, dtype=np.int64)
    scale = [1.0, 1.0, 1.0] + [geom._char_mm] * 3
    for _ in range(iterations + 1):
        rows, fs, err = _nr_system(geom._floats, q, rho, geom._char_mm, _ArrayOps)
        done |= (err < tol_mm) & ~failed
        active = ~done & ~failed & (steps < iterations) & np.isfinite(err)
        if not active.any():
            break
        delta, rc = _solve6(rows, fs, _ArrayOps)
        bad = active & ~(rc > _PIVOT_LIMIT)
        singular |= bad
        failed |= bad
        active &= ~bad
        for j in range(6):
            q[j] = np.where(active, q[j] - delta[j] / scale[j], q[j])
        steps += active
    pose = np.column_stack(q[:3] + [wrap_angle(v) for v in q[3:]])
    status = np.where(done, 0, DK_NOT_CONVERGED)
    status = np.where(singular, DK_SINGULAR, status)
    diverged = ~np.all(np.isfinite(pose), axis=1) & ~invalid
    status = np.where(invalid, DK_INVALID_INPUT, status | np.where(diverged, DK_NOT_CONVERGED, 0))
    pose[invalid | singular | diverged] = np.nan
    err = np.where(invalid | diverged, np.nan, err)
    return pose, err, status, steps


# --- orientation-based direct kinematics, written once for floats and arrays -----------------


def _orientation_terms(geom_floats, cols, legs, yaw_guess, inconsistent_mm, ambiguity_mm, limits, ops):
    """Pose components, residual (mm) and status from the 14 angle columns (see
    `Stewart6UPS.forward_orientation`)."""
    base, plat, frames = geom_floats
    roll, pitch = cols[12], cols[13]
    bad = roll != roll
    bad = bad | (pitch != pitch)
    Q = _rpy_terms(roll, pitch, 0.0, ops)
    # Sums of the normal equations in (t, w): S = Σ P, K = Σ P [A B], Hw = Σ [A B]ᵀ P [A B],
    # yt = Σ P h, yw = Σ [A B]ᵀ P h, kk = Σ hᵀ P h; A = (qx, qy, 0), B = (−qy, qx, 0),
    # h = b − (0, 0, qz).
    S = [0.0] * 6  # 00 01 02 11 12 22
    K = [0.0] * 6  # (row 0..2) × (A, B)
    Hw, yt, yw, kk = [0.0] * 3, [0.0] * 3, [0.0] * 2, 0.0
    per_leg = []
    for k in legs:
        u1, u2 = cols[2 * k], cols[2 * k + 1]
        bad = bad | (u1 != u1) | (u2 != u2)
        c2 = ops.cos(u2)
        l0, l1, l2 = ops.cos(u1) * c2, ops.sin(u1) * c2, -ops.sin(u2)
        f = frames[k]
        r = [f[3 * i] * l0 + f[3 * i + 1] * l1 + f[3 * i + 2] * l2 for i in range(3)]
        P = (1 - r[0] * r[0], -r[0] * r[1], -r[0] * r[2], 1 - r[1] * r[1], -r[1] * r[2], 1 - r[2] * r[2])
        px, py, pz = plat[k]
        qv = [Q[3 * i] * px + Q[3 * i + 1] * py + Q[3 * i + 2] * pz for i in range(3)]
        h = (base[k][0], base[k][1], base[k][2] - qv[2])
        PA = _sym_mul(P, (qv[0], qv[1], 0.0))
        PB = _sym_mul(P, (-qv[1], qv[0], 0.0))
        Ph = _sym_mul(P, h)
        S = [S[i] + P[i] for i in range(6)]
        K = [K[2 * i] + PA[i] if j == 0 else K[2 * i + 1] + PB[i] for i in range(3) for j in range(2)]
        Hw = [Hw[0] + qv[0] * PA[0] + qv[1] * PA[1], Hw[1] - qv[1] * PA[0] + qv[0] * PA[1],
              Hw[2] - qv[1] * PB[0] + qv[0] * PB[1]]
        yt = [yt[i] + Ph[i] for i in range(3)]
        yw = [yw[0] + qv[0] * Ph[0] + qv[1] * Ph[1], yw[1] - qv[1] * Ph[0] + qv[0] * Ph[1]]
        kk = kk + h[0] * Ph[0] + h[1] * Ph[1] + h[2] * Ph[2]
        per_leg.append((r, qv, base[k]))
    # S⁻¹ by its adjugate; det(S)/(tr S/3)³ → 0 when every leg line is parallel.
    s00, s01, s02, s11, s12, s22 = S
    c00, c01, c02 = s11 * s22 - s12 * s12, s02 * s12 - s01 * s22, s01 * s12 - s02 * s11
    c11, c12, c22 = s00 * s22 - s02 * s02, s01 * s02 - s00 * s12, s00 * s11 - s01 * s01
    det = s00 * c00 + s01 * c01 + s02 * c02
    tr3 = (s00 + s11 + s22) / 3
    singular = ~(det > _RANK_LIMIT * tr3 * tr3 * tr3) if ops is _ArrayOps else not det > _RANK_LIMIT * tr3 ** 3
    det = ops.where(singular, 1.0, det)
    adj = (c00, c01, c02, c11, c12, c22)
    X = [_sym_mul(adj, (K[0], K[2], K[4])), _sym_mul(adj, (K[1], K[3], K[5]))]  # det · S⁻¹ K, columns
    z = _sym_mul(adj, yt)
    KtX = [sum(K[2 * i] * X[0][i] for i in range(3)), sum(K[2 * i] * X[1][i] for i in range(3)),
           sum(K[2 * i + 1] * X[1][i] for i in range(3))]
    h00, h01, h11 = Hw[0] - KtX[0] / det, Hw[1] - KtX[1] / det, Hw[2] - KtX[2] / det
    g0 = yw[0] - sum(K[2 * i] * z[i] for i in range(3)) / det
    g1 = yw[1] - sum(K[2 * i + 1] * z[i] for i in range(3)) / det
    const = kk - (yt[0] * z[0] + yt[1] * z[1] + yt[2] * z[2]) / det
    # f(w) = wᵀ H w − 2 gᵀ w + const on |w| = 1: in H's eigenbasis (e1 smallest), the
    # minimum has w_i = g_i / (h_i − λ) with λ ≤ h1, i.e. μ = h1 − λ ≥ 0 the root of
    # 1/|w(μ)| = 1, a concave increasing function: Newton from μ0 ≤ μ* climbs monotonically.
    mean, half = (h00 + h11) / 2, (h00 - h11) / 2
    rad = ops.sqrt(half * half + h01 * h01)
    hscale = Hw[0] + Hw[2]
    no_yaw = ~(2 * rad + ops.maximum(mean - rad, 0.0) > 1e-9 * hscale) if ops is _ArrayOps else \
        not 2 * rad + max(mean - rad, 0.0) > 1e-9 * hscale
    beta = 0.5 * ops.atan2(2 * h01, 2 * half)  # e2 = (cos β, sin β), the largest eigenvalue's
    cb, sb = ops.cos(beta), ops.sin(beta)
    ga, gb = -sb * g0 + cb * g1, cb * g0 + sb * g1  # g in (e1, e2)
    delta = 2 * rad
    # μ* ≥ max(|g1|, |g2| − δ); it is 0 in the "hard case" g1 = 0, |g2| < δ, where the two
    # circle points w = (±√(1 − w2²), w2) fit equally (two legs, exact data).
    mu_lo = ops.maximum(ops.maximum(abs(ga), abs(gb) - delta), 1e-300)
    mu = mu_lo
    for _ in range(_SECULAR_STEPS):
        t1, t2 = ga / mu, gb / (mu + delta)
        qn = t1 * t1 + t2 * t2
        dq = 2 * (t1 * t1 / mu + t2 * t2 / (mu + delta))
        mu = ops.maximum(mu + 2 * qn * (ops.sqrt(qn) - 1) / ops.maximum(dq, 1e-300), mu_lo)
    w2 = ops.maximum(ops.minimum(gb / (mu + delta), 1.0), -1.0)
    w1 = ops.copysign(ops.sqrt(ops.maximum(1 - w2 * w2, 0.0)), ga)
    c, s = -sb * w1 + cb * w2, cb * w1 + sb * w2
    f1 = h00 * c * c + 2 * h01 * c * s + h11 * s * s - 2 * (g0 * c + g1 * s) + const
    second, v1, v2 = _second_minimum(ga, gb, delta, ops)
    cm, sm = -sb * v1 + cb * v2, cb * v1 + sb * v2
    f2 = h00 * cm * cm + 2 * h01 * cm * sm + h11 * sm * sm - 2 * (g0 * cm + g1 * sm) + const
    if limits is None:
        only2, considered = False, second
    else:
        # A branch the actuators cannot reach is no fit: if only the second is reachable it
        # is the pose (noise made the unreachable one fit best); if both or neither are,
        # the fits decide.
        ok1 = _reachable(geom_floats, Q, [(z[i] - X[0][i] * c - X[1][i] * s) / det for i in range(3)], c, s,
                         limits, ops)
        ok2 = _reachable(geom_floats, Q, [(z[i] - X[0][i] * cm - X[1][i] * sm) / det for i in range(3)], cm, sm,
                         limits, ops)
        ok2 = second & ok2
        only2 = ok2 & ~ok1 if ops is _ArrayOps else ok2 and not ok1
        considered = second & (ok1 == ok2)
    cg, sg = ops.cos(yaw_guess), ops.sin(yaw_guess)
    # Both branches fit (sums of squared distances within ambiguity_mm² per leg): the data
    # cannot tell them apart, so the yaw nearest the guess is taken and the sample flagged.
    ambiguous = considered & (f2 - f1 <= len(legs) * ambiguity_mm * ambiguity_mm)
    take = only2 | (ambiguous & (cm * cg + sm * sg > c * cg + s * sg))
    c, s = ops.where(take, cm, c), ops.where(take, sm, s)
    t = [(z[i] - X[0][i] * c - X[1][i] * s) / det for i in range(3)]
    resid, behind = 0.0, False
    for r, qv, b in per_leg:
        e = [t[0] + c * qv[0] - s * qv[1] - b[0], t[1] + s * qv[0] + c * qv[1] - b[1], t[2] + qv[2] - b[2]]
        along = r[0] * e[0] + r[1] * e[1] + r[2] * e[2]
        o0, o1, o2 = e[0] - along * r[0], e[1] - along * r[1], e[2] - along * r[2]
        dist = ops.sqrt(o0 * o0 + o1 * o1 + o2 * o2)
        resid = ops.maximum(resid, dist)
        behind = behind | ~(along > 0) if ops is _ArrayOps else behind or not along > 0
    yaw = ops.atan2(s, c)
    if ops is _ArrayOps:
        singular = singular | no_yaw
        lost = bad | singular
        status = np.where(bad, DK_INVALID_INPUT, np.where(singular, DK_SINGULAR, np.where(
            behind | ~(resid <= inconsistent_mm), DK_INCONSISTENT, 0) | np.where(ambiguous, DK_AMBIGUOUS, 0)))
        pose = [np.where(lost, np.nan, v) for v in (t[0], t[1], t[2], roll, pitch, yaw)]
        pose[3], pose[4] = np.where(lost, np.nan, wrap_angle(roll)), np.where(lost, np.nan, wrap_angle(pitch))
        return pose, np.where(bad, np.nan, resid), status
    if bad:
        return [math.nan] * 6, math.nan, DK_INVALID_INPUT
    if singular or no_yaw:
        return [math.nan] * 6, resid, DK_SINGULAR
    status = (DK_INCONSISTENT if behind or not resid <= inconsistent_mm else 0) | (DK_AMBIGUOUS if ambiguous else 0)
    return [t[0], t[1], t[2], float(wrap_angle(roll)), float(wrap_angle(pitch)), yaw], resid, status


def _second_minimum(ga, gb, delta, ops):
    """(exists, w1, w2): the other local minimum of f on the unit circle, in the eigenbasis of
    `_orientation_terms` (g = (ga, gb), eigenvalue gap delta), where there is one.

    It is the secular root λ = h1 + ν with ν in (0, ν_m), w = (−g1/ν, g2/(δ − ν)), and exists
    iff |g1|^⅔ + |g2|^⅔ < δ^⅔ (inside the astroid); ν_m, the minimum of
    φ(ν) = g1²/ν² + g2²/(δ − ν)², is δ·|g1|^⅔ / (|g1|^⅔ + |g2|^⅔), and the root below it is the
    minimum (the one above, a maximum). It is a second branch of the direct kinematics: a
    three-leg set of alternate legs of a semi-regular hexapod has one over its whole workspace
    (the platform higher up its leg lines and turned 20-60°), two legs always have one.
    1/√φ is concave increasing on (0, ν_m), so Newton from ν = |g1| (where φ ≥ 1) climbs
    monotonically to the root. In the "hard case" g1 = 0 it is the mirrored point."""
    pa, pb = abs(ga) ** (2.0 / 3.0), abs(gb) ** (2.0 / 3.0)
    exists = pa + pb < ops.maximum(delta, 0.0) ** (2.0 / 3.0)
    if not (exists.any() if ops is _ArrayOps else exists):
        return exists, 0.0 * ga, 0.0 * gb
    nu_m = delta * pa / ops.maximum(pa + pb, 1e-300)
    nu0 = nu = ops.minimum(abs(ga), nu_m)
    for _ in range(_SECULAR_STEPS):
        a, b = ops.maximum(nu, 1e-300), ops.maximum(delta - nu, 1e-300)
        t1, t2 = ga / a, gb / b
        qn = t1 * t1 + t2 * t2
        dq = 2 * (t1 * t1 / a - t2 * t2 / b)
        # the bracket [nu0, nu_m] holds the steps where g1 = 0 leaves φ no pole to climb from
        nu = ops.maximum(ops.minimum(nu + 2 * qn * (ops.sqrt(qn) - 1) / ops.maximum(dq, 1e-300), nu_m), nu0)
    w2 = ops.maximum(ops.minimum(gb / ops.maximum(delta - nu, 1e-300), 1.0), -1.0)
    return exists, -ops.copysign(ops.sqrt(ops.maximum(1 - w2 * w2, 0.0)), ga), w2


def _reachable(geom_floats, Q, t, c, s, limits, ops):
    """Whether every leg length of the pose (t, R = Rz(yaw)·Q, cos yaw = c, sin yaw = s) is
    within `limits` ((6, 2) mm, low and high per leg)."""
    base, plat, _ = geom_floats
    ok = True
    for k in range(N_LEGS):
        px, py, pz = plat[k]
        q0, q1, q2 = (Q[3 * i] * px + Q[3 * i + 1] * py + Q[3 * i + 2] * pz for i in range(3))
        d0 = t[0] + c * q0 - s * q1 - base[k][0]
        d1 = t[1] + s * q0 + c * q1 - base[k][1]
        d2 = t[2] + q2 - base[k][2]
        dd = d0 * d0 + d1 * d1 + d2 * d2
        lo, hi = limits[k]
        inside = (dd >= lo * lo) & (dd <= hi * hi) if ops is _ArrayOps else lo * lo <= dd <= hi * hi
        ok = ok & inside
    return ok


def _sym_mul(m, v):
    """Symmetric 3×3 (00 01 02 11 12 22) times a 3-vector."""
    return (m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[1] * v[0] + m[3] * v[1] + m[4] * v[2],
            m[2] * v[0] + m[4] * v[1] + m[5] * v[2])
