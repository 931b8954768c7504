"""The mechanism interface: what every kind (planar 3-RPR, 6-UPS, 3-RPS, 3-RRS, loop files)
gives the rest of the bench, and the only way the rest of the bench reaches a kind.

Units, stated once for the whole core: inside the bench a pose is a float64 array whose
entries are millimetres (positions) and radians (angles), in the order of the kind's
`pose_coordinates`; actuator values are millimetres (prismatic) or radians (rotary).
Conversions to the edge units (degrees, the names `x_mm`, `gamma_deg`, ...) happen only at the
CLI, files, recording and report, through `pose_to_edge` / `pose_from_edge` below.

Spatial kinds use the pose coordinates `x y z roll pitch yaw`: the platform frame origin in the
base frame and R = Rz(yaw)·Ry(pitch)·Rx(roll). The planar 3-RPR keeps `x y gamma` (R = Rz(gamma)).

Every array method is vectorised over leading axes ("...") and is a pure function: no clocks,
no I/O. Direct kinematics never returns a bare array: it returns poses with residuals and a
status, so a singular or unreachable input is flagged, never a silent wrong pose.

How to add a kind: docs/architecture.md, "How to add a mechanism kind".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple, Protocol, runtime_checkable

import numpy as np

from hil.errors import HilError

# --- declared coordinates, bodies and actuators --------------------------------------------


@dataclass(frozen=True)
class PoseCoordinate:
    """One pose coordinate: `name` ("x", "gamma", "roll", ...), `angular` (radians inside,
    degrees at the edges) and `independent` (False for coordinates that a constrained kind
    such as the 3-RPS computes from the others: its in-plane translation and yaw)."""

    name: str
    angular: bool
    independent: bool = True

    @property
    def edge_name(self) -> str:
        return f"{self.name}_{'deg' if self.angular else 'mm'}"


PLANAR_POSE = (PoseCoordinate("x", False), PoseCoordinate("y", False), PoseCoordinate("gamma", True))
SPATIAL_POSE = (
    PoseCoordinate("x", False), PoseCoordinate("y", False), PoseCoordinate("z", False),
    PoseCoordinate("roll", True), PoseCoordinate("pitch", True), PoseCoordinate("yaw", True),
)


@dataclass(frozen=True)
class Body:
    """A rigid body an IMU may sit on. `role` is "leg" or "platform" (the base is the fixed
    frame). `angles` are the joint or attitude angles an IMU on this body observes through
    gravity and its gyro, e.g. ("phi",) for a planar leg, ("u1", "u2") for a U-joint leg,
    ("gamma",) for the planar platform, ("roll", "pitch") for a spatial platform; the kind's
    `body_angles` returns their true values. `leg` is the leg index of a leg body. `needed`:
    whether the kind's orientation-based direct kinematics uses this body's angles (the
    estimation chain then requires an IMU on it; a 3-RRS's couplers are not needed)."""

    name: str
    role: str
    angles: tuple[str, ...]
    leg: int | None = None
    needed: bool = True


@dataclass(frozen=True)
class Actuator:
    """One actuated joint: `kind` "prismatic" (value in mm) or "rotary" (value in rad)."""

    name: str
    kind: str

    @property
    def edge_unit(self) -> str:
        return "mm" if self.kind == "prismatic" else "deg"


# --- results --------------------------------------------------------------------------------


@dataclass
class InverseResult:
    """Inverse kinematics of poses (...): `actuators` (..., n_act) in mm or rad;
    `rotations` (..., n_bodies, 3, 3) of every body frame in the base frame (columns: the
    body axes in base coordinates); `platform_joints_mm` (..., n_legs, 3), the platform joints
    in the base frame; `reachable` (...) bool, False where the pose has no real solution
    (e.g. a crank that cannot reach)."""

    actuators: np.ndarray
    rotations: np.ndarray
    platform_joints_mm: np.ndarray
    reachable: np.ndarray


@dataclass
class BodyMotion:
    """Rotations (..., n_bodies, 3, 3), angular velocity (..., n_bodies, 3) rad/s and angular
    acceleration (..., n_bodies, 3) rad/s², all expressed in the base frame."""

    rotations: np.ndarray
    angular_velocity: np.ndarray
    angular_acceleration: np.ndarray


# Status codes of direct kinematics; one sample may carry several (a bit field).
DK_OK = 0
DK_NOT_CONVERGED = 1  # the iteration limit was reached above the tolerance
DK_SINGULAR = 2  # a singular Jacobian / rank-deficient least squares
DK_INVALID_INPUT = 4  # NaN or an input outside its physical range
DK_UNREACHABLE = 8  # no real pose has these inputs
DK_INCONSISTENT = 16  # inputs disagree with the geometry beyond the tolerance
# Two poses fit the inputs equally well (within the kind's tolerance): the one nearest the
# caller's guess is returned, the other is as likely (e.g. a 6-UPS three-leg set near its
# symmetric pose, or any two legs, in the orientation-based direct kinematics).
DK_AMBIGUOUS = 32


@dataclass
class ForwardResult:
    """Direct kinematics of a batch (...): `pose` (..., n_pose), NaN where not solved;
    `residual` (...) in mm (the largest actuator or constraint error at `pose`); `status`
    (...) DK_* bits, 0 = solved; `iterations` (...) steps taken (0 for closed forms)."""

    pose: np.ndarray
    residual: np.ndarray
    status: np.ndarray
    iterations: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        return self.status == DK_OK


class ForwardSample(NamedTuple):
    """Direct kinematics of one sample in plain floats, the streaming form of `ForwardResult`
    with its fields in its order: `pose` a tuple (n_pose,) mm + rad, `residual` mm, `status`
    DK_* bits (0 = solved), `iterations` steps taken. What every kind's `forward_nr_float`
    returns, so callers never need to know which kind they hold."""

    pose: tuple
    residual: float
    status: int
    iterations: int

    @property
    def converged(self) -> bool:
        return self.status == DK_OK


# --- the interface --------------------------------------------------------------------------


@runtime_checkable
class Mechanism(Protocol):
    """What a mechanism kind provides. A kind is a frozen geometry object built by
    `from_table(reader)` from the rig file's [mechanism] table and registered with
    `hil.core.kinematics.register_kind`; nothing outside its module imports the module by name."""

    kind: ClassVar[str]
    planar: ClassVar[bool]  # bodies turn about the plane normal only
    pose_coordinates: tuple[PoseCoordinate, ...]
    bodies: tuple[Body, ...]
    actuators: tuple[Actuator, ...]
    estimator_defaults_origin: ClassVar[str]  # e.g. "paper eqs. (23)-(24)"; see estimator_defaults

    @property
    def dof(self) -> int:
        """Degrees of freedom (the number of independent pose coordinates)."""

    def inverse(self, pose: np.ndarray) -> InverseResult:
        """Actuator values, body rotations and platform joints of poses (..., n_pose)."""

    def body_motion(self, pose: np.ndarray, pose_dot: np.ndarray, pose_ddot: np.ndarray) -> BodyMotion:
        """Every body's rotation, angular velocity and acceleration from the pose and its
        first two time derivatives (mm, rad; per s; per s²)."""

    def point_motion(self, pose, pose_dot, pose_ddot, body: int, point_body_mm) -> tuple[np.ndarray, ...]:
        """Position (mm), velocity (mm/s) and acceleration (mm/s²) in the base frame of a point
        fixed on body `body` (an index into `bodies`), given in that body's frame (..., 3)."""

    def body_angles(self, pose: np.ndarray) -> np.ndarray:
        """The true values of every body's observable `angles`, concatenated in body order
        (..., sum of len(body.angles)), rad."""

    def forward_nr(self, actuators: np.ndarray, guess: np.ndarray, iterations: int = 3,
                   tol_mm: float = 1e-6) -> ForwardResult:
        """Newton-Raphson direct kinematics from actuator values (..., n_act), warm-started at
        `guess` (..., n_pose)."""

    def forward_nr_float(self, actuators, guess, iterations: int = 3, tol_mm: float = 1e-6) -> ForwardSample:
        """`forward_nr` for one sample in plain floats (the streaming form: per-sample numpy
        would cost more than the maths), the same terms and stopping rule, tested equal to it:
        `actuators` (n_act,) and `guess` (n_pose,) sequences of floats."""

    def forward_all(self, actuators: np.ndarray) -> ForwardResult:
        """Every real assembly mode of one set of actuator values (n_act,): a ForwardResult
        over the modes (n_modes, ...). Kinds that cannot enumerate them raise
        `NotImplementedError` and say so in `capabilities`."""

    def forward_orientation(self, angles: np.ndarray, legs: tuple[int, ...] | None = None,
                            **options) -> ForwardResult:
        """Orientation-based direct kinematics (the generalisation of the paper's LLS, eqs.
        7-22): the pose from measured body angles (..., sum of len(body.angles)), in the order
        of `body_angles`, fusing the legs in `legs` (all legs when None). Optional beside it
        (not part of this protocol; the streaming chain uses it where a kind has it):
        `forward_orientation_sets_float(angles, leg_sets, yaw_guesses, **options)`, the
        plain-float form for several leg sets of one sample from shared per-leg terms."""

    def jacobian(self, pose: np.ndarray) -> np.ndarray:
        """d(actuators)/d(pose) (..., n_act, n_pose) at poses (..., n_pose)."""

    def singularity(self, pose: np.ndarray) -> np.ndarray:
        """A singularity measure in [0, 1] (...): the inverse condition number of the
        dimensionless Jacobian; 0 at a singular pose."""

    def sample_workspace(self, rng: np.random.Generator, n: int, workspace: dict) -> np.ndarray:
        """n poses (n, n_pose) drawn inside the rig's workspace box (edge units, as in the rig
        file's [workspace]) that the mechanism can assemble."""

    @classmethod
    def estimator_defaults(cls, workspace: dict | None = None) -> dict:
        """The kind's default estimator settings, the `EstimatorConfig` fields that depend on
        the kind: `tau` (one per body, eq. 4), `kalman_q` (one (q_angle, q_bias) pair per
        body, deg² per sample) and `kalman_r` (one per body, deg²) of eqs. (5)-(6),
        `lls_leg_sets` (1-based legs) and `nr_initial_guess` (the NR cold start in edge units,
        mm and degrees, in `pose_coordinates` order). `workspace` is the rig's [workspace]
        (edge units) when it has one; a kind may start NR from its centre. The values are the
        kind's to document (in this method's docstring); `estimator_defaults_origin` names
        where they come from in a few words, for replay's notes."""

    @property
    def capabilities(self) -> frozenset[str]:
        """Which optional methods work: a subset of {"forward_all", "forward_orientation",
        "dynamics"}; "dynamics" means the methods `hil.core.dynamics.inverse` calls
        (`independent`, `complete_independent`, `complete_motion`, `independent_jacobian`,
        `energies`, `dynamic_bodies`; the 3-RPS and 3-RRS have them)."""


class GeometryByValue:
    """Equality and hashing of a kind's frozen geometry by the plain floats it caches in
    `_floats` (numpy arrays compare element-wise and do not hash), so two rigs with the same
    joints share cached per-geometry work."""

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        return self._floats == other._floats

    def __hash__(self):
        return hash(self._floats)


# --- edge conversions -----------------------------------------------------------------------


class SessionKindError(HilError):
    """A rig whose kind sessions cannot drive (names the rig and why)."""


def session_problem(mechanism) -> str | None:
    """Why sessions (`hil run`, `hil emulate`) cannot drive this kind, or None. A kind with
    coupled coordinates (the 3-RPS, 3-RRS) is driven through its constraint: the trajectories
    and the plant move its independent coordinates and complete the others
    (`complete_independent`, `complete_motion`) and its lengths (`lengths`, `length_jacobian`:
    what the rig's [[actuators]] describe); without those it cannot be. A kind without
    orientation-based direct kinematics (a loop file) runs sessions without the orientation
    poses: its live and replayed estimates are the IMUs' filtered angles and the length-based
    DK (`hil.core.estimation.chain.skipped_estimators` says so)."""
    coupled = [c.edge_name for c in mechanism.pose_coordinates if not c.independent]
    if not coupled:
        return None
    missing = [m for m in ("complete_independent", "complete_motion", "lengths", "length_jacobian")
               if getattr(mechanism, m, None) is None]
    if not missing:
        return None
    free = " ".join(c.edge_name for c in mechanism.pose_coordinates if c.independent)
    return (f"the {mechanism.kind} kind has coupled pose coordinates ({', '.join(coupled)} follow from {free}) "
            f"but no {', '.join(missing)} for the session's trajectories and plant to follow them; hil kin works")


def check_session_kind(mechanism, rig_option: str) -> None:
    """SessionKindError naming `--rig RIG_OPTION` where sessions cannot drive the kind yet
    (`session_problem`); every command that starts a device or a session calls it first."""
    problem = session_problem(mechanism)
    if problem:
        raise SessionKindError(f"--rig {rig_option}: {problem}")


def pose_names(mechanism) -> tuple[str, ...]:
    """The edge names of a kind's pose coordinates, e.g. ("x_mm", "y_mm", "gamma_deg")."""
    return tuple(c.edge_name for c in mechanism.pose_coordinates)


def angular_mask(mechanism) -> np.ndarray:
    return np.array([c.angular for c in mechanism.pose_coordinates], dtype=bool)


def inverse_condition(mechanism, jacobian, length_mm: float) -> np.ndarray:
    """The `singularity` measure every kind shares: σ_min/σ_max of the Jacobian (..., n_act,
    n_pose) made dimensionless with a characteristic length (mm, e.g. the platform radius):
    angular pose columns divided by it, rotary actuator rows multiplied by it. 0 at a singular
    pose, NaN where the Jacobian is not finite."""
    jac = np.array(jacobian, dtype=float)
    jac[..., angular_mask(mechanism)] /= length_mm
    jac[..., [a.kind == "rotary" for a in mechanism.actuators], :] *= length_mm
    finite = np.all(np.isfinite(jac), axis=(-2, -1))
    sv = np.linalg.svd(np.where(finite[..., None, None], jac, 0.0), compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        measure = np.where(sv[..., 0] > 0, sv[..., -1] / sv[..., 0], 0.0)
    return np.where(finite, measure, np.nan)


def pose_to_edge(mechanism, pose) -> np.ndarray:
    """Internal (mm, rad) → edge (mm, deg)."""
    pose = np.array(pose, dtype=float)
    mask = angular_mask(mechanism)
    pose[..., mask] = np.degrees(pose[..., mask])
    return pose


def pose_from_edge(mechanism, pose) -> np.ndarray:
    """Edge (mm, deg) → internal (mm, rad)."""
    pose = np.array(pose, dtype=float)
    mask = angular_mask(mechanism)
    pose[..., mask] = np.radians(pose[..., mask])
    return pose


def rotation_rpy(roll, pitch, yaw) -> np.ndarray:
    """R = Rz(yaw)·Ry(pitch)·Rx(roll), (..., 3, 3), the spatial kinds' one convention."""
    roll, pitch, yaw = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (roll, pitch, yaw)))
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    out = np.empty(roll.shape + (3, 3))
    out[..., 0, 0] = cy * cp
    out[..., 0, 1] = cy * sp * sr - sy * cr
    out[..., 0, 2] = cy * sp * cr + sy * sr
    out[..., 1, 0] = sy * cp
    out[..., 1, 1] = sy * sp * sr + cy * cr
    out[..., 1, 2] = sy * sp * cr - cy * sr
    out[..., 2, 0] = -sp
    out[..., 2, 1] = cp * sr
    out[..., 2, 2] = cp * cr
    return out


