"""Fit the orientation filters' parameters to ground truth (the paper's Section 3.2).

The paper determined τ of the complementary filter, eq. (4), and Q, R of the Kalman filter,
eqs. (5)-(6), "by minimizing the error between the measured orientations and the ground
truth using a Levenberg-Marquardt algorithm". Here scipy's `least_squares(method="lm")`
(MINPACK) minimises the same residual: filtered angle minus true angle, per IMU, running the
very filter implementation replay uses, so the fitted values mean what the estimators do.

Identifiability: the Kalman filter's output depends on Q and R only through their ratio
(scaling both scales P, and the gain K = P⁻Hᵀ/S does not change), so an error-to-truth fit
cannot give both. R is the accelerometer angle's measurement-noise variance, which the ground
truth measures directly: R = var(φ_acc − φ_true). With R fixed, the two diagonal entries of Q
(angle and gyro-bias random walks) set the two steady-state gains and are fitted by LM.
τ is fitted on the logit scale and Q on the log scale, so the unconstrained LM iterates stay
inside τ ∈ (0, 1) and Q > 0.

Each Kalman variant (hil.core.estimation.config.KALMAN_VARIANTS) is fitted as itself: the
configuration's `kalman_variant` picks the filter the fit runs, so the Q written means what that
variant does with it (per sample, or per second for "arduino").
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hil.errors import HilError
from hil.core.estimation.complementary import complementary_batch
from hil.core.estimation.config import DEFAULT_KALMAN_VARIANT
from hil.core.estimation.kalman import KalmanAngleFilter
from hil.core.evaluation.stats import wrap_deg

# What a fit needs. The filters' time constants are a few tenths of a second (tau = 0.93 at
# 57.85 Hz: 0.24 s), so a fit needs seconds of motion to see them, and every step: a lost
# sample is a longer integration step, and a session that lost many fits the gaps.
MIN_SPAN_S = 2.0
MIN_SAMPLES = 100  # with ground truth, per body, after the start-up transient
MAX_LOST_FRACTION = 0.2
SKIP_SAMPLES = 20  # the start-up transient (the filters start from the accelerometer angle)


class TuneError(HilError):
    """A session that cannot give a trustworthy fit; says what is missing and the minimum."""

# run(accel_deg, rate_dps, dt_s, tau) -> filtered angle (deg)
ComplementaryRun = Callable[[np.ndarray, np.ndarray, np.ndarray, float], np.ndarray]
# run(accel_deg, rate_dps, dt_s, q_angle, q_bias, r) -> filtered angle (deg)
KalmanRun = Callable[[np.ndarray, np.ndarray, np.ndarray, float, float, float], np.ndarray]


def kalman_run(p0_diag=(0.0, 0.0), variant: str = DEFAULT_KALMAN_VARIANT) -> KalmanRun:
    """The estimators' Kalman filter as a function of (Q, R). It runs the streaming form
    (`KalmanAngleFilter`, plain floats), which gives the batch form's numbers (tested in
    tests/estimation) forty times faster: a fit evaluates the filter dozens of times."""
    def run(accel_deg, rate_dps, dt_s, q_angle, q_bias, r):
        if np.ndim(accel_deg) == 2:  # a body's angles (N, k), each filtered on its own
            return np.column_stack([run(a, w, dt_s, q_angle, q_bias, r)
                                    for a, w in zip(np.asarray(accel_deg).T, np.asarray(rate_dps).T)])
        f = KalmanAngleFilter((q_angle, q_bias), r, p0_diag, variant)
        update = f.update
        return np.fromiter((update(a, w, d) for a, w, d in zip(np.asarray(accel_deg, float).tolist(),
                            np.asarray(rate_dps, float).tolist(), np.asarray(dt_s, float).tolist())),
                           dtype=float, count=len(accel_deg))

    return run


@dataclass(frozen=True)
class ComplementaryFit:
    tau: float
    rmse_deg: float
    rmse_before_deg: float
    n: int
    evaluations: int


@dataclass(frozen=True)
class KalmanFit:
    q_angle: float
    q_bias: float
    r: float
    rmse_deg: float
    rmse_before_deg: float
    n: int
    evaluations: int


def _rmse(residual: np.ndarray) -> float:
    return float(math.sqrt(np.mean(residual * residual))) if residual.size else float("nan")


def _residual(filtered, truth_deg, keep) -> np.ndarray:
    return wrap_deg(np.asarray(filtered, dtype=float)[keep] - truth_deg[keep])


def _keep(truth_deg, skip: int) -> np.ndarray:
    keep = np.isfinite(truth_deg)
    keep[:skip] = False  # the filters start from the accelerometer angle; skip the transient
    if keep.sum() < 10:
        raise TuneError(f"only {int(keep.sum())} samples with ground truth after the first {skip}; cannot fit")
    return keep


def check_tunable(source, t_s, truth_angles_deg, samples: int, lost: int) -> None:
    """Refuse a session too short or too lossy for a fit, naming the figure and the minimum."""
    t = np.asarray(t_s, dtype=float)
    span = float(t[-1] - t[0]) if t.size > 1 else 0.0
    truth = np.asarray(truth_angles_deg, dtype=float)[SKIP_SAMPLES:]
    per_body = np.isfinite(truth).sum(axis=0) if truth.size else np.zeros(0, dtype=int)
    fewest = int(per_body.min()) if per_body.size else 0
    sent = samples + lost
    if sent and lost / sent > MAX_LOST_FRACTION:
        raise TuneError(f"{source}: too lossy to tune: {lost} of {sent} samples lost ({100 * lost / sent:.0f} %); "
                        f"hil tune needs at most {100 * MAX_LOST_FRACTION:.0f} % lost")
    if span < MIN_SPAN_S or fewest < MIN_SAMPLES:
        raise TuneError(f"{source}: too short to tune: {span:.2f} s, {fewest} samples with ground truth after "
                        f"the first {SKIP_SAMPLES}; hil tune needs at least {MIN_SPAN_S:g} s and {MIN_SAMPLES} samples")


def fit_complementary(accel_deg, rate_dps, dt_s, truth_deg, run: ComplementaryRun,
                      tau0: float = 0.93, skip: int = SKIP_SAMPLES) -> ComplementaryFit:
    """τ of eq. (4) minimising the filtered-angle error against ground truth (LM)."""
    truth = np.asarray(truth_deg, dtype=float)
    keep = _keep(truth, skip)

    def residual(u):
        tau = 1.0 / (1.0 + math.exp(-float(u[0])))
        return _residual(run(accel_deg, rate_dps, dt_s, tau), truth, keep)

    u0 = math.log(tau0 / (1.0 - tau0))
    before = _rmse(residual([u0]))
    from scipy.optimize import least_squares  # scipy takes ~1 s to import: only its callers pay, not `hil --help`

    sol = least_squares(residual, [u0], method="lm", x_scale=[1.0])
    tau = 1.0 / (1.0 + math.exp(-float(sol.x[0])))
    return ComplementaryFit(tau, _rmse(sol.fun), before, int(keep.sum()), int(sol.nfev))


def fit_kalman(accel_deg, rate_dps, dt_s, truth_deg, run: KalmanRun, q0=(0.001, 0.005),
               r: float | None = None, skip: int = SKIP_SAMPLES) -> KalmanFit:
    """Q (angle, bias) of eq. (5) by LM with R = var(accelerometer angle − truth) unless given."""
    truth = np.asarray(truth_deg, dtype=float)
    keep = _keep(truth, skip)
    if r is None:
        r = float(np.var(wrap_deg(np.asarray(accel_deg, dtype=float)[keep] - truth[keep])))

    def residual(logq):
        return _residual(run(accel_deg, rate_dps, dt_s, math.exp(logq[0]), math.exp(logq[1]), r), truth, keep)

    x0 = [math.log(q0[0]), math.log(q0[1])]
    before = _rmse(residual(x0))
    from scipy.optimize import least_squares  # scipy takes ~1 s to import: only its callers pay, not `hil --help`

    sol = least_squares(residual, x0, method="lm")
    return KalmanFit(math.exp(sol.x[0]), math.exp(sol.x[1]), float(r), _rmse(sol.fun), before,
                     int(keep.sum()), int(sol.nfev))


@dataclass(frozen=True)
class TuneResult:
    config: object  # the tuned EstimatorConfig
    complementary: tuple  # ComplementaryFit per body (leg1, leg2, leg3, platform)
    kalman: tuple  # KalmanFit per body


def body_columns(angle_names) -> list[list[int]]:
    """The body-angle columns of each body, in body order: a body's angles are named `body` (its
    one angle) or `body.angle` (hil.core.estimation.pipeline.Estimates.angle_names)."""
    bodies: dict[str, list[int]] = {}
    for k, name in enumerate(angle_names):
        bodies.setdefault(name.split(".", 1)[0], []).append(k)
    return list(bodies.values())


def tune_config(base_config, angle_acc_deg, rate_dps, dt_s, truth_angles_deg, angle_names=None) -> TuneResult:
    """Fit τ and (Q, R) of every body for `base_config`'s Kalman variant; everything else is
    kept from `base_config`.

    Arrays are (N, n_angles), columns `angle_names` (by default one angle per body: the planar
    leg1, leg2, leg3, platform), aligned on the samples; `truth_angles_deg` holds NaN where
    there is no ground truth. A body with several angles (a U joint's u1 and u2) has one τ and
    one (Q, R), fitted to all of its angles at once.
    """
    run_c = _complementary_run()
    run_k = kalman_run(base_config.kalman_p0, base_config.kalman_variant)
    comp, kal = [], []
    n_angles = np.shape(angle_acc_deg)[1]
    columns = [[k] for k in range(n_angles)] if angle_names is None else body_columns(angle_names)
    for j, cols in enumerate(columns):
        pick = cols[0] if len(cols) == 1 else cols  # one angle: the 1-D form, as ever
        acc, rate, truth = angle_acc_deg[:, pick], rate_dps[:, pick], truth_angles_deg[:, pick]
        comp.append(fit_complementary(acc, rate, dt_s, truth, run_c, tau0=base_config.tau[j]))
        kal.append(fit_kalman(acc, rate, dt_s, truth, run_k, q0=base_config.kalman_q[j]))
    tau = tuple(min(f.tau, 0.999999) for f in comp)
    config = base_config.with_(tau=tau, kalman_q=tuple((f.q_angle, f.q_bias) for f in kal),
                               kalman_r=tuple(f.r for f in kal))
    return TuneResult(config, tuple(comp), tuple(kal))


def _complementary_run() -> ComplementaryRun:
    return complementary_batch
