"""The report, the CSV and the overlay of a 6-UPS session: every figure and table has the kind's
six pose coordinates, its seven bodies and fourteen body angles; the HTML renders in Chromium."""

import csv
import dataclasses
import json
import re
import shutil

import numpy as np
import pytest

from hil.core.evaluation.stabilization import stabilization_metrics, tilt_psd
from hil.host.replay_outputs import csv_columns, write_csv, write_overlay_mcap
from hil.report import write_report
from tests.evaluation.spatial_session import spatial_session
from tests.report.test_browser import CHROMIUM, _chromium

AXES = ("x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg")
# platform_motion: position, angles and joint coordinates over time (the tripod paper's Figs. 2-3),
# which a spatial session's Fig. 4 trajectory seen from above cannot show
FIGURES = ("trajectory", "orientation_errors", "orientation_boxplots", "length_errors", "lls_135_vs_nr",
           "pose_boxplots", "lls_123456", "platform_motion")


@pytest.fixture(scope="module")
def session():
    return spatial_session(n=400)


@pytest.fixture(scope="module")
def report(session, tmp_path_factory):
    out = tmp_path_factory.mktemp("spatial-report")
    write_report([session], out)
    return out


def _table(md: str, title: str) -> list[list[str]]:
    block = md.split(f"**{title}**", 1)[1].split("*Configuration", 1)[0]
    rows = [line.strip("|").split("|") for line in block.splitlines() if line.startswith("|")]
    return [[c.strip() for c in r] for r in rows[2:]]  # without the header and the rule


def test_every_figure_is_written_and_embedded(report):
    assert sorted(p.stem for p in (report / "figures").glob("*.png")) == sorted(FIGURES)
    html = (report / "report.html").read_text(encoding="utf-8")
    assert re.findall(r'data-figure="([^"]+)"', html) == list(FIGURES)
    md = (report / "report.md").read_text(encoding="utf-8")
    for key in FIGURES:
        assert f"(figures/{key}.png)" in md


def test_tables_have_every_pose_coordinate_and_body_angle(report, session):
    md = (report / "report.md").read_text(encoding="utf-8")
    pose_rows = _table(md, "Pose errors (estimate − ground truth; mm and °)")
    assert [(r[0], r[1]) for r in pose_rows] == [(m, a) for m in session.poses for a in AXES]
    rmse = {(r[0], r[1]): float(r[7]) for r in pose_rows}
    for (method, axis), value in rmse.items():
        assert value == pytest.approx(session.metrics["pose"][method][axis]["rmse"], abs=0.005)
    orient_rows = _table(md, "Orientation errors (estimate − ground truth)")
    assert [r[1] for r in orient_rows] == list(session.angle_names) * 3
    assert len(session.angle_names) == 14 and len(session.body_names) == 7
    assert [r[0] for r in _table(md, "Length errors (potentiometer − IK of ground truth; mm)")] == list(
        session.length_names)
    headline = md.split("**Headline pose errors**", 1)[1].splitlines()[2]
    for label in ("x", "y", "z", "roll", "pitch", "yaw"):
        assert f"{label} RMSE" in headline
    sampling = _table(md, "Achievable sampling rate (Table 2 layout: inverse mean period over 1000 samples)")
    # work mode 2 with the session's own seven IMUs; the paper's rate is the 3-RPR's, not shown
    assert sampling[0][2] == "orientation measurement (7 IMUs)" and sampling[0][4] == "—"
    assert json.loads((report / "metrics.json").read_text()) == json.loads(json.dumps(session.metrics))


def test_csv_has_the_kinds_columns(session, tmp_path):
    names, values = csv_columns(session)
    assert names[:7] == ["t_s", *(f"truth_{a}" for a in AXES)]
    assert "truth_leg6.u2_deg" in names and "err_kalman_platform.pitch_deg" in names
    for method in session.poses:
        assert [n for n in names if n.startswith(f"err_{method}_")] == [f"err_{method}_{a}" for a in AXES]
    assert [n for n in names if n.startswith("length_")] == [f"length_{a}_mm" for a in session.length_names]
    expected = 1 + 6 + 14 + 3 * 2 * 14 + len(session.poses) * 2 * 6 + 3 * 6
    assert len(names) == expected and values.shape == (session.t_s.size, expected)
    path = write_csv(session, tmp_path / "estimates.csv")
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == names and len(rows) == session.t_s.size + 1
    k = names.index("err_nr_yaw_deg")
    err = session.poses["nr"][:, 5] - session.truth_pose[:, 5]
    assert [float(r[k]) for r in rows[1:4]] == pytest.approx(err[:3], rel=1e-9)


