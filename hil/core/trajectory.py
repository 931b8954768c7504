"""Platform trajectories for bench sessions, inside the rig's workspace, for any mechanism kind.

A `Trajectory` is a pose track sampled on a fine time grid (`t_s`, `pose` in the kind's pose
coordinates, mm and rad: planar x y gamma, spatial x y z roll pitch yaw), checked on
construction: every pose inside the rig's workspace box (`[workspace]`, edge units), reachable
and with every actuator value (the kind's inverse kinematics on the rig's nominal geometry:
the host knows nothing better) inside the stroke, and every actuator speed within
`speed_margin` of the actuator's limit.

- `random`: smooth and randomised like the paper's 14 s run: each pose coordinate is a sum of
  a few sinusoids with random frequencies (0.05–0.5 Hz) and phases, scaled so its extremes
  reach `fill` of the workspace's half-range on both sides (default 0.9; 1: the whole box, as
  the paper's run covered it), blended in from the workspace centre (where the emulated bench starts) over
  the first second, and slowed down as a whole until its fastest leg is asked for
  `speed_margin` of the actuators' limit (default 0.7; 1 is the L16's full ±40 mm/s). The
  emulated legs then still reach about ±40 mm/s between setpoints, as the paper's did: the
  on-device controller drives at full speed beyond 2 mm of error. Asking for more (0.95)
  made the accelerometer-only variances and the NR losses outgrow the paper's (BENCHMARKS.md).
  A box is not a workspace: near a singularity (the paper's box holds one at x = 240 mm,
  γ ≈ 9°) a tenth of a millimetre of leg length turns the platform by degrees, and a real bench
  run there binds or flips. So where a pose would make an orientation coordinate more
  sensitive to the leg lengths than `max_sensitivity_deg_per_mm` (6 °/mm; the paper's run saw
  up to about 10, but with the emulator's 1 mm joint errors NR on the nominal rig then left
  the true assembly in most 14 s sessions, and in 1 of 20 at 6: BENCHMARKS.md, issue 15), the
  excursion is pulled towards the centre, smoothly in time. The limit is never below
  `SENSITIVITY_OVER_CENTRE` (2) times the workspace centre's own sensitivity: a mechanism that is
  that sensitive everywhere (the tripod gimbal's 10 mm platform on 206 mm legs, 6.6 °/mm at
  home, far from any singularity) would otherwise be held at its centre for the whole run.
- `sine`: one sinusoid per coordinate at distinct frequencies, for repeatable tests.
- `file:PATH`: a CSV with the columns `t_s` and the kind's pose edge names (planar
  `t_s,x_mm,y_mm,gamma_deg`; spatial `t_s,x_mm,y_mm,z_mm,roll_deg,pitch_deg,yaw_deg`; a kind
  with coupled coordinates `t_s,z_mm,roll_deg,pitch_deg`, other columns not read),
  interpolated linearly.
- `cone` / `cone:TILT_DEG` (kinds with coupled coordinates): the platform normal sweeping a
  cone, the paper's trajectory of dynamics-3rps-3rrs (Figs. 5-6; 30° by default) at the
  workspace's centre height: a ∈ [0, π] over the duration, the tilt blended in from level over
  the first quarter (the emulated bench starts level at the centre).

Kinds with coupled pose coordinates (the 3-RPS, 3-RRS: x, y and yaw follow from z, roll and
pitch) move only their independent coordinates; every trajectory then takes the coupled ones
from the kind's constraint (`complete_independent`), so the waves drawn for them are discarded
(the draws stay the same for every kind: other kinds' trajectories are unchanged). A CSV for
such a kind needs only `t_s` and the independent columns (coupled columns it also has are not
read: the constraint gives them). Sensitivities then use the Jacobian in the independent coordinates.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hil.errors import HilError
from hil.core.dynamics.inverse import tangent_map
from hil.core.dynamics.trajectories import cone_normal
from hil.core.excitation import plan_moves
from hil.core.kinematics.interface import angular_mask, pose_from_edge, pose_names
from hil.host.textfile import TextFileError, read_text

GRID_S = 0.005
# Trajectories are kept in memory on the GRID_S grid: 4 h is ~3M poses (hil run --duration's limit).
# Below two grid steps a trajectory has no time to leave the centre.
MIN_DURATION_S, MAX_DURATION_S = 2 * GRID_S, 4 * 3600.0
# `sine`: one frequency per pose coordinate, all distinct (the planar rig takes the first three)
SINE_FREQS_HZ = (0.2, 0.3, 0.25, 0.35, 0.15, 0.4)


class TrajectoryError(HilError):
    """A trajectory that leaves the workspace or the actuators' limits; names the sample."""


