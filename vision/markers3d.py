"""What the 3-D optical pipeline needs from a rig: the tracked body's markers and how the
mechanism places them, read only through the mechanism interface (``point_motion``,
``body_motion``, ``pose_coordinates``), so no kind is named here.

Poses are the kind's internal units (mm, rad, in ``pose_coordinates`` order). A marker's
base-frame position is ``point_motion(pose, 0, 0, body, position_body_mm)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vision.errors import VisionError

MIN_MARKERS = 4  # PnP needs four points in general position for one pose
SPATIAL_EDGE_NAMES = ("x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg")


def rotation_rpy(rpy) -> np.ndarray:
    """R = Rz(yaw)·Ry(pitch)·Rx(roll) of angles (..., 3) rad → (..., 3, 3): the spatial kinds'
    convention as the mechanism interface states it. vision does not import hil, so this is
    a copy; :meth:`MarkerLayout.from_rig` uses it only after checking it against the kind."""
    a = np.asarray(rpy, dtype=float)
    cr, sr = np.cos(a[..., 0]), np.sin(a[..., 0])
    cp, sp = np.cos(a[..., 1]), np.sin(a[..., 1])
    cy, sy = np.cos(a[..., 2]), np.sin(a[..., 2])
    R = np.empty(a.shape[:-1] + (3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


@dataclass(frozen=True, eq=False)
class MarkerLayout:
    mechanism: object  # implements hil.core.kinematics.interface.Mechanism
    body_index: int
    body_name: str
    names: tuple[str, ...]
    positions_body_mm: np.ndarray  # (M, 3)
    diameter_mm: np.ndarray  # (M,)
    angular: np.ndarray  # (n_pose,) bool: the pose coordinates in rad
    edge_names: tuple[str, ...]  # x_mm ... yaw_deg
    workspace_centre: np.ndarray  # (n_pose,) internal units; zeros without a workspace
    workspace_half: np.ndarray  # (n_pose,) internal units
    # True when the body's frame is the pose itself (origin (x, y, z), R = Rz(yaw)·Ry(pitch)·Rx(roll),
    # the interface's spatial convention), checked against the mechanism at construction: then
    # poses and body transforms convert in closed form, without a call into the kind per step.
    closed_form: bool = False

    @classmethod
    def from_rig(cls, rig) -> "MarkerLayout":
        markers = tuple(getattr(rig, "markers", ()) or ())
        mech = rig.mechanism
        if not markers:
            raise VisionError(
                f"rig {getattr(rig, 'rig_id', '?')!r}: no [[markers]] in the rig file; the 3-D optical pipeline "
                f"needs at least {MIN_MARKERS} markers on the platform"
            )
        platform = [m for m in markers if mech.bodies[m.body_index].role == "platform"]
        tracked = platform or markers
        body = tracked[0].body_index
        on = [m for m in tracked if m.body_index == body]
        if len(on) < MIN_MARKERS:
            raise VisionError(f"rig {rig.rig_id!r}: body {on[0].body!r} has {len(on)} markers; PnP needs at least {MIN_MARKERS}")
        angular = np.array([c.angular for c in mech.pose_coordinates], dtype=bool)
        edge = tuple(c.edge_name for c in mech.pose_coordinates)
        ws = getattr(rig, "workspace", None) or {}
        lo = np.array([ws[n][0] if n in ws else 0.0 for n in edge], dtype=float)
        hi = np.array([ws[n][1] if n in ws else 0.0 for n in edge], dtype=float)
        lo[angular], hi[angular] = np.radians(lo[angular]), np.radians(hi[angular])
        layout = cls(
            mech, body, on[0].body, tuple(m.name for m in on),
            np.array([m.position_body_mm for m in on], dtype=float),
            np.array([m.diameter_mm for m in on], dtype=float),
            angular, edge, (lo + hi) / 2, (hi - lo) / 2,
        )
        if edge == SPATIAL_EDGE_NAMES:
            probe = layout.workspace_centre + np.array([[0.0] * 6, [7.0, -3.0, 5.0, 0.05, -0.04, 0.09], [-2.0, 4.0, -6.0, -0.07, 0.06, -0.11]])
            R, o = layout.body_transform(probe)
            if np.allclose(R, rotation_rpy(probe[:, 3:]), atol=1e-12) and np.allclose(o, probe[:, :3], atol=1e-9):
                object.__setattr__(layout, "closed_form", True)
        return layout

    @property
    def n_markers(self) -> int:
        return len(self.names)

    def positions_base(self, pose) -> np.ndarray:
        """Marker centres in the base frame (..., M, 3) mm at poses (..., n_pose)."""
        if self.closed_form:
            p = np.asarray(pose, dtype=float)
            R = rotation_rpy(p[..., 3:])
            return np.einsum("...ij,mj->...mi", R, self.positions_body_mm) + p[..., None, :3]
        p = np.asarray(pose, dtype=float)[..., None, :]
        zero = np.zeros_like(p)
        return self.mechanism.point_motion(p, zero, zero, self.body_index, self.positions_body_mm)[0]

    def body_transform(self, pose):
        """(R (..., 3, 3), origin (..., 3) mm): the tracked body's frame in the base frame."""
        p = np.asarray(pose, dtype=float)
        if self.closed_form:
            return rotation_rpy(p[..., 3:]), p[..., :3].copy()
        zero = np.zeros_like(p)
        R = self.mechanism.body_motion(p, zero, zero).rotations[..., self.body_index, :, :]
        o = self.mechanism.point_motion(p, zero, zero, self.body_index, np.zeros(3))[0]
        return R, o

    def pose_from_transform(self, R, origin_mm, guess):
        """The pose whose body frame is (R, origin) in the base frame (closed form when the body
        frame is the pose, else :meth:`pose_from_points` from ``guess``)."""
        R = np.asarray(R, dtype=float)
        o = np.asarray(origin_mm, dtype=float)
        if self.closed_form:
            yaw = math.atan2(R[1, 0], R[0, 0])
            pitch = math.atan2(-R[2, 0], math.hypot(R[2, 1], R[2, 2]))
            roll = math.atan2(R[2, 1], R[2, 2])
            return np.array([o[0], o[1], o[2], roll, pitch, yaw])
        return self.pose_from_points(self.positions_body_mm @ R.T + o, guess)[0]

    def pose_from_points(self, points_base_mm, guess, iterations: int = 8, tol_mm: float = 1e-9):
        """The pose whose markers best match base-frame points (M, 3): Gauss-Newton in the kind's
        pose coordinates from ``guess`` (numeric Jacobian through ``point_motion``, all
        perturbations in one vectorised call). Returns (pose, RMS mismatch mm)."""
        target = np.asarray(points_base_mm, dtype=float)
        p = np.array(guess, dtype=float)
        n = p.size
        steps = np.where(self.angular, 1e-6, 1e-4)
        rms = np.inf
        for _ in range(iterations):
            batch = np.vstack([p, p + np.diag(steps)])
            pts = self.positions_base(batch)
            r = (pts[0] - target).ravel()
            rms = float(np.sqrt(np.mean(r * r) * 3))
            if rms < tol_mm:
                break
            J = ((pts[1:] - pts[0]).reshape(n, -1) / steps[:, None]).T
            dp, *_ = np.linalg.lstsq(J, -r, rcond=None)
            p = p + dp
            if np.max(np.abs(dp / steps)) < 1e-3:
                rms = float(np.sqrt(np.mean((self.positions_base(p) - target) ** 2) * 3))
                break
        return p, rms

    def to_edge(self, pose) -> np.ndarray:
        out = np.array(pose, dtype=float)
        out[..., self.angular] = np.degrees(out[..., self.angular])
        return out

    def from_edge(self, pose) -> np.ndarray:
        out = np.array(pose, dtype=float)
        out[..., self.angular] = np.radians(out[..., self.angular])
        return out