def test_overlay_topics_and_schemas_carry_the_kinds_coordinates(session, tmp_path):
    from mcap.reader import make_reader

    t_us = (session.t_s * 1e6).astype("int64")
    path = write_overlay_mcap(session, t_us[:5], t_us[:5] * 1000, tmp_path / "estimates.mcap")
    with open(path, "rb") as f:
        messages = [(c.topic, json.loads(s.data), json.loads(m.data)) for s, c, m in make_reader(f).iter_messages()]
    truth = next(msg for topic, _, msg in messages if topic == "/replay/truth")
    assert [k for k in truth if k in AXES] == list(AXES) and len(truth["angle_deg"]) == 14
    topic, schema, pose = next(x for x in messages if x[0] == "/replay/pose/nr")
    assert set(AXES) | {f"err_{a}" for a in AXES} <= set(schema["properties"]) and "gamma_deg" not in schema["properties"]
    assert pose["z_mm"] == pytest.approx(session.poses["nr"][0, 2])
    assert {t for t, _, _ in messages} >= {f"/replay/pose/{m}" for m in session.poses}


@pytest.mark.browser
def test_spatial_report_renders_every_figure_in_chromium(report, tmp_path):
    if not shutil.which(CHROMIUM):
        pytest.fail(f"headless chromium not found at {CHROMIUM} (Debian package 'chromium')")
    dom = _chromium(tmp_path, "--dump-dom", (report / "report.html").as_uri()).stdout
    body = re.search(r"<body[^>]*>", dom).group(0)
    total = int(re.search(r'data-images-total="(\d+)"', body).group(1))
    loaded = int(re.search(r'data-images-loaded="(\d+)"', body).group(1))
    assert total == len(FIGURES) and loaded == total


def test_a_planar_and_a_spatial_session_compare_in_one_report(session, tmp_path):
    from tests.report.synthetic_session import synthetic_session

    write_report([synthetic_session(n=300), session], tmp_path)
    assert (tmp_path / "figures" / "comparison.png").stat().st_size > 0
    md = (tmp_path / "report.md").read_text(encoding="utf-8")
    header = md.split("**Headline pose errors**", 1)[1].splitlines()[2]
    assert header.count("RMSE") == 7  # x, y, γ of the 3-RPR, then z, roll, pitch, yaw of the 6-UPS
    rows = _table(md, "Headline pose errors")
    planar = next(r for r in rows if r[0] == "synthetic")
    spatial = next(r for r in rows if r[0] == "stewart")
    assert planar[-8:] == ["—"] * 8 and spatial[6:8] == ["—", "—"]
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert [list(s["pose"]["nr"]) for s in doc["sessions"]] == [["x_mm", "y_mm", "gamma_deg"], list(AXES)]


@pytest.mark.browser
def test_a_stabilisation_section_renders_in_chromium(session, tmp_path):
    """The Stabilisation section (issue 13) of a session on a moving base: its table states the
    attenuation the two tilt signals were made with (20 dB at 12 Hz), and its Welch PSD decodes in
    the browser beside the session's other figures."""
    t = np.arange(0.0, 10.0, 1 / 200)
    rng = np.random.default_rng(0)

    def tilt(amplitude_deg):
        line = amplitude_deg * np.column_stack([np.sin(2 * np.pi * 12.0 * t), np.cos(2 * np.pi * 12.0 * t)])
        return line + rng.normal(0.0, 1e-3, line.shape)

    open_, closed = tilt(0.5), tilt(0.05)
    section = {"metrics": stabilization_metrics(t, closed, t, open_, 12.0, (1,)), "open_source": "synthetic",
               "settle_s": 3.0, "mode": "harmonic", "f1_hz": 12.0,
               "psd": {"closed": tilt_psd(t, closed), "open": tilt_psd(t, open_)}}
    write_report([dataclasses.replace(session, stabilization=section)], tmp_path)
    md = (tmp_path / "report.md").read_text(encoding="utf-8")
    row = _table(md, "Stabilisation: platform world tilt amplitude per harmonic / deg")[0]
    assert row[0] == "12 Hz (order 1)" and float(row[3]) == pytest.approx(20.0, abs=0.2)
    if not shutil.which(CHROMIUM):
        pytest.fail(f"headless chromium not found at {CHROMIUM} (Debian package 'chromium')")
    dom = _chromium(tmp_path, "--dump-dom", (tmp_path / "report.html").as_uri()).stdout
    body = re.search(r"<body[^>]*>", dom).group(0)
    total = int(re.search(r'data-images-total="(\d+)"', body).group(1))
    loaded = int(re.search(r'data-images-loaded="(\d+)"', body).group(1))
    assert total == len(FIGURES) + 1 and loaded == total
    assert 'data-figure="stabilization_psd"' in dom