def _coupled(mech) -> bool:
    return not all(c.independent for c in mech.pose_coordinates)


def _free_mask(mech) -> np.ndarray:
    return np.array([c.independent for c in mech.pose_coordinates], dtype=bool)


def follow_constraints(mech, pose: np.ndarray) -> np.ndarray:
    """`pose` (..., n_pose) with its coupled coordinates computed from its independent ones by
    the kind's constraint; `pose` itself for a kind without coupled coordinates."""
    if not _coupled(mech):
        return pose
    return mech.complete_independent(np.asarray(pose, dtype=float)[..., _free_mask(mech)])


def _lengths(mech, pose, inverse=None) -> np.ndarray:
    """The lengths (N, n_act) mm the rig's [[actuators]] describe and the session sends as
    setpoints: the kind's actuator values, or for a kind with coupled coordinates its `lengths`
    (a 3-RRS's equivalent legs, not its knee angles)."""
    if _coupled(mech):
        return mech.lengths(pose)
    return (mech.inverse(pose) if inverse is None else inverse).actuators


@dataclass(frozen=True)
class Trajectory:
    kind: str
    t_s: np.ndarray  # (N,)
    pose: np.ndarray  # (N, n_pose): the kind's pose coordinates, mm and rad
    lengths_mm: np.ndarray  # (N, n_actuators), nominal inverse kinematics
    coordinates: tuple = ()  # the kind's PoseCoordinate list (for `describe`)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    def pose_at(self, t_s: float) -> np.ndarray:
        t = min(max(t_s, 0.0), self.duration_s)
        return np.array([np.interp(t, self.t_s, self.pose[:, k]) for k in range(self.pose.shape[1])])

    def lengths_at(self, t_s: float) -> np.ndarray:
        t = min(max(t_s, 0.0), self.duration_s)
        return np.array([np.interp(t, self.t_s, self.lengths_mm[:, k]) for k in range(self.lengths_mm.shape[1])])

    def describe(self) -> dict[str, object]:
        speeds = np.abs(np.diff(self.lengths_mm, axis=0)) / np.diff(self.t_s)[:, None]
        out: dict[str, object] = {"kind": self.kind, "duration_s": self.duration_s}
        for k, c in enumerate(self.coordinates):
            lo, hi = float(self.pose[:, k].min()), float(self.pose[:, k].max())
            out[c.edge_name] = [math.degrees(lo), math.degrees(hi)] if c.angular else [lo, hi]
        out["max_leg_speed_mm_s"] = float(speeds.max()) if speeds.size else 0.0
        # the 99th percentile, per leg: what a leg sustains, not one grid step
        out["leg_speed_p99_mm_s"] = ([float(v) for v in np.percentile(speeds, 99, axis=0)] if speeds.size
                                     else [0.0] * self.lengths_mm.shape[1])
        return out

    def coverage(self, rig) -> dict[str, float]:
        """The fraction of the rig's workspace range each pose coordinate covers (edge names)."""
        lo, hi = _workspace(rig)
        span = np.where(hi > lo, hi - lo, 1.0)
        covered = (self.pose.max(axis=0) - self.pose.min(axis=0)) / span
        return {c.edge_name: float(v) for c, v in zip(self.coordinates, covered)}


