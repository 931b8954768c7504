"""`hil demo` end to end: emulate, record, replay, evaluate, report (shortened session)."""

import json
import re

from hil.cli import main as hil_main


def _run_demo(tmp_path, capsys, *extra):
    out = tmp_path / "demo"
    assert hil_main(["demo", "--out", str(out), "--duration", "2.5", "--speed", "2", "--no-progress", *extra]) == 0
    text = capsys.readouterr().out
    return out, text


def test_demo_prints_report_location_and_headline_errors(tmp_path, capsys):
    out, text = _run_demo(tmp_path, capsys)
    report = re.search(r"^report: (.+report\.html)$", text, re.M)
    assert report and (out / "report" / "report.html").samefile(report.group(1))
    for method in ("lls2_kalman", "lls3_kalman", "nr"):
        assert re.search(rf"^\s*{method}\s+[\d.]+\s+[\d.]+\s+[\d.]+", text, re.M), method
    metrics = json.loads((out / "report" / "metrics.json").read_text())
    assert metrics["source"]["ground_truth"] == "optical-frames"
    assert metrics["source"]["ground_truth_alignment"]["frames"]["ok"] > 0.9 * 2.5 * 60
    assert (out / "session.mcap").is_file() and (out / "replay" / "estimates.csv").is_file()
