"""Platform trajectories for bench sessions, inside the rig's workspace.

A `Trajectory` is a pose track sampled on a fine time grid (`t_s`, `pose` with gamma in rad),
checked on construction: every pose inside the rig's workspace, every leg length (inverse
kinematics on the rig's nominal geometry: the host knows nothing better) inside the stroke,
and every leg speed within `speed_margin` of the actuator's limit.

- `random`: smooth and randomised like the paper's 14 s run: each pose coordinate is a sum of
  a few sinusoids with random frequencies (0.05–0.5 Hz) and phases, scaled to fill the workspace,
  blended in from the workspace centre (where the emulated bench starts) over the first second,
  and slowed down as a whole if it would ask for more than the actuators' speed.
- `sine`: one sinusoid per coordinate at distinct frequencies, for repeatable tests.
- `file:PATH`: a CSV with columns `t_s,x_mm,y_mm,gamma_deg`, interpolated linearly.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hil.emulator.plant import kinematics_module
from hil.errors import HilError

GRID_S = 0.005


class TrajectoryError(HilError):
    """A trajectory that leaves the workspace or the actuators' limits; names the sample."""


@dataclass(frozen=True)
class Trajectory:
    kind: str
    t_s: np.ndarray  # (N,)
    pose: np.ndarray  # (N, 3): x_mm, y_mm, gamma_rad
    lengths_mm: np.ndarray  # (N, n_actuators), nominal inverse kinematics

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    def pose_at(self, t_s: float) -> np.ndarray:
        t = min(max(t_s, 0.0), self.duration_s)
        return np.array([np.interp(t, self.t_s, self.pose[:, k]) for k in range(3)])

    def lengths_at(self, t_s: float) -> np.ndarray:
        t = min(max(t_s, 0.0), self.duration_s)
        return np.array([np.interp(t, self.t_s, self.lengths_mm[:, k]) for k in range(self.lengths_mm.shape[1])])

    def describe(self) -> dict[str, object]:
        speeds = np.abs(np.diff(self.lengths_mm, axis=0)) / np.diff(self.t_s)[:, None]
        return {
            "kind": self.kind,
            "duration_s": self.duration_s,
            "x_mm": [float(self.pose[:, 0].min()), float(self.pose[:, 0].max())],
            "y_mm": [float(self.pose[:, 1].min()), float(self.pose[:, 1].max())],
            "gamma_deg": [math.degrees(self.pose[:, 2].min()), math.degrees(self.pose[:, 2].max())],
            "max_leg_speed_mm_s": float(speeds.max()) if speeds.size else 0.0,
        }


def _workspace(rig) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = [], []
    for name, (a, b) in rig.workspace.items():
        scale = math.pi / 180.0 if name.endswith("_deg") else 1.0
        lo.append(a * scale)
        hi.append(b * scale)
    return np.array(lo), np.array(hi)


def make_trajectory(rig, kind: str, t_s: np.ndarray, pose: np.ndarray, *, speed_margin: float = 1.0,
                    source: str = "") -> Trajectory:
    """Validate a pose track against the rig and compute its nominal leg lengths."""
    kin = kinematics_module(rig.mechanism)
    lo, hi = _workspace(rig)
    where = source or kind
    tol = np.array([1e-6, 1e-6, 1e-9])
    outside = np.flatnonzero(np.any((pose < lo - tol) | (pose > hi + tol), axis=1))
    if outside.size:
        i = int(outside[0])
        raise TrajectoryError(
            f"{where}: sample {i} (t={t_s[i]:.3f} s) pose x={pose[i, 0]:.2f} mm y={pose[i, 1]:.2f} mm "
            f"gamma={math.degrees(pose[i, 2]):.2f} deg is outside the workspace of rig {rig.rig_id!r}"
        )
    lengths = kin.inverse(rig.mechanism, pose)[0]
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
    return Trajectory(kind=kind, t_s=np.asarray(t_s, float), pose=np.asarray(pose, float), lengths_mm=lengths)


def _blend_from_centre(t: np.ndarray, centre: np.ndarray, pose: np.ndarray, blend_s: float) -> np.ndarray:
    w = np.clip(t / blend_s, 0.0, 1.0)
    w = w * w * (3.0 - 2.0 * w)  # smoothstep: zero velocity at both ends of the blend
    return centre + (pose - centre) * w[:, None]


