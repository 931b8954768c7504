"""`hil replay --rig` / `hil report --rig` (issue 15, item 7): a recording evaluated with another
rig file of the same shape uses that rig's geometry, and metrics.json names the file and its
digest."""

import hashlib
import json

import numpy as np
import pytest

from hil.cli import main as hil_main
from hil.host.recorded import read_header
from hil.host.replay import replay_session

SHIFT_MM = np.array([1.5, -0.8])  # base joint 2 moved in the plane


@pytest.fixture(scope="module")
def rig_files(emulated_session, tmp_path_factory):
    folder = tmp_path_factory.mktemp("rigs")
    text = read_header(emulated_session).metadata["rig"]["toml"]
    same = folder / "same.toml"
    same.write_text(text)
    old = "[340.0, 0.0]"
    assert text.count(old) == 1  # base joint 2 of the paper's rig
    moved = folder / "moved.toml"
    moved.write_text(text.replace(old, f"[{float(340.0 + SHIFT_MM[0])!r}, {float(SHIFT_MM[1])!r}]"))
    return same, moved


@pytest.fixture(scope="module")
def recorded(emulated_session):
    return replay_session(emulated_session, truth="simulation")


def _without_rig_file(metrics):
    m = json.loads(json.dumps(metrics))
    m["source"].pop("rig_file")
    return m


def test_the_recorded_rig_as_a_file_gives_the_same_evaluation(emulated_session, rig_files, recorded):
    same, _ = rig_files
    result = replay_session(emulated_session, truth="simulation", rig_path=same)
    assert _without_rig_file(result.session.metrics) == _without_rig_file(recorded.session.metrics)
    assert result.session.metrics["source"]["rig_file"] == {
        "file": str(same), "sha256": hashlib.sha256(same.read_bytes()).hexdigest()}
    assert recorded.session.metrics["source"]["rig_file"]["file"] == f"{emulated_session} metadata rig"


def test_another_geometry_is_the_one_the_evaluation_uses(emulated_session, rig_files, recorded):
    _, moved = rig_files
    result = replay_session(emulated_session, truth="simulation", rig_path=moved)
    s = result.session
    # truth lengths: the distance from the moved base joint to the true platform joint 2
    b2 = np.array([340.0, 0.0]) + SHIFT_MM
    expected = np.hypot(*(s.truth_joints_mm[:, 1, :2] - b2).T)
    np.testing.assert_allclose(s.truth_lengths_mm[:, 1], expected, atol=1e-9)
    np.testing.assert_array_equal(s.truth_lengths_mm[:, [0, 2]], recorded.session.truth_lengths_mm[:, [0, 2]])
    # NR solves with the moved joint: its poses move too
    assert np.nanmax(np.abs(s.poses["nr"] - recorded.session.poses["nr"])) > 0.1


def test_replay_command_writes_the_rig_file_into_metrics_json(emulated_session, rig_files, tmp_path, capfd):
    _, moved = rig_files
    assert hil_main(["replay", str(emulated_session), "--rig", str(moved), "--out", str(tmp_path / "out")]) == 0
    source = json.loads((tmp_path / "out" / "metrics.json").read_text())["source"]
    assert source["rig_file"]["file"] == str(moved)
    assert source["rig_file"]["sha256"] == hashlib.sha256(moved.read_bytes()).hexdigest()
