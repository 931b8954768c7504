"""The sweep's bookkeeping without a cluster: results as they arrive, Ctrl-C keeping the
finished runs, resuming on the hash, failed runs run again, the table's columns."""

from __future__ import annotations

import json
import math
from contextlib import contextmanager

import pytest

from hil.sweep import runner
from hil.sweep.results import JOURNAL, read_journal, read_table
from hil.sweep.spec import load_spec

SPEC = '''rig = "planar_3rpr_paper"
duration_s = 2
repeats = 2
[vary]
rate_hz = [50, 100]
'''


@pytest.fixture
def fake_engine(monkeypatch):
    """A stand-in for Dask: `results(task)` makes each task's result; `interrupt_after` raises
    KeyboardInterrupt (Ctrl-C) after that many results; `seen` lists the tasks each sweep sent."""
    state = {"interrupt_after": None, "seen": [], "results": None}

    @contextmanager
    def client(scheduler, workers):
        yield object()

    def run_tasks(client, fn, tasks, on_result, progress=None):
        state["seen"].append([t["hash"] for t in tasks])
        for i, task in enumerate(tasks):
            if state["interrupt_after"] is not None and i == state["interrupt_after"]:
                raise KeyboardInterrupt
            result = state["results"](task)
            on_result(task, result)

    monkeypatch.setattr(runner, "dask_client", client)
    monkeypatch.setattr(runner, "worker_count", lambda c: 1)
    monkeypatch.setattr(runner, "run_tasks", run_tasks)
    return state


def _result(task, status="ok"):
    # a metric that encodes the run, so a row can be checked against the task it came from
    return {"hash": task["hash"], "status": status, "error": "" if status == "ok" else "boom", "worker": "w",
            "recording": "", "wall_s": 0.5,
            "metrics": {"pose.m.x_mm.rmse": task["settings"]["rate_hz"] + task["settings"]["seed"]} if status == "ok" else {}}


def test_ctrl_c_keeps_every_finished_run_and_the_rerun_skips_them(tmp_path, fake_engine):
    spec = load_spec(tmp_path.joinpath("s.toml").write_text(SPEC) and tmp_path / "s.toml")
    out = tmp_path / "out"
    fake_engine["results"] = _result
    fake_engine["interrupt_after"] = 3
    with pytest.raises(KeyboardInterrupt):
        runner.run_plan(runner.spec_plan(spec, out), out, progress=False)
    table = read_table(out)
    assert len(table["hash"]) == 3 == len(read_journal(out))
    assert table["pose.m.x_mm.rmse"] == [r + s for r, s in zip(table["rate_hz"], [1, 2, 1])]

    fake_engine["interrupt_after"] = None
    outcome = runner.run_plan(runner.spec_plan(spec, out), out, progress=False)
    assert outcome.skipped == 3 and outcome.done == 1
    assert fake_engine["seen"][-1] == [spec.runs()[3].hash]
    assert read_table(out)["hash"] == [r.hash for r in spec.runs()]


def test_a_failed_run_is_a_row_with_its_error_and_is_run_again_next_time(tmp_path, fake_engine):
    spec = load_spec(tmp_path.joinpath("s.toml").write_text(SPEC) and tmp_path / "s.toml")
    out = tmp_path / "out"
    bad = spec.runs()[1].hash
    fake_engine["results"] = lambda t: _result(t, "failed" if t["hash"] == bad else "ok")
    outcome = runner.run_plan(runner.spec_plan(spec, out), out, progress=False)
    assert (outcome.done, outcome.failed) == (3, 1)
    table = read_table(out)
    row = table["hash"].index(bad)
    assert (table["status"][row], table["error"][row]) == ("failed", "boom")
    assert math.isnan(table["pose.m.x_mm.rmse"][row])

    fake_engine["results"] = _result
    outcome = runner.run_plan(runner.spec_plan(spec, out), out, progress=False)
    assert fake_engine["seen"][-1] == [bad] and outcome.skipped == 3
    assert read_table(out)["status"] == ["ok"] * 4


def test_a_torn_last_journal_line_is_ignored_and_that_run_runs_again(tmp_path, fake_engine):
    spec = load_spec(tmp_path.joinpath("s.toml").write_text(SPEC) and tmp_path / "s.toml")
    out = tmp_path / "out"
    fake_engine["results"] = _result
    runner.run_plan(runner.spec_plan(spec, out), out, progress=False)
    lines = (out / JOURNAL).read_text().splitlines()
    (out / JOURNAL).write_text("\n".join(lines[:-1] + [lines[-1][: len(lines[-1]) // 2]]) + "\n")
    runner.run_plan(runner.spec_plan(spec, out), out, progress=False)
    assert fake_engine["seen"][-1] == [json.loads(lines[-1])["hash"]]
