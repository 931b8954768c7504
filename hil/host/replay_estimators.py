"""Replay's estimator orchestration: every orientation filter, LLS on every configured leg set
and NR over the decoded samples, in batch form (`hil.core.estimation.pipeline`, the same
estimators the live session streams), with their poses in the kind's edge units, and the one-line
summary of the configuration that produced them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hil.core.estimation.config import DEFAULT_KALMAN_VARIANT, FILTERS
from hil.core.estimation.pipeline import estimate_batch, pose_method_name
from hil.core.evaluation.errors import POSE_AXES
from hil.core.kinematics.interface import pose_names, pose_to_edge
from hil.host.recorded import ReplayError
from hil.host.recorded_samples import DecodedSamples


def edge_pose(mech, pose, x_mm, y_mm, gamma_deg) -> np.ndarray:
    """(N, n_pose) edge-unit pose of one estimate, columns `pose_names(mech)`: the estimator's own
    x/y/γ views where they are the whole pose (the planar kind, whose LLS γ is the filtered
    platform angle itself, so its numbers stay bit for bit), else `pose_to_edge` of its mm + rad pose."""
    if pose_names(mech) == POSE_AXES:
        return np.column_stack([x_mm, y_mm, gamma_deg])
    return pose_to_edge(mech, pose)


@dataclass
class EstimatorRun:
    angles_deg: dict  # filter -> (N, n_angles), columns Estimates.angle_names
    poses: dict  # method -> (N, n_pose) edge units, columns pose_names(kind)
    lengths_mm: np.ndarray  # (N, n_act) potentiometer lengths
    rate_dps: np.ndarray  # (N, n_angles) body angle rates
    by_filter: dict  # filter -> hil.core.estimation.pipeline.Estimates


ATTITUDE_3D = "mahony"  # the angles and poses of the 3-D attitude filter on a spatial platform


def run_estimators(rig, config, samples: DecodedSamples) -> EstimatorRun:
    """Every orientation filter, LLS on every configured leg set, and NR, in batch form; on a
    spatial platform also the 3-D attitude filter (`ATTITUDE_3D`)."""
    imu_raw = samples.imu_raw.reshape(-1, len(rig.imus), 6)
    angles, poses, by_filter = {}, {}, {}
    nr_est = None
    for filt in FILTERS:
        # NR depends on the lengths only: computed once, with the configured filter's run.
        with_pots = filt == config.filter
        est = estimate_batch(rig, config.with_(filter=filt), samples.t_us, imu_raw,
                             samples.pot_raw if with_pots else None)
        by_filter[filt] = est
        angles[filt] = est.angle_deg
        for track in est.lls.values():
            poses[pose_method_name(track.legs, filt)] = edge_pose(rig.mechanism, track.pose, track.x_mm, track.y_mm,
                                                                  track.gamma_deg)
        if with_pots:
            nr_est = est
    if config.attitude != "mahony" and any(b.angles == ("roll", "pitch") for b in rig.mechanism.bodies):
        # the 3-D attitude filter (Mahony) on a spatial platform beside the per-angle filters, the
        # legs with the configured filter (issue 11's comparison); a configuration that already
        # sets it has it in every filter's run
        est = estimate_batch(rig, config.with_(attitude="mahony"), samples.t_us, imu_raw, None)
        angles[ATTITUDE_3D] = est.angle_deg
        for track in est.lls.values():
            poses[pose_method_name(track.legs, ATTITUDE_3D)] = edge_pose(rig.mechanism, track.pose, track.x_mm,
                                                                         track.y_mm, track.gamma_deg)
    poses["nr"] = edge_pose(rig.mechanism, nr_est.pose["nr"], nr_est.nr_x_mm, nr_est.nr_y_mm, nr_est.nr_gamma_deg)
    return EstimatorRun(angles, poses, nr_est.pot_lengths_mm, by_filter[config.filter].rate_dps, by_filter)


def platform_angle_column(mech) -> int:
    """The column of the platform's first body angle (the planar γ) among the body angles."""
    col = 0
    for body in mech.bodies:
        if body.role == "platform":
            return col
        col += len(body.angles)
    raise ReplayError(f"rig kind {mech.kind} declares no platform body")


def config_summary(config, origin: str, axes=POSE_AXES) -> str:
    """One line of the configuration; `axes`: the kind's pose edge names (the NR guess's units)."""
    def nums(values):
        return "/".join(f"{v:g}" for v in values)

    q = "; ".join(f"({a:g}, {b:g})" for a, b in config.kalman_q)
    sets = ", ".join("{" + ",".join(map(str, s)) + "}" for s in config.lls_leg_sets)
    guess = ", ".join(f"{v:g}°" if name.endswith("_deg") else f"{v:g} mm"
                      for v, name in zip(config.nr_initial_guess, axes))
    # the default variant's line reads as before; another one is named (issue 15, item 6)
    kalman = "Kalman" if config.kalman_variant == DEFAULT_KALMAN_VARIANT else f"Kalman ({config.kalman_variant} variant)"
    return (f"{origin}: complementary τ = {nums(config.tau)}; {kalman} diag Q = {q}, R = {nums(config.kalman_r)}; "
            f"LLS legs {sets}; NR {config.nr_iterations} iterations from ({guess})")