def _workspace(rig) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = [], []
    workspace = rig.require("workspace", for_command="a trajectory (hil run, hil emulate, hil demo)")
    for name in pose_names(rig.mechanism):
        a, b = workspace[name]
        scale = math.pi / 180.0 if name.endswith("_deg") else 1.0
        lo.append(a * scale)
        hi.append(b * scale)
    return np.array(lo), np.array(hi)


def make_trajectory(rig, kind: str, t_s: np.ndarray, pose: np.ndarray, *, speed_margin: float = 1.0,
                    source: str = "", box: tuple[np.ndarray, np.ndarray] | None = None) -> Trajectory:
    """Validate a pose track against the rig and compute its nominal leg lengths. `box`: the
    (lo, hi) pose limits, mm and rad, instead of the rig's workspace (a calibration track)."""
    lo, hi = _workspace(rig) if box is None else box
    where = source or kind
    mech = rig.mechanism
    tol = np.where(angular_mask(mech), 1e-9, 1e-6)
    # NaN compares false with every limit: test it on its own
    outside = np.flatnonzero(np.any(~np.isfinite(pose) | (pose < lo - tol) | (pose > hi + tol), axis=1))
    if outside.size:
        i = int(outside[0])
        raise TrajectoryError(f"{where}: sample {i} (t={t_s[i]:.3f} s) pose {_pose_text(mech, pose[i])} "
                              f"is outside the workspace of rig {rig.rig_id!r}{_why_outside(mech, pose[i], lo, hi, tol)}")
    inv = mech.inverse(pose)
    lengths = _lengths(mech, pose, inv)
    unreachable = np.flatnonzero(~inv.reachable | ~np.all(np.isfinite(lengths), axis=1))
    if unreachable.size:
        i = int(unreachable[0])
        raise TrajectoryError(f"{where}: sample {i} (t={t_s[i]:.3f} s) pose {_pose_text(mech, pose[i])} "
                              f"cannot be assembled by the mechanism of rig {rig.rig_id!r}")
    limits = rig.length_limits_mm()
    bad = np.flatnonzero(np.any((lengths < limits[:, 0]) | (lengths > limits[:, 1]), axis=1))
    if bad.size:
        i = int(bad[0])
        raise TrajectoryError(
            f"{where}: sample {i} (t={t_s[i]:.3f} s) needs leg lengths {np.round(lengths[i], 2).tolist()} mm, "
            f"outside the strokes {limits.tolist()}"
        )
    if len(t_s) > 1:
        vmax = np.array([a.max_speed_mm_s for a in rig.actuators]) * speed_margin
        speed = np.abs(np.diff(lengths, axis=0)) / np.diff(t_s)[:, None]
        fast = np.flatnonzero(np.any(speed > vmax * (1 + 1e-9), axis=1))
        if fast.size:
            i = int(fast[0])
            raise TrajectoryError(
                f"{where}: between samples {i} and {i + 1} (t={t_s[i]:.3f} s) a leg must move at "
                f"{speed[i].max():.1f} mm/s, above the actuator limit {vmax.max():.1f} mm/s"
            )
    return Trajectory(kind=kind, t_s=np.asarray(t_s, float), pose=np.asarray(pose, float), lengths_mm=lengths,
                      coordinates=tuple(mech.pose_coordinates))


def _why_outside(mech, pose, lo, hi, tol) -> str:
    """For a kind with coupled coordinates: which coordinate leaves its range, and that it
    follows from the independent ones (a box edge the user never set directly)."""
    if not _coupled(mech):
        return ""
    for c, v, a, b, e in zip(mech.pose_coordinates, pose, lo, hi, tol):
        if not (math.isfinite(v) and a - e <= v <= b + e):
            f = 180.0 / math.pi if c.angular else 1.0
            free = " ".join(k.edge_name for k in mech.pose_coordinates if k.independent)
            origin = "" if c.independent else f", following from {free}"
            return f" ({c.edge_name} = {v * f:.2f} outside [{a * f:g}, {b * f:g}]{origin})"
    return ""


def _pose_text(mech, pose) -> str:
    """`x=212.00 mm y=152.00 mm gamma=28.00 deg`: a pose in edge units, for messages."""
    return " ".join(f"{c.name}={math.degrees(v) if c.angular else v:.2f} {'deg' if c.angular else 'mm'}"
                    for c, v in zip(mech.pose_coordinates, pose))


