import base64
import json
import re

import numpy as np
import pytest

from hil.report import write_report
from hil.core.table2 import TABLE2


PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_html_is_self_contained_with_every_figure_embedded(report_dir):
    text = (report_dir / "report.html").read_text()
    assert "http://" not in text and "https://" not in text
    srcs = re.findall(r'<img class="figure"[^>]*src="([^"]+)"', text)
    assert len(srcs) == 7
    for src in srcs:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == PNG_MAGIC


def test_markdown_links_existing_figures_and_states_configuration(report_dir):
    md = (report_dir / "report.md").read_text()
    links = re.findall(r"\]\((figures/[^)]+\.png)\)", md)
    assert len(links) == 7
    for link in links:
        assert (report_dir / link).read_bytes()[:8] == PNG_MAGIC
    # every metric table states the configuration that produced it
    assert md.count("*Configuration:") >= 5
    assert "complementary tau=0.93" in md


def test_metrics_json_matches_session_metrics(report_dir, make_session):
    session = make_session()
    doc = json.loads((report_dir / "metrics.json").read_text())
    assert doc["pose"]["lls3_kalman"] == session.metrics["pose"]["lls3_kalman"]
    assert doc["source"]["ground_truth"] == "simulation"


def test_sampling_table_uses_table2_row_of_the_work_mode(report_dir):
    md = (report_dir / "report.md").read_text()
    no, calc, paper_hz = TABLE2[4]
    row = next(line for line in md.splitlines() if calc in line)
    assert f"{paper_hz:.2f}" in row and "57.85" in row


def test_several_sessions_give_one_comparison_report(tmp_path, make_session):
    a, b = make_session("bench-a", seed=1), make_session("bench-b", seed=2, n=500)
    paths = write_report([a, b], tmp_path)
    text = paths.html.read_text()
    assert "Comparison" in text and text.count('class="figure"') == 1 + 2 * 7
    doc = json.loads(paths.metrics.read_text())
    assert [s["label"] for s in doc["sessions"]] == ["bench-a", "bench-b"]
    md = paths.markdown.read_text()
    assert "bench-a" in md and "bench-b" in md


def test_empty_session_list_is_refused(tmp_path):
    with pytest.raises(ValueError):
        write_report([], tmp_path)
