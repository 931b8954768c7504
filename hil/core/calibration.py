"""Kinematic calibration: the joint positions and the potentiometers' calibration of a bench,
estimated from a session with ground-truth poses.

Pure functions over numpy arrays. The model of one potentiometer reading (what
hil.devices.emulator.pot_model emulates, and what a worn actuator does):

    ℓ_k = L_k(pose; joints) + o_k + g_k · (L_k − L_min,k) + ½ b_k · s_k

with L_k the kind's inverse kinematics (the true length, joint to joint) on the joint
coordinates being estimated, o_k the potentiometer's zero error, g_k its slope error, b_k the
play between potentiometer and rod and s_k = ±1 the direction the rod last moved (from the
ground truth's own lengths). The joint coordinates are every array field of the kind's
geometry whose name ends in `_mm` (planar 3-RPR: `base_joints_mm`, `platform_joints_mm`),
reached by `dataclasses.replace` as the emulator's `truth_geometry` does, so no kind is named
here. The unknowns are found by Levenberg–Marquardt (`scipy.optimize.least_squares`,
method "lm") from the nominal values.

Identifiability: the Jacobian's columns, each scaled to unit norm, must be well conditioned
(smallest singular value above `RANK_TOL` of the largest); otherwise the parameters that make
up the weak directions are named and nothing is returned. In the paper's narrow workspace the
legs turn by only some ±10°, so each potentiometer's zero is nearly the same unknown as its
joints' positions along the leg: from such a session the zeros must be held (`--fix offset`,
trusting the user's zero calibration) for the joints to be identifiable. A session along the
calibration trajectory (`hil run --trajectory calibration`, hil.core.excitation: the legs turn
over their whole reach) identifies everything together.

Readings whose rod held still (it moved less than `direction_threshold_mm` between the
neighbouring samples) are not fitted: the side of the play is unknown there. Neither are
readings more than `OUTLIER_SIGMAS` robust standard deviations off after the first fit. With ground truth in the base
frame every joint is observable in principle; a bench whose optical frame is set by its base
markers fixes one base joint instead (`fixed`, e.g. `base_joints_mm[1]`: the gauge).
Uncertainties are the square roots of the diagonal of s²·(JᵀJ)⁻¹ at the solution, s² the
residual variance: they assume independent residuals, so they are lower bounds when the
residuals are correlated in time (backlash, lag).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from hil.errors import HilError

# Numerically full rank is not enough: a direction of the unit-scaled Jacobian 1000 times
# weaker than the strongest amplifies the residuals' noise and model error a thousandfold into
# its parameters (the paper's workspace: the potentiometer zeros and the joints along each leg).
RANK_TOL = 1e-3
# A rod that came back less than this from its last extreme keeps the side of its play:
# simulation truth is exact (only the controller's dither, a few µm, is below it); optical
# truth needs about its noise (`--direction-threshold-mm`).
DIRECTION_THRESHOLD_MM = 0.01
# A rod holding still dithers by micrometres, and each reversal flips the side of its play
# (the reading jumps by the whole play) at instants the ground truth's samples cannot place:
# a reading whose rod moved less than DIRECTION_THRESHOLD_MM between its neighbouring samples
# has an unknown side and is left out. In a two-minute session with dwells such readings were
# 4 % of the whole; left in, they pulled the weakest directions (a zero against its leg's
# joints) by tenths of a millimetre.
# A reading further than this many robust standard deviations (1.4826 × the median absolute
# residual, per actuator) from the first fit is left out of the second: a side the rest test
# missed, a glitch.
OUTLIER_SIGMAS = 4.0
_AXES = "xyz"
POT_GROUPS = ("offset", "gain", "backlash")
_UNITS = {"offset": "mm", "gain": "", "backlash": "mm"}


class CalibrationError(HilError):
    """A calibration that cannot be done: no data, no convergence, unidentifiable parameters."""


@dataclass(frozen=True)
class Parameter:
    name: str  # `base_joints_mm[1].x`, `offset[2]` (1-based, as the rig file's order)
    unit: str  # "mm" or "" (relative)
    nominal: float


@dataclass(frozen=True)
class CalibrationResult:
    parameters: tuple[Parameter, ...]  # the free parameters, in `values` order
    values: np.ndarray  # estimates
    std: np.ndarray  # 1-σ uncertainties
    fixed: tuple[str, ...]  # parameters held at their nominal value
    geometry: object  # the calibrated mechanism (the kind's geometry)
    offset_mm: np.ndarray  # (n_act,) potentiometer zero errors
    gain: np.ndarray  # (n_act,) relative slope errors
    backlash_mm: np.ndarray  # (n_act,) play
    rms_before_mm: np.ndarray  # (n_act,) residual rms with the nominal rig
    rms_after_mm: np.ndarray  # (n_act,) residual rms after calibration (both over the fitted readings)
    samples: int  # samples with ground truth and readings
    readings_fitted: int  # of samples × actuators: the rest held still (play's side unknown) or were outliers
    iterations: int
    condition: float  # largest / smallest singular value of the scaled Jacobian

    def table(self) -> list[dict]:
        return [{"parameter": p.name, "unit": p.unit, "nominal": p.nominal, "estimate": float(v),
                 "std": float(s), "change": float(v - p.nominal)}
                for p, v, s in zip(self.parameters, self.values, self.std)]


def joint_fields(mechanism) -> list[str]:
    """The geometry's joint coordinate fields: array fields whose names end in `_mm`."""
    return [f.name for f in dataclasses.fields(mechanism)
            if f.init and f.name.endswith("_mm") and np.ndim(getattr(mechanism, f.name)) >= 1]


