"""One name per LLS estimator: Estimates.lls, /estimate/live, metrics.json and the report agree,
and a recording made under the old leg-set names (lls_13, lls_123) still compares with replay."""

from types import SimpleNamespace

import numpy as np

from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.pipeline import leg_set_name, pose_method_name
from hil.core.evaluation.metrics import pose_method_names
from hil.host.live_check import compare_live
from hil.report.tables import HEADLINE_METHODS


def test_the_papers_leg_sets_have_the_papers_names_and_others_are_named_by_their_legs():
    assert leg_set_name((1, 3)) == "lls2" and leg_set_name([3, 1]) == "lls2"
    assert leg_set_name((1, 2, 3)) == "lls3"
    assert leg_set_name((2, 3)) == "lls_23" and leg_set_name((1, 3, 5)) == "lls_135"


def test_metrics_and_report_use_the_estimators_names():
    config = EstimatorConfig()
    estimators = {leg_set_name(legs) for legs in config.lls_leg_sets}
    assert estimators == {"lls2", "lls3"}
    names = pose_method_names()
    assert names == [pose_method_name(legs, f) for legs in config.lls_leg_sets
                     for f in ("accel", "complementary", "kalman")] + ["nr"]
    assert set(HEADLINE_METHODS) <= set(names)
    assert all(n == "nr" or n.split("_")[0] in estimators for n in names)


def _run(n):
    t = np.arange(n, dtype=np.int64) * 5000
    track = SimpleNamespace(x_mm=np.linspace(200, 210, n), y_mm=np.full(n, 150.0), gamma_deg=np.full(n, 30.0))
    est = SimpleNamespace(lls={"lls2": track, "lls3": track}, nr_x_mm=track.x_mm, nr_y_mm=track.y_mm,
                          nr_gamma_deg=track.gamma_deg, nr_residual_mm=np.zeros(n))
    return t, track, SimpleNamespace(by_filter={"kalman": est})


def _live(t, track, names):
    return [{"t_us": int(t[i]), "method": name, "x_mm": float(track.x_mm[i]), "y_mm": float(track.y_mm[i]),
             "gamma_deg": float(track.gamma_deg[i])} for name in names for i in range(len(t))]


def test_an_old_recordings_live_estimates_compare_under_the_new_names():
    config = EstimatorConfig()
    t, track, run = _run(20)
    for names in (("lls_13", "lls_123", "nr"), ("lls2", "lls3", "nr")):
        recorded = SimpleNamespace(live_estimates=_live(t, track, names))
        out = compare_live(recorded, config, run, config, None, SimpleNamespace(t_us=t))
        assert out["unmatched"] == 0 and out["compared"] == 60 and out["max_abs_diff"] == 0.0
        assert out["methods"] == {"lls2": 20, "lls3": 20, "nr": 20}