def _blend_from_centre(t: np.ndarray, centre: np.ndarray, pose: np.ndarray, blend_s: float) -> np.ndarray:
    w = np.clip(t / blend_s, 0.0, 1.0)
    w = w * w * (3.0 - 2.0 * w)  # smoothstep: zero velocity at both ends of the blend
    return centre + (pose - centre) * w[:, None]


def _max_leg_speed(rig, t: np.ndarray, pose: np.ndarray) -> float:
    lengths = _lengths(rig.mechanism, pose)
    if len(t) < 2:
        return 0.0
    return float((np.abs(np.diff(lengths, axis=0)) / np.diff(t)[:, None]).max())


def _time_grid(duration_s: float) -> np.ndarray:
    """The GRID_S grid over [0, duration]; at least its two ends, so a speed can be checked."""
    t = np.arange(0.0, duration_s + GRID_S / 2, GRID_S)
    return t if len(t) >= 2 else np.array([0.0, duration_s])


def _check_duration(duration_s: float) -> None:
    if not (math.isfinite(duration_s) and MIN_DURATION_S <= duration_s <= MAX_DURATION_S):
        raise TrajectoryError(f"trajectory duration {duration_s!r} s: must be a finite number of seconds "
                              f"in [{MIN_DURATION_S:g}, {MAX_DURATION_S:g}]")


def _within_limits(rig, t, centre, pose, vmax) -> np.ndarray:
    """`pose`, or `pose` moved towards `centre` until its peak leg speed is below `vmax` and every
    leg length inside its stroke.

    Slowing the time base cannot help a short trajectory: its blend from the centre must cover
    the excursion within the blend time. Nor can it keep a leg inside its stroke where a pose
    inside the workspace's box is not reachable. Shrinking the excursion does both: leg speeds
    scale with it (to first order), and the centre itself, at rest, is feasible (the rig loader
    checks that its lengths are inside the strokes)."""
    limits = rig.length_limits_mm()
    moved, scale = pose, 1.0
    for _ in range(60):
        lengths = _lengths(rig.mechanism, moved)
        top = float((np.abs(np.diff(lengths, axis=0)) / np.diff(t)[:, None]).max()) if len(t) > 1 else 0.0
        inside = bool(np.all((lengths >= limits[:, 0]) & (lengths <= limits[:, 1])))
        if top <= vmax and inside:
            return moved
        scale *= min(0.95 * vmax / top if top > vmax else 1.0, 1.0 if inside else 0.97)
        moved = follow_constraints(rig.mechanism, centre + (pose - centre) * scale)
    return np.broadcast_to(centre, pose.shape).copy()


# The paper's run: (nearly) the whole workspace box, legs at up to their full speed (Section 3).
RANDOM_SPEED_MARGIN = 0.7
RANDOM_FILL = 0.9
MAX_SENSITIVITY_DEG_PER_MM = 6.0
# ... or this many times the centre's own sensitivity, whichever is larger (the planar paper
# bench's centre: 2.65 °/mm, so its limit stays 6)
SENSITIVITY_OVER_CENTRE = 2.0
# The shrink factor near a singularity is held for this long on both sides of where it is
# needed, then smoothed over the same span: the pull towards the centre starts early enough
# for the actuators to follow it.
_SHRINK_HOLD_S = 0.5
_SENSITIVITY_STEP_S = 0.05