def rod_directions(lengths_mm: np.ndarray, threshold_mm: float = DIRECTION_THRESHOLD_MM) -> np.ndarray:
    """±1 (N, n_act): the direction each rod last moved, from its lengths along the session
    (the side of the play; +1 before the first move, as the emulator starts).

    A reversal counts once the rod has come back more than `threshold_mm` from its last
    extreme (ground-truth noise must not flip the side), and is dated back to that extreme,
    where the motion really turned."""
    lengths = np.asarray(lengths_mm, dtype=float)
    out = np.ones_like(lengths)
    for k in range(lengths.shape[1]):
        col = lengths[:, k]
        side, extreme, at = 1.0, col[0], 0
        for i in range(1, len(col)):
            v = col[i]
            if (v - extreme) * side >= 0:  # a pause at the extreme: the turn comes after it
                extreme, at = v, i
            elif (extreme - v) * side > threshold_mm:
                side = -side
                out[at + 1:i, k] = side
                extreme, at = v, i
            out[i, k] = side
    return out


def _parameters(mechanism, n_act: int, backlash: bool):
    params = []
    for field in joint_fields(mechanism):
        value = np.asarray(getattr(mechanism, field), dtype=float)
        rows = value.reshape(-1, value.shape[-1])
        for i, row in enumerate(rows):
            for j, v in enumerate(row):
                params.append(Parameter(f"{field}[{i + 1}].{_AXES[j]}", "mm", float(v)))
    for group in POT_GROUPS if backlash else POT_GROUPS[:2]:
        for k in range(n_act):
            params.append(Parameter(f"{group}[{k + 1}]", _UNITS[group], 0.0))
    return params


def _matches(name: str, pattern: str) -> bool:
    # `base_joints_mm[1]` fixes both coordinates of the joint, `gain` every gain
    return name == pattern or name.startswith(pattern + ".") or name.startswith(pattern + "[")


def check_fixed(names, fixed) -> None:
    """CalibrationError naming every parameter group when a `fixed` pattern matches none of `names`."""
    for pattern in fixed:
        if not any(_matches(n, pattern) for n in names):
            raise CalibrationError(f"--fix {pattern}: no such parameter; the parameters are "
                                   f"{', '.join(_groups(names))}")


def parameter_names(mechanism, n_act: int, backlash: bool = True) -> list[str]:
    return [p.name for p in _parameters(mechanism, n_act, backlash)]