def _max_leg_speed(rig, t: np.ndarray, pose: np.ndarray) -> float:
    lengths = kinematics_module(rig.mechanism).inverse(rig.mechanism, pose)[0]
    return float((np.abs(np.diff(lengths, axis=0)) / np.diff(t)[:, None]).max())


def random_trajectory(rig, duration_s: float, seed: int = 0, *, speed_margin: float = 0.7,
                      fill: float = 0.9, components: int = 3) -> Trajectory:
    rng = np.random.default_rng(seed)
    lo, hi = _workspace(rig)
    centre = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo) * fill
    freqs = rng.uniform(0.05, 0.5, (3, components))
    phases = rng.uniform(0.0, 2 * math.pi, (3, components))
    weights = rng.uniform(0.5, 1.0, (3, components))
    weights /= weights.sum(axis=1, keepdims=True)
    vmax = min(a.max_speed_mm_s for a in rig.actuators) * speed_margin
    slow = 1.0
    t = np.arange(0.0, duration_s + GRID_S / 2, GRID_S)
    for _ in range(20):
        wave = np.einsum("kc,kct->tk", weights, np.sin(2 * math.pi * freqs[:, :, None] * slow * t + phases[:, :, None]))
        pose = _blend_from_centre(t, centre, centre + half * wave, min(1.0, duration_s / 4))
        top = _max_leg_speed(rig, t, pose)
        if top <= vmax:
            break
        slow *= 0.95 * vmax / top
    return make_trajectory(rig, "random", t, pose, speed_margin=speed_margin + 1e-6)


def sine_trajectory(rig, duration_s: float, *, speed_margin: float = 0.7, fill: float = 0.8) -> Trajectory:
    lo, hi = _workspace(rig)
    centre = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo) * fill
    freqs = np.array([0.2, 0.3, 0.25])
    t = np.arange(0.0, duration_s + GRID_S / 2, GRID_S)
    slow = 1.0
    vmax = min(a.max_speed_mm_s for a in rig.actuators) * speed_margin
    for _ in range(20):
        pose = _blend_from_centre(t, centre, centre + half * np.sin(2 * math.pi * freqs * slow * t[:, None]),
                                  min(1.0, duration_s / 4))
        top = _max_leg_speed(rig, t, pose)
        if top <= vmax:
            break
        slow *= 0.95 * vmax / top
    return make_trajectory(rig, "sine", t, pose, speed_margin=speed_margin + 1e-6)


def file_trajectory(rig, path: str | Path) -> Trajectory:
    path = Path(path)
    try:
        with path.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as exc:
        raise TrajectoryError(f"{path}: cannot read trajectory: {exc.strerror or exc}") from None
    need = ("t_s", "x_mm", "y_mm", "gamma_deg")
    if not rows or any(k not in rows[0] for k in need):
        raise TrajectoryError(f"{path}: expected a CSV with columns {','.join(need)}")
    data = np.empty((len(rows), 4))
    for i, row in enumerate(rows):
        try:
            data[i] = [float(row[k]) for k in need]
        except (TypeError, ValueError):
            raise TrajectoryError(f"{path}: row {i + 2}: not a number in {dict((k, row[k]) for k in need)}") from None
    if np.any(np.diff(data[:, 0]) <= 0):
        i = int(np.flatnonzero(np.diff(data[:, 0]) <= 0)[0])
        raise TrajectoryError(f"{path}: row {i + 3}: t_s must increase")
    data[:, 0] -= data[0, 0]
    t = np.arange(0.0, data[-1, 0] + GRID_S / 2, GRID_S)
    pose = np.stack([np.interp(t, data[:, 0], data[:, k]) for k in (1, 2, 3)], axis=1)
    pose[:, 2] = np.radians(pose[:, 2])
    return make_trajectory(rig, "file", t, pose, source=str(path))


def trajectory_from_spec(rig, spec: str, duration_s: float, seed: int = 0) -> Trajectory:
    """`random`, `sine` or `file:PATH` (the file's own duration applies)."""
    if spec == "random":
        return random_trajectory(rig, duration_s, seed)
    if spec == "sine":
        return sine_trajectory(rig, duration_s)
    if spec.startswith("file:"):
        return file_trajectory(rig, spec[5:])
    raise TrajectoryError(f"trajectory {spec!r}: expected random, sine or file:PATH")