def _sensitivity_deg_per_mm(mech, pose: np.ndarray) -> np.ndarray:
    """(N,) the largest |∂(orientation coordinate)/∂(actuator)| at each pose, °/mm (0 for a
    kind without orientation coordinates); infinite where the Jacobian is singular."""
    if _coupled(mech):
        # the coupled coordinates are not free: the square Jacobian is the lengths' in the
        # independent coordinates
        angular = np.flatnonzero(angular_mask(mech)[_free_mask(mech)])
        jac = mech.length_jacobian(pose) @ tangent_map(mech, pose) if angular.size else None
    else:
        angular = np.flatnonzero(angular_mask(mech))
        jac = mech.jacobian(pose) if angular.size else None
    if angular.size == 0:
        return np.zeros(len(pose))
    det = np.linalg.det(jac)
    ok = np.isfinite(det) & (np.abs(det) > 1e-12)
    out = np.full(len(pose), np.inf)
    if ok.any():
        inv = np.linalg.inv(jac[ok])
        out[ok] = np.degrees(np.abs(inv[:, angular, :]).max(axis=(1, 2)))
    return out


def _away_from_singularities(rig, t: np.ndarray, centre: np.ndarray, pose: np.ndarray,
                             limit_deg_per_mm: float) -> np.ndarray:
    """`pose` with each sample's excursion from `centre` scaled by a smooth factor in (0, 1]
    so that no sample is more sensitive than `limit_deg_per_mm` (checked every
    `_SENSITIVITY_STEP_S`: the pull is held for `_SHRINK_HOLD_S` around each, far longer)."""
    mech = rig.mechanism
    if not math.isfinite(limit_deg_per_mm) or not np.any(angular_mask(mech)) or len(t) < 2:
        return pose
    step = float(t[1] - t[0])
    stride = max(1, int(round(_SENSITIVITY_STEP_S / step)))
    at = np.unique(np.append(np.arange(0, len(t), stride), len(t) - 1))
    coarse = pose[at]
    if np.all(_sensitivity_deg_per_mm(mech, coarse) <= limit_deg_per_mm):
        return pose
    # bisection per sample on the factor along its ray from the centre (the centre, at rest,
    # is the rig's reference pose: assumed well away from every singularity)
    lo, hi = np.zeros(len(at)), np.ones(len(at))
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        fine = _sensitivity_deg_per_mm(mech, follow_constraints(mech, centre + (coarse - centre) * mid[:, None])) <= limit_deg_per_mm
        lo, hi = np.where(fine, mid, lo), np.where(fine, hi, mid)
    half = max(1, int(round(_SHRINK_HOLD_S / (stride * step))))
    padded = np.pad(lo, half, mode="edge")
    held = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1).min(axis=1)
    kernel = np.hanning(2 * half + 3)[1:-1]
    kernel /= kernel.sum()
    # a running mean of the running minimum over the same half-width stays below each sample's own limit
    factor = np.convolve(np.pad(held, half, mode="edge"), kernel, mode="valid")
    return follow_constraints(mech, centre + (pose - centre) * np.interp(t, t[at], factor)[:, None])


def random_trajectory(rig, duration_s: float, seed: int = 0, *, speed_margin: float = RANDOM_SPEED_MARGIN,
                      fill: float = RANDOM_FILL, components: int = 3,
                      max_sensitivity_deg_per_mm: float = MAX_SENSITIVITY_DEG_PER_MM) -> Trajectory:
    _check_duration(duration_s)
    rng = np.random.default_rng(seed)
    lo, hi = _workspace(rig)
    centre = follow_constraints(rig.mechanism, 0.5 * (lo + hi))
    half = 0.5 * (hi - lo) * fill
    n = len(lo)
    freqs = rng.uniform(0.05, 0.5, (n, components))
    phases = rng.uniform(0.0, 2 * math.pi, (n, components))
    weights = rng.uniform(0.5, 1.0, (n, components))
    weights /= weights.sum(axis=1, keepdims=True)
    vmax = min(a.max_speed_mm_s for a in rig.actuators) * speed_margin
    if math.isfinite(max_sensitivity_deg_per_mm) and np.any(angular_mask(rig.mechanism)):
        home = float(_sensitivity_deg_per_mm(rig.mechanism, centre[None])[0])
        max_sensitivity_deg_per_mm = max(max_sensitivity_deg_per_mm, SENSITIVITY_OVER_CENTRE * home)
    slow = 1.0
    t = _time_grid(duration_s)
    for _ in range(20):
        wave = np.einsum("kc,kct->tk", weights, np.sin(2 * math.pi * freqs[:, :, None] * slow * t + phases[:, :, None]))
        # a sum of sinusoids rarely reaches its weights' sum: stretched so that it does, on
        # both sides, each coordinate then spans `fill` of its workspace range
        low, high = wave.min(axis=0), wave.max(axis=0)
        wave = (2.0 * (wave - low) / np.where(high > low, high - low, 1.0) - 1.0)
        pose = follow_constraints(rig.mechanism, _blend_from_centre(t, centre, centre + half * wave,
                                                                    min(1.0, duration_s / 4)))
        pose = _away_from_singularities(rig, t, centre, pose, max_sensitivity_deg_per_mm)
        top = _max_leg_speed(rig, t, pose)
        if top <= vmax:
            # slowed down at most as far as needed: within 2 % of the speed asked for
            if top >= 0.98 * vmax or slow == 1.0:
                break
        slow *= 0.99 * vmax / top
    pose = _within_limits(rig, t, centre, pose, vmax)
    return make_trajectory(rig, "random", t, pose, speed_margin=speed_margin + 1e-6)


