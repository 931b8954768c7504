"""`hil report --sweep`: the best configurations against an independent median, and the figures
a two-parameter grid gets (one per metric and parameter, and a heat map)."""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np

from hil.cli import main as hil_main
from hil.sweep import runner
from hil.sweep.spec import load_spec

SPEC = '''rig = "planar_3rpr_paper"
duration_s = 2
repeats = 3
report_metrics = ["pose.m.x_mm.rmse"]
[vary]
rate_hz = [50, 100, 200]
"complementary.tau" = [0.9, 0.95]
'''


def _metric(settings):
    # a known surface: best at 200 Hz and tau 0.95, with a spread across the repeats (seeds)
    return 1000.0 / settings["rate_hz"] + 10 * (1 - settings["complementary.tau"]) + 0.1 * settings["seed"]


def test_the_best_configurations_are_the_lowest_medians_and_a_grid_gets_a_heat_map(tmp_path, monkeypatch, capfd):
    @contextmanager
    def client(scheduler, workers):
        yield object()

    def run_tasks(client, fn, tasks, on_result, progress=None):
        for task in tasks:
            on_result(task, {"hash": task["hash"], "status": "ok", "error": "", "worker": "w", "recording": "",
                             "wall_s": 1.0, "metrics": {"pose.m.x_mm.rmse": _metric(task["settings"])}})

    monkeypatch.setattr(runner, "dask_client", client)
    monkeypatch.setattr(runner, "worker_count", lambda c: 1)
    monkeypatch.setattr(runner, "run_tasks", run_tasks)
    (tmp_path / "s.toml").write_text(SPEC)
    spec = load_spec(tmp_path / "s.toml")
    runner.run_plan(runner.spec_plan(spec, tmp_path / "out"), tmp_path / "out", progress=False)

    assert hil_main(["report", "--sweep", str(tmp_path / "out"), "--out", str(tmp_path / "rep")]) == 0
    md = (tmp_path / "rep" / "sweep_report.md").read_text()
    best = [line for line in md.splitlines() if line.startswith("| 200 ")]
    median = np.median([_metric({"rate_hz": 200.0, "complementary.tau": 0.95, "seed": 1 + r}) for r in range(3)])
    assert best[0] == f"| 200 | 0.95 | {median:.4g} | " + best[0].split(" | ", 3)[3]
    first_row = next(line for line in md.splitlines() if line.startswith("| ") and line[2].isdigit())
    assert first_row.startswith("| 200 | 0.95 |")
    pngs = sorted(p.name for p in (tmp_path / "rep").glob("*.png"))
    assert pngs == ["pose_m_x_mm_rmse__complementary_tau.png", "pose_m_x_mm_rmse__heat.png",
                    "pose_m_x_mm_rmse__rate_hz.png"]
    assert all(f"]({name})" in md for name in pngs)