def calibrate(mechanism, poses, measured_mm, min_length_mm, *, fixed=(), backlash: bool = True,
              direction_threshold_mm: float = DIRECTION_THRESHOLD_MM, max_evaluations: int = 200) -> CalibrationResult:
    """Estimate the joint coordinates and potentiometer errors from ground-truth `poses`
    (N, n_pose; mm, rad) and the potentiometer lengths `measured_mm` (N, n_act) that the
    nominal rig's counts-to-length mapping gives; `min_length_mm` (n_act,) that mapping's zero.
    Rows with a non-finite pose or length are left out. `fixed`: parameter names or prefixes
    (`base_joints_mm[1]`, `backlash`) held at their nominal values."""
    from scipy.optimize import least_squares  # scipy takes ~1 s to import: only calibration pays

    poses = np.asarray(poses, dtype=float)
    measured = np.asarray(measured_mm, dtype=float)
    lmin = np.asarray(min_length_mm, dtype=float)
    keep = np.all(np.isfinite(poses), axis=1) & np.all(np.isfinite(measured), axis=1)
    poses, measured = poses[keep], measured[keep]
    n_act = measured.shape[1] if measured.ndim == 2 else 0
    params = _parameters(mechanism, n_act, backlash)
    names = [p.name for p in params]
    check_fixed(names, fixed)
    free = [i for i, n in enumerate(names) if not any(_matches(n, p) for p in fixed)]
    if len(poses) <= len(free):
        raise CalibrationError(f"{len(poses)} samples with ground truth and potentiometer readings for "
                               f"{len(free)} parameters: a calibration needs more samples than parameters")
    nominal_lengths = mechanism.inverse(poses).actuators
    directions = rod_directions(nominal_lengths, direction_threshold_mm)  # rebound after the first fit
    fields = joint_fields(mechanism)
    shapes = [np.shape(getattr(mechanism, f)) for f in fields]
    sizes = [int(np.prod(s)) for s in shapes]
    theta0 = np.array([p.nominal for p in params])

    def unpack(x_free):
        theta = theta0.copy()
        theta[free] = x_free
        changes, at = {}, 0
        for f, shape, size in zip(fields, shapes, sizes):
            changes[f] = theta[at:at + size].reshape(shape)
            at += size
        pots = theta[at:].reshape(-1, n_act)
        play = pots[2] if backlash else np.zeros(n_act)
        return changes, pots[0], pots[1], play

    def model(x_free):
        changes, offset, gain, play = unpack(x_free)
        geometry = dataclasses.replace(mechanism, **changes)
        lengths = geometry.inverse(poses).actuators
        return lengths + offset + gain * (lengths - lmin) + 0.5 * play * directions, geometry, lengths

    # (N, n_act): the readings fitted
    use = _moving(nominal_lengths, direction_threshold_mm) if backlash else np.ones(measured.shape, dtype=bool)

    def residuals(x_free):
        r = (measured - model(x_free)[0])[use]
        return np.where(np.isfinite(r), r, 1e3)  # an unassemblable pose: far off, not NaN

    x0 = theta0[free]
    rms_before = _rms(measured - model(x0)[0], use)
    result = least_squares(residuals, x0, method="lm", x_scale="jac", max_nfev=max_evaluations * (len(free) + 1))
    evaluations = result.nfev
    if result.success:
        if backlash:
            # the rods turn where the true lengths do: the play's sides again from the fitted
            # geometry's lengths (the nominal ones turn a sample early or late here and there)
            directions = rod_directions(model(result.x)[2], direction_threshold_mm)
        r = np.where(use, measured - model(result.x)[0], np.nan)
        sigma = 1.4826 * np.nanmedian(np.abs(r - np.nanmedian(r, axis=0)), axis=0)
        outlier = np.abs(r) > OUTLIER_SIGMAS * np.maximum(sigma, 1e-9)
        if (use & ~outlier).sum() > len(free):
            use = use & ~outlier
        result = least_squares(residuals, result.x, method="lm", x_scale="jac",
                               max_nfev=max_evaluations * (len(free) + 1))
        evaluations += result.nfev
    jac = result.jac
    norms = np.linalg.norm(jac, axis=0)
    free_names = [names[i] for i in free]
    dead = [n for n, v in zip(free_names, norms) if not v > 0]
    if dead:
        raise CalibrationError(f"unidentifiable: the data do not depend on {', '.join(dead)}; fix them with --fix")
    _, sv, vt = np.linalg.svd(jac / norms, full_matrices=False)
    condition = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    weak = np.flatnonzero(sv < RANK_TOL * sv[0])
    if weak.size:
        involved = sorted({free_names[j] for k in weak for j in np.flatnonzero(np.abs(vt[k]) > 0.2)},
                          key=free_names.index)
        raise CalibrationError(f"rank-deficient (rank {sv.size - weak.size} of {sv.size} at {RANK_TOL:g} of the "
                               f"largest singular value; condition {condition:.3g}): unidentifiable together: "
                               f"{', '.join(involved)}; record a longer session along `hil run --trajectory "
                               "calibration` (the legs turning over their whole reach tell each zero from its "
                               "joints), or hold some of them with --fix (e.g. --fix offset: the potentiometer "
                               "zeros; --fix base_joints_mm[1]: the gauge)")
    if not result.success:
        raise CalibrationError(f"Levenberg-Marquardt did not converge after {result.nfev} evaluations: {result.message}")
    dof = max(result.fun.size - len(free), 1)
    s2 = float(np.sum(result.fun ** 2) / dof)
    cov = np.linalg.inv(jac.T @ jac) * s2
    changes, offset, gain, play = unpack(result.x)
    geometry = model(result.x)[1]
    return CalibrationResult(
        parameters=tuple(params[i] for i in free), values=result.x.copy(), std=np.sqrt(np.diag(cov)),
        fixed=tuple(n for n in names if n not in free_names), geometry=geometry, offset_mm=offset.copy(),
        gain=gain.copy(), backlash_mm=play.copy(), rms_before_mm=rms_before,
        rms_after_mm=_rms(measured - model(result.x)[0], use), samples=int(len(poses)),
        readings_fitted=int(use.sum()), iterations=int(evaluations), condition=condition)


