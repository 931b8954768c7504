"""The live-versus-replay check: the replayed estimates against the /estimate/live values the
session recorded, sample for sample, with the configuration the live session ran with. Replay
must reproduce exactly what the live session computed (same decoder, same estimators)."""

from __future__ import annotations

import numpy as np

from hil.core.estimation.pipeline import STATUS_NR_NOT_CONVERGED, estimate_batch
from hil.host.recorded import RecordedMessages, nan_if_null
from hil.host.recorded_samples import DecodedSamples
from hil.host.replay_estimators import EstimatorRun


# /estimate/live method names of recordings made before the LLS estimators had one name each
OLD_LIVE_METHODS = {"lls_13": "lls2", "lls_123": "lls3"}


def compare_live(recorded: RecordedMessages, live_config, run: EstimatorRun, config, rig,
                 samples: DecodedSamples) -> dict | None:
    """Replayed values against /estimate/live, sample for sample, with the configuration
    the live session used (re-estimated with it when replay was given another one)."""
    if not recorded.live_estimates or live_config is None:
        return None
    if live_config == config:
        est = run.by_filter[config.filter]
        nr_est = next(e for e in run.by_filter.values() if e.nr_x_mm is not None)
    else:
        est = nr_est = estimate_batch(rig, live_config, samples.t_us, samples.imu_raw.reshape(-1, len(rig.imus), 6),
                                      samples.pot_raw)
    config = live_config
    row_of = {int(t): i for i, t in enumerate(samples.t_us)}
    tracks = {name: np.column_stack([tr.x_mm, tr.y_mm, tr.gamma_deg]) for name, tr in est.lls.items()}
    tracks["nr"] = np.column_stack([nr_est.nr_x_mm, nr_est.nr_y_mm, nr_est.nr_gamma_deg])
    compared, missing, max_diff, invalid = 0, 0, 0.0, 0
    # NR's residual, where the recording has it (after issue 15's item 8): NaN on both sides agrees
    residual = nr_est.nr_residual_mm
    res = {"compared": 0, "max_abs_diff_mm": 0.0, "validity_differs": 0}
    per_method: dict[str, int] = {}
    for msg in recorded.live_estimates:
        i = row_of.get(int(msg["t_us"]))
        method = OLD_LIVE_METHODS.get(msg["method"], msg["method"])
        track = tracks.get(method)
        if i is None or track is None:
            missing += 1
            continue
        live = np.array([nan_if_null(msg["x_mm"]), nan_if_null(msg["y_mm"]), nan_if_null(msg["gamma_deg"])])
        replayed = track[i]
        if method == "nr" and "residual_mm" in msg and residual is not None:
            a, b = nan_if_null(msg["residual_mm"]), float(residual[i])
            res["compared"] += 1
            if np.isnan(a) != np.isnan(b):
                res["validity_differs"] += 1
            elif not np.isnan(a):
                res["max_abs_diff_mm"] = max(res["max_abs_diff_mm"], abs(a - b))
        if method == "nr" and int(msg.get("status") or 0) & STATUS_NR_NOT_CONVERGED:
            # recordings made before issue 15 kept an unconverged NR iterate (flagged); replay's is NaN
            live = np.full(3, np.nan)
        both_nan = np.isnan(live) & np.isnan(replayed)
        diff = np.where(both_nan, 0.0, np.abs(live - replayed))
        compared += 1
        if not np.all(np.isfinite(diff)):
            # a pose on one side only (e.g. NR converged live, not in a replay with another rig):
            # counted apart, so max_abs_diff stays a number metrics.json can hold
            invalid += 1
            continue
        max_diff = max(max_diff, float(diff.max()))
        per_method[method] = per_method.get(method, 0) + 1
    return {"filter": config.filter, "compared": compared, "unmatched": missing, "max_abs_diff": max_diff,
            "validity_differs": invalid, "methods": per_method, "nr_residual": res}