def rpy_of_rotation(rot) -> np.ndarray:
    """Inverse of `rotation_rpy`: (..., 3) roll, pitch, yaw with pitch in [-pi/2, pi/2]."""
    rot = np.asarray(rot, dtype=float)
    pitch = np.arcsin(np.clip(-rot[..., 2, 0], -1.0, 1.0))
    roll = np.arctan2(rot[..., 2, 1], rot[..., 2, 2])
    yaw = np.arctan2(rot[..., 1, 0], rot[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def quaternion_wxyz(rot) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w ≥ 0, of rotation matrices (..., 3, 3)."""
    rot = np.asarray(rot, dtype=float)
    m = rot
    t = np.trace(m, axis1=-2, axis2=-1)
    w = np.sqrt(np.maximum(0.0, 1.0 + t)) / 2
    x = np.sqrt(np.maximum(0.0, 1.0 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2])) / 2
    y = np.sqrt(np.maximum(0.0, 1.0 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2])) / 2
    z = np.sqrt(np.maximum(0.0, 1.0 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2])) / 2
    x = np.copysign(x, m[..., 2, 1] - m[..., 1, 2])
    y = np.copysign(y, m[..., 0, 2] - m[..., 2, 0])
    z = np.copysign(z, m[..., 1, 0] - m[..., 0, 1])
    q = np.stack([w, x, y, z], axis=-1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def pose_frame_motion(planar: bool, pose, pose_dot, pose_ddot):
    """The motion of the pose's own frame (the platform frame of the convention above), from the
    pose and its first two time derivatives (..., n_pose): rotation (..., 3, 3), angular velocity
    and acceleration (..., 3) in the base frame (rad/s, rad/s²), and the origin's position,
    velocity and acceleration (..., 3) in mm. Spatial: R = Rz(y)·Ry(p)·Rx(r) gives
    ω = ṙ·Rz·Ry·e_x + ṗ·Rz·e_y + ẏ·e_z, and α its exact time derivative."""
    pose, pd, pdd = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (pose, pose_dot, pose_ddot)))
    zero = np.zeros(pose.shape[:-1])
    if planar:
        rot = rotation_rpy(zero, zero, pose[..., 2])
        omega = np.stack([zero, zero, pd[..., 2]], axis=-1)
        alpha = np.stack([zero, zero, pdd[..., 2]], axis=-1)
        xyz = lambda a: np.stack([a[..., 0], a[..., 1], zero], axis=-1)  # noqa: E731
        return rot, omega, alpha, xyz(pose), xyz(pd), xyz(pdd)
    r, p, y = pose[..., 3], pose[..., 4], pose[..., 5]
    dr, dp, dy = pd[..., 3], pd[..., 4], pd[..., 5]
    cp, sp, cy, sy = np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    ex = np.stack([cy * cp, sy * cp, -sp], axis=-1)  # Rz·Ry·e_x
    ey = np.stack([-sy, cy, zero], axis=-1)  # Rz·e_y
    ez = np.stack([zero, zero, zero + 1.0], axis=-1)
    d_ex = np.stack([-sy * cp * dy - cy * sp * dp, cy * cp * dy - sy * sp * dp, -cp * dp], axis=-1)
    d_ey = np.stack([-cy * dy, -sy * dy, zero], axis=-1)
    omega = dr[..., None] * ex + dp[..., None] * ey + dy[..., None] * ez
    alpha = (pdd[..., 3, None] * ex + pdd[..., 4, None] * ey + pdd[..., 5, None] * ez
             + dr[..., None] * d_ex + dp[..., None] * d_ey)
    return rotation_rpy(r, p, y), omega, alpha, pose[..., :3], pd[..., :3], pdd[..., :3]


# The bench's one wrap: [-pi, pi) and [-180, 180), the convention the filters, the rig's
# conversions, the kinematics and the statistics have always used (+180° wraps to -180°;
# tests/kinematics/test_wrap.py pins the boundary). Floor modulo, so a plain float stays a float
# (the streaming filters call it per sample) and an array stays an array, with equal values.
def rigid_point_motion(rotation, omega, alpha, origin, origin_velocity, origin_acceleration, point_body_mm,
                       cross=np.cross) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration (base frame) of a point fixed on a rigid body, from the
    body's rotation (..., 3, 3), angular velocity and acceleration (..., 3) and its frame origin's
    motion: o + r, v_o + ω × r, a_o + α × r + ω × (ω × r), with r = R p. `cross` lets a kind
    pass its own form of the cross product (the same products)."""
    r = np.einsum("...ij,...j->...i", rotation, np.asarray(point_body_mm, dtype=float))
    wr = cross(omega, r)
    return origin + r, origin_velocity + wr, origin_acceleration + cross(alpha, r) + cross(omega, wr)


def coincident_joints(points) -> str | None:
    """"joints i and j coincide" (1-based) for the first two of `points` (n, d) closer than 1e-6
    of the largest coordinate, else None: a geometry check every kind with joint lists makes."""
    pts = np.asarray(points, dtype=float)
    scale = max(float(np.abs(pts).max()), 1e-300)
    for i in range(len(pts)):
        for j in range(i + 1, len(pts)):
            if np.linalg.norm(pts[i] - pts[j]) < 1e-6 * scale:
                return f"joints {i + 1} and {j + 1} coincide"
    return None


def wrap_angle(angle):
    """Radians (a float or a numpy array) wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def wrap_deg(angle_deg):
    """Degrees (a float or a numpy array) wrapped to [-180, 180)."""
    return (angle_deg + 180.0) % 360.0 - 180.0