# A calibration track keeps this far inside each stroke's ends: the length loop overshoots a
# setpoint by a fraction of a millimetre, and an end stop would hold a rod the model says moves.
CALIBRATION_STROKE_MARGIN_MM = 1.0


def calibration_trajectory(rig, duration_s: float, seed: int = 0, *, speed_margin: float = RANDOM_SPEED_MARGIN,
                           max_sensitivity_deg_per_mm: float = MAX_SENSITIVITY_DEG_PER_MM) -> Trajectory:
    """Straight moves between random poses over everything the strokes reach, not only the
    workspace box (hil.core.excitation): what `hil calibrate` needs to tell each
    potentiometer's zero from its leg's joints. Every pose is assemblable, at least
    `CALIBRATION_STROKE_MARGIN_MM` inside each stroke and no more sensitive than the random
    trajectory's limit; the legs move at up to `speed_margin` of their speed limit."""
    _check_duration(duration_s)
    mech = rig.mechanism
    lo, hi = _workspace(rig)
    free = _free_mask(mech)
    centre = follow_constraints(mech, 0.5 * (lo + hi))
    limits = rig.length_limits_mm() + np.array([CALIBRATION_STROKE_MARGIN_MM, -CALIBRATION_STROKE_MARGIN_MM])
    limit = max_sensitivity_deg_per_mm
    if math.isfinite(limit) and np.any(angular_mask(mech)):
        limit = max(limit, SENSITIVITY_OVER_CENTRE * float(_sensitivity_deg_per_mm(mech, centre[None])[0]))
    # the box the moves are drawn in: a stroke's length each way in position, a quarter turn in
    # angle; the strokes and the sensitivity cut it down to where the mechanism can go
    reach = float(np.max(limits[:, 1] - limits[:, 0]))
    extent = np.where(angular_mask(mech), math.pi / 2, reach)[free]

    def full(q):
        return mech.complete_independent(q) if _coupled(mech) else q

    def lengths(q):
        return _lengths(mech, full(q))

    def features(q):
        rotations = mech.inverse(full(q)).rotations
        return rotations.reshape(*rotations.shape[:-2], 9)

    def safe(q):
        pose = full(q)
        inv = mech.inverse(pose)
        ell = _lengths(mech, pose, inv)
        with np.errstate(invalid="ignore"):
            ok = inv.reachable & np.all(np.isfinite(ell) & (ell >= limits[:, 0]) & (ell <= limits[:, 1]), axis=1)
        if math.isfinite(limit) and np.any(angular_mask(mech)):
            ok &= _sensitivity_deg_per_mm(mech, pose) <= limit
        return ok

    vmax = min(a.max_speed_mm_s for a in rig.actuators) * speed_margin
    if not safe(centre[free][None])[0]:
        raise TrajectoryError(f"calibration trajectory: the workspace centre of rig {rig.rig_id!r} "
                              f"({_pose_text(mech, centre)}) is not safe to start from (inside the strokes by "
                              f"{CALIBRATION_STROKE_MARGIN_MM:g} mm, below {limit:g} deg/mm)")
    t, q = plan_moves(np.random.default_rng(seed), centre[free], centre[free] - extent, centre[free] + extent,
                      safe=safe, lengths=lengths, features=features, max_speed_mm_s=vmax, duration_s=duration_s,
                      grid_s=GRID_S)
    everywhere = np.full(len(lo), np.inf)
    return make_trajectory(rig, "calibration", t, full(q), speed_margin=speed_margin + 1e-6,
                           box=(-everywhere, everywhere))


