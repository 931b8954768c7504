"""The paper's claims beside a session's values (issue 15, item 3): the measured values are the
session's own statistics recomputed here from its error arrays, the verdicts follow the paper's
ranges, and the report, metrics.json and `hil bench fidelity` read one table."""

import json
import re

import numpy as np
import pytest

from hil.core.estimation.config import DEFAULT_KIND
from hil.core.evaluation import paper_claims
from hil.core.evaluation.paper_claims import CLAIMS, INSIDE, NOT_MEASURED, OUTSIDE, paper_comparison
from hil.perf import fidelity
from hil.report import write_report
from tests.report.synthetic_session import synthetic_session


@pytest.fixture(scope="module")
def session():
    return synthetic_session(seed=3)


def _rows(metrics, kind=DEFAULT_KIND):
    return {r["claim"]: r for r in paper_comparison(metrics, kind)}


def test_measured_values_are_the_sessions_statistics_recomputed_from_its_errors(session):
    rows = _rows(session.metrics)
    nr_x = session.poses["nr"][:, 0] - session.truth_pose[:, 0]
    assert rows["NR x, 99.3 %"]["measured"] == pytest.approx(list(np.percentile(nr_x, [0.35, 99.65])), abs=1e-9)
    assert rows["NR x, 50 % box"]["measured"] == pytest.approx(list(np.percentile(nr_x, [25, 75])), abs=1e-9)
    gamma = session.poses["lls2_kalman"][:, 2] - session.truth_pose[:, 2]
    assert rows["LLS-2 Kalman γ, 99.3 %"]["measured"] == pytest.approx(
        list(np.percentile(gamma, [0.35, 99.65])), abs=1e-9)
    length_err = session.lengths_mm - session.truth_lengths_mm
    lo, hi = np.percentile(length_err, [0.35, 99.65], axis=0)
    assert rows["length errors"]["measured"] == pytest.approx([lo.min(), hi.max()], abs=1e-9)

    def rmse(method, col):
        e = session.poses[method][:, col] - session.truth_pose[:, col]
        return np.sqrt(np.mean(e * e))

    assert rows["fusion cuts the y RMSE"]["measured"] == pytest.approx(
        100 * (1 - rmse("lls2_kalman", 1) / rmse("lls2_accel", 1)), abs=1e-9)
    err = {f: a - session.truth_angles_deg for f, a in session.angles_deg.items()}
    var = {f: np.var(e, axis=0) for f, e in err.items()}
    cuts = np.concatenate([100 * (1 - var[f] / var["accel"]) for f in ("complementary", "kalman")])
    assert rows["filtered vs accel-only variance"]["measured"] == pytest.approx([cuts.min(), cuts.max()], abs=1e-9)
    assert rows["accel-only variance"]["measured"] == pytest.approx([var["accel"].min(), var["accel"].max()],
                                                                    abs=1e-9)
    # the synthetic accelerometer angles have σ = 4°: variance 16 °², inside the paper's 9.15-32.43
    assert rows["accel-only variance"]["verdict"] == INSIDE


def test_verdict_is_inside_only_when_both_ends_are_within_the_papers_range():
    claim = next(c for c in CLAIMS if c.name == "NR y, 99.3 %")  # paper −4…7 mm
    assert paper_claims.verdict(claim, (-4.0, 7.0)) == INSIDE
    assert paper_claims.verdict(claim, (-4.01, 3.0)) == OUTSIDE
    assert paper_claims.verdict(claim, (0.0, 7.01)) == OUTSIDE
    assert paper_claims.verdict(claim, None) == NOT_MEASURED


def test_delays_are_judged_against_the_papers_one_and_two_and_a_half_samples(session):
    metrics = json.loads(json.dumps(session.metrics))
    for filt, delay in (("complementary", 1.2), ("kalman", 1.9)):
        for d in metrics["delay"][filt].values():
            d["samples"] = delay
    rows = _rows(metrics)
    assert rows["complementary delay"]["measured"] == pytest.approx(1.2)
    assert rows["complementary delay"]["verdict"] == INSIDE  # 1 ± 0.5
    assert rows["Kalman delay"]["verdict"] == OUTSIDE  # 2.5 ± 0.5
    for d in metrics["delay"]["kalman"].values():
        d["samples"] = None  # no delay measured for any body
    assert _rows(metrics)["Kalman delay"]["verdict"] == NOT_MEASURED


def test_table2_rate_of_the_sessions_work_mode_is_compared_where_the_session_has_one(session):
    assert not any(r["where"] == "Table 2" for r in paper_comparison(session.metrics, DEFAULT_KIND))
    metrics = json.loads(json.dumps(session.metrics))
    metrics["source"]["work_mode"] = 4  # Table 2 row 4: 57.85 Hz
    metrics["sampling"]["rate_hz"] = 57.0
    row = _rows(metrics)["sampling rate, Table 2 row 4 (#1 + #2 + length control)"]
    assert (row["measured"], row["unit"], row["verdict"]) == (57.0, "Hz", INSIDE)
    metrics["sampling"]["rate_hz"] = 40.0
    assert _rows(metrics)["sampling rate, Table 2 row 4 (#1 + #2 + length control)"]["verdict"] == OUTSIDE


def test_a_kind_the_paper_is_not_about_gets_no_comparison(session):
    assert paper_comparison(session.metrics, "stewart_6ups") is None
    assert paper_claims.with_paper_comparison(session.metrics, "stewart_6ups") is session.metrics


def test_report_table_and_metrics_json_carry_the_same_rows(session, tmp_path):
    write_report([session], tmp_path)
    doc = json.loads((tmp_path / "metrics.json").read_text())
    md = (tmp_path / "report.md").read_text()
    assert [r["claim"] for r in doc["paper_comparison"]] == [c.name for c in CLAIMS]
    table = md[md.index("**Reproduction of the paper's figures"):]
    for row in doc["paper_comparison"]:
        line = next(l for l in table.splitlines() if l.startswith(f"| {row['claim']} |"))
        assert line.endswith(f"| {row['verdict']} |")
    n_inside = sum(r["verdict"] == INSIDE for r in doc["paper_comparison"])
    assert re.search(rf"\*\*Reproduction of the paper's figures: {n_inside} of \d+ measured claims", md)


def test_bench_fidelity_counts_seeds_inside_with_the_same_claims(session):
    assert fidelity.CLAIMS is CLAIMS
    verdicts = _rows(session.metrics)
    result = fidelity.evaluate([session.metrics, session.metrics])
    for c in result["claims"]:
        assert c["inside"] == (2 if verdicts[c["claim"]]["verdict"] == INSIDE else 0)
