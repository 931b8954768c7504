"""NR's status in the outputs (issue 15, item 8): the estimates CSV's nr_status column, metrics.json's
nr_status section and the report's note say the same, the unconverged count is the estimator's own
flag, and the recording's live NR estimates carry the same flag as replay computes."""

import csv
import json

import numpy as np
import pytest

from hil.core.estimation.chain import STATUS_NR_NOT_CONVERGED
from hil.core.evaluation.nr_track import NR_NOT_CONVERGED, NR_STATUS_NAMES
from hil.host.mcap_json import read_topics
from hil.host.replay import replay_session
from hil.host.replay_outputs import write_replay_outputs
from hil.report import write_report


@pytest.fixture(scope="module")
def replayed(emulated_session, tmp_path_factory):
    out = tmp_path_factory.mktemp("nr_status")
    result = replay_session(emulated_session, truth="simulation")
    write_replay_outputs(result, out)
    return result, out


def test_csv_column_metrics_and_estimator_flag_agree(replayed):
    result, out = replayed
    with open(out / "estimates.csv", newline="") as fh:
        codes = np.array([int(float(row["nr_status"])) for row in csv.DictReader(fh)])
    np.testing.assert_array_equal(codes, result.session.nr_status)
    section = json.loads((out / "metrics.json").read_text())["nr_status"]
    assert section["samples"] == codes.size
    for code, name in NR_STATUS_NAMES.items():
        if name != "ok":
            assert section[name]["samples"] == int(np.sum(codes == code))
    est = result.estimates.by_filter[result.config.filter]
    np.testing.assert_array_equal(codes == NR_NOT_CONVERGED, ~est.nr_converged)
    assert 0 < section["checked_against_all_modes"] <= codes.size


def test_report_states_the_counts(replayed, tmp_path):
    result, out = replayed
    write_report([result.session], tmp_path)
    section = json.loads((out / "metrics.json").read_text())["nr_status"]
    md = (tmp_path / "report.md").read_text()
    assert f"NR over {section['samples']} samples: did not converge in {section['not_converged']['samples']}" in md
    assert f"in a wrong assembly mode in {section['wrong_mode']['samples']}" in md


def test_live_nr_estimates_carry_the_flag_replay_computes(emulated_session, replayed):
    result, _ = replayed
    _, messages = read_topics(emulated_session, ["/estimate/live"])
    live = {m.data["t_us"]: m.data["status"] for m in messages if m.data["method"] == "nr"}
    est = result.estimates.by_filter[result.config.filter]
    t = result.samples.t_us
    assert set(live) == set(t.tolist())
    flagged = np.array([bool(live[int(ti)] & STATUS_NR_NOT_CONVERGED) for ti in t])
    np.testing.assert_array_equal(flagged, ~est.nr_converged)