def sine_trajectory(rig, duration_s: float, *, speed_margin: float = 0.7, fill: float = 0.8) -> Trajectory:
    _check_duration(duration_s)
    lo, hi = _workspace(rig)
    centre = follow_constraints(rig.mechanism, 0.5 * (lo + hi))
    half = 0.5 * (hi - lo) * fill
    freqs = np.array(SINE_FREQS_HZ[:len(lo)])
    t = _time_grid(duration_s)
    slow = 1.0
    vmax = min(a.max_speed_mm_s for a in rig.actuators) * speed_margin
    for _ in range(20):
        pose = follow_constraints(rig.mechanism, _blend_from_centre(
            t, centre, centre + half * np.sin(2 * math.pi * freqs * slow * t[:, None]), min(1.0, duration_s / 4)))
        top = _max_leg_speed(rig, t, pose)
        if top <= vmax:
            break
        slow *= 0.95 * vmax / top
    pose = _within_limits(rig, t, centre, pose, vmax)
    return make_trajectory(rig, "sine", t, pose, speed_margin=speed_margin + 1e-6)


def _read_csv(path: Path, need: tuple[str, ...]) -> np.ndarray:
    """Rows of the columns `need` (t_s, then the kind's pose edge names, e.g. x_mm, y_mm,
    gamma_deg); every failure names the file, and the row and column."""
    try:
        text = read_text(path, what="trajectory")
    except TextFileError as exc:
        raise TrajectoryError(str(exc)) from None
    try:
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as exc:
        raise TrajectoryError(f"{path}: not a CSV file ({exc})") from None
    rows = [(i + 1, r) for i, r in enumerate(rows) if any(cell.strip() for cell in r)]
    if not rows:
        raise TrajectoryError(f"{path}: empty; expected a CSV with the header {','.join(need)} and rows")
    header = [cell.strip() for cell in rows[0][1]]
    if any(k not in header for k in need):
        raise TrajectoryError(f"{path}: row {rows[0][0]}: header {_cut(','.join(header))!r}, "
                              f"expected the columns {','.join(need)}")
    cols = [header.index(k) for k in need]
    if len(rows) < 3:
        raise TrajectoryError(f"{path}: {'no data rows' if len(rows) == 1 else 'only 1 data row'}; "
                              "a trajectory needs at least 2")
    data = np.empty((len(rows) - 1, len(need)))
    for i, (line, row) in enumerate(rows[1:]):
        if len(row) != len(header):
            raise TrajectoryError(f"{path}: row {line}: {len(row)} fields, the header has {len(header)}")
        for j, (name, c) in enumerate(zip(need, cols)):
            try:
                value = float(row[c])
            except ValueError:
                raise TrajectoryError(f"{path}: row {line}, column {name}: {_cut(row[c])!r} is not a number") from None
            if not math.isfinite(value):
                raise TrajectoryError(f"{path}: row {line}, column {name}: {row[c].strip()} is not a finite number")
            data[i, j] = value
    steps = np.diff(data[:, 0])
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise TrajectoryError(f"{path}: row {rows[i + 1][0]}, column t_s: t_s must increase "
                              f"({data[i, 0]:g} s after {data[i - 1, 0]:g} s)")
    span = data[-1, 0] - data[0, 0]
    if span > MAX_DURATION_S:
        raise TrajectoryError(f"{path}: spans {span:g} s, longer than the limit of {MAX_DURATION_S:g} s")
    return data


def _cut(text: str, limit: int = 40) -> str:
    return text if len(text) <= limit else text[: limit - 1] + "…"