def _moving(lengths: np.ndarray, threshold_mm: float) -> np.ndarray:
    """(N, n_act) bool: the rod moved more than `threshold_mm` between the samples either side
    (the first and last sample: with their one neighbour), so the side of its play is known."""
    padded = np.vstack([lengths[:1], lengths, lengths[-1:]])
    return np.abs(padded[2:] - padded[:-2]) > threshold_mm


def _rms(residual: np.ndarray, use: np.ndarray) -> np.ndarray:
    """(n_act,) the rms of each actuator's residuals over its fitted readings."""
    r = np.where(use, residual, 0.0)
    return np.sqrt(np.sum(r ** 2, axis=0) / np.maximum(use.sum(axis=0), 1))


def _groups(names: list[str]) -> list[str]:
    """`base_joints_mm[1..3].x|y`-style summary of parameter names, for messages."""
    heads = dict.fromkeys(n.split("[")[0] for n in names)
    out = []
    for h in heads:
        count = len({n.split("]")[0] for n in names if n.split("[")[0] == h})
        out.append(f"{h}[1..{count}]")
    return out


def corrected_pot_mapping(min_length_mm, stroke_mm, offset_mm, gain):
    """The rig file's counts-to-length mapping (min_length_mm, stroke_mm per actuator) that
    undoes a potentiometer's zero and slope errors: with ℓ = L + o + g·(L − L_min), the true
    length L = L_min + (ℓ − L_min − o)/(1 + g), i.e. zero L_min − o/(1 + g) and stroke
    stroke/(1 + g)."""
    lmin, stroke = np.asarray(min_length_mm, float), np.asarray(stroke_mm, float)
    scale = 1.0 + np.asarray(gain, float)
    return lmin - np.asarray(offset_mm, float) / scale, stroke / scale