def file_trajectory(rig, path: str | Path) -> Trajectory:
    path = Path(path)
    mech = rig.mechanism
    names = pose_names(mech)
    free = _free_mask(mech)
    read = tuple(n for n, f in zip(names, free) if f)  # a coupled kind: the independent columns only
    data = _read_csv(path, ("t_s",) + read)
    data[:, 0] -= data[0, 0]
    t = _time_grid(data[-1, 0])
    edge = np.zeros((len(t), len(names)))
    edge[:, free] = np.stack([np.interp(t, data[:, 0], data[:, k]) for k in range(1, len(read) + 1)], axis=1)
    return make_trajectory(rig, "file", t, follow_constraints(mech, pose_from_edge(mech, edge)), source=str(path))


CONE_TILT_DEG = 30.0  # dynamics-3rps-3rrs, Figs. 5-6: k = (0.5 cos a, 0.5 sin a, √0.75)


def cone_trajectory(rig, duration_s: float, tilt_deg: float = CONE_TILT_DEG) -> Trajectory:
    """The paper's cone (see the module docstring) at the workspace's centre height."""
    _check_duration(duration_s)
    mech = rig.mechanism
    if not _coupled(mech) or getattr(mech, "pose_from_normal", None) is None:
        raise TrajectoryError(f"trajectory 'cone': rig {rig.rig_id!r} ({mech.kind}) has no platform-normal "
                              "parametrisation with coupled coordinates, which the cone needs (use random, sine, calibration or file:PATH)")
    if not (math.isfinite(tilt_deg) and 0.0 <= tilt_deg < 90.0):
        raise TrajectoryError(f"trajectory 'cone:{tilt_deg:g}': the tilt must be a finite angle in [0, 90) degrees")
    lo, hi = _workspace(rig)
    centre = follow_constraints(mech, 0.5 * (lo + hi))
    t = _time_grid(duration_s)
    w = np.clip(t / (duration_s / 4), 0.0, 1.0)
    tilt = math.radians(tilt_deg) * w * w * (3.0 - 2.0 * w)  # smoothstep from level
    pose = mech.pose_from_normal(centre[2], cone_normal(t, duration_s, np.sin(tilt), np.cos(tilt)))
    return make_trajectory(rig, "cone", t, pose)


def trajectory_from_spec(rig, spec: str, duration_s: float, seed: int = 0, *,
                         speed_margin: float = RANDOM_SPEED_MARGIN, fill: float = RANDOM_FILL,
                         max_sensitivity_deg_per_mm: float = MAX_SENSITIVITY_DEG_PER_MM) -> Trajectory:
    """`random`, `sine`, `calibration`, `cone[:TILT_DEG]` or `file:PATH` (the file's own duration applies). `speed_margin`,
    `fill` and `max_sensitivity_deg_per_mm` shape the random trajectory."""
    if spec == "random":
        return random_trajectory(rig, duration_s, seed, speed_margin=speed_margin, fill=fill,
                                 max_sensitivity_deg_per_mm=max_sensitivity_deg_per_mm)
    if spec == "sine":
        return sine_trajectory(rig, duration_s)
    if spec == "calibration":
        return calibration_trajectory(rig, duration_s, seed, speed_margin=speed_margin,
                                      max_sensitivity_deg_per_mm=max_sensitivity_deg_per_mm)
    if spec.startswith("file:") and spec[5:]:
        return file_trajectory(rig, spec[5:])
    if spec == "cone":
        return cone_trajectory(rig, duration_s)
    if spec.startswith("cone:"):
        try:
            tilt = float(spec[5:])
        except ValueError:
            raise TrajectoryError(f"trajectory {spec!r}: expected cone:TILT_DEG with a number of degrees") from None
        return cone_trajectory(rig, duration_s, tilt)
    cone = " (or cone[:TILT_DEG] for this rig's kind)" if _coupled(rig.mechanism) else ""
    raise TrajectoryError(f"trajectory {spec!r}: expected random, sine, calibration or file:PATH{cone}")
