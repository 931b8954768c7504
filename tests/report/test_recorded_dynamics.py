"""A 3-RPS session whose actuators are too weak for part of its trajectory, through `hil run
--emulate`, `hil replay`, `hil report` and `hil recover`: the session records the forces the plant
needed and got (/sim/dynamics), replay and report use them and flag the saturation (count, first
time, per actuator), and a recording without them falls back to the recomputation, saying so."""

from __future__ import annotations

import json

import jsonschema
import numpy as np
import pytest

from hil.cli import main
from hil.host.recording import TOPIC_SCHEMAS, schema_of_topic
from hil.host.replay import replay_session
from tests.report.dynamics_session import WEAK_LIMIT_N, record_session, rewrite_topic, topic_messages, weak_rig

F32_LIMIT = float(np.float32(WEAK_LIMIT_N))
NAMES = ["leg1", "leg2", "leg3"]


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    folder = tmp_path_factory.mktemp("weak_session")
    return record_session(folder, weak_rig(folder))


def _recorded(path):
    dyn = topic_messages(path, "/sim/dynamics")
    needed = np.array([[np.nan if v is None else v for v in d["force_needed"]] for d in dyn])
    got = np.array([[np.nan if v is None else v for v in d["force_got"]] for d in dyn])
    bits = np.array([d["saturated"] for d in dyn])
    return np.array([d["t_us"] for d in dyn]), needed, got, (bits[:, None] >> np.arange(3)) & 1 == 1


def _replay(path, out, capfd):
    assert main(["replay", str(path), "--out", str(out)]) == 0
    capfd.readouterr()
    return json.loads((out / "metrics.json").read_text())["dynamics"]


def test_the_session_records_one_dynamics_message_per_sample_as_its_schema_says(session):
    assert schema_of_topic("/sim/dynamics") == "hil.SimDynamics"
    validator = jsonschema.Draft202012Validator(TOPIC_SCHEMAS["hil.SimDynamics"][0])
    docs = topic_messages(session, "/sim/dynamics")
    for doc in docs:
        validator.validate(doc)
    samples = [d["t_us"] for d in topic_messages(session, "/device/sample")]
    assert [d["t_us"] for d in docs] == samples


def test_recorded_got_is_clipped_at_the_limit_and_needed_beyond_it(session):
    _t, needed, got, held = _recorded(session)
    assert held.any() and not held.all()
    assert np.all(np.abs(got) <= F32_LIMIT)
    np.testing.assert_array_equal(np.abs(got[held]), F32_LIMIT)
    beyond = np.abs(needed) > F32_LIMIT
    assert beyond.any() and np.all(held[beyond])
    assert np.abs(needed[held]).max() > 2 * F32_LIMIT  # the stalled legs' controllers ask far more


def test_replay_and_report_use_the_recorded_forces_and_flag_the_saturation(session, tmp_path, capfd):
    t_us, needed, got, held = _recorded(session)
    dyn = _replay(session, tmp_path / "r", capfd)
    assert dyn["source"] == "recorded" and dyn["samples_without_record"] == 0
    assert dyn["limit"] == WEAK_LIMIT_N and dyn["unit"] == "N" and dyn["quantity"] == "force"
    # the figures replay reports are the recorded ones, counted here from the topic itself
    any_held = held.any(axis=1)
    assert dyn["samples"] == len(t_us) and dyn["saturated_samples"] == int(any_held.sum())
    t_s = (t_us - t_us[0]) * 1e-6
    assert dyn["first_saturated_t_s"] == pytest.approx(t_s[np.argmax(any_held)])
    for k, name in enumerate(NAMES):
        per = dyn["saturated_by_actuator"][name]
        assert per["samples"] == int(held[:, k].sum())
        if held[:, k].any():
            assert per["first_t_s"] == pytest.approx(t_s[np.argmax(held[:, k])])
        assert dyn["got"][name]["peak_abs"] == pytest.approx(np.nanmax(np.abs(got[:, k])))
        assert dyn["needed"][name]["peak_abs"] == pytest.approx(np.nanmax(np.abs(needed[:, k])))
    assert max(v["peak_abs"] for v in dyn["got"].values()) == pytest.approx(WEAK_LIMIT_N, rel=1e-6)

    assert main(["report", str(session), "--out", str(tmp_path / "rep")]) == 0
    capfd.readouterr()
    report = (tmp_path / "rep" / "report.md").read_text()
    line = next(ln for ln in report.splitlines() if "actuator forces (recorded by the emulator)" in ln)
    assert f"SATURATED in {dyn['saturated_samples']} of {dyn['samples']} samples" in line
    assert all(f"{name} {dyn['saturated_by_actuator'][name]['samples']} from" in line
               for name in NAMES if dyn["saturated_by_actuator"][name]["samples"])
    assert "recorded by the emulator: what its controller asked" in report  # the figure's caption
    assert (tmp_path / "rep" / "figures" / "actuator_forces.png").stat().st_size > 1000


def test_a_recording_without_the_dynamics_topic_falls_back_to_the_recomputation_and_says_so(session, tmp_path, capfd):
    old = tmp_path / "old.mcap"
    rewrite_topic(session, old, "/sim/dynamics", lambda i, doc: None)
    assert topic_messages(old, "/sim/dynamics") == []
    dyn = _replay(old, tmp_path / "r", capfd)
    assert dyn["source"] == "recomputed" and dyn["method"].startswith("recomputed (the recording has no /sim/dynamics)")
    # the two sources agree on what the plant got: the recomputation along the truth is the
    # inverse dynamics of the motion the recorded (clipped) efforts produced
    _t, _needed, got, _held = _recorded(session)
    recomputed = np.array([[np.nan if v is None else v for v in row] for row in dyn["series"]["got"]], dtype=float)
    assert recomputed.shape == got.shape  # 2 s at 200 Hz: every sample in the series
    assert np.all(np.nanmedian(np.abs(recomputed - got), axis=0) < 0.1)
    assert main(["report", str(old), "--out", str(tmp_path / "rep")]) == 0
    capfd.readouterr()
    assert "recomputed from the setpoints and the truth (no recorded forces)" in (tmp_path / "rep" / "report.md").read_text()


def test_a_killed_session_recovers_with_its_dynamics(session, tmp_path, capfd):
    """The recording cut as a killed process leaves it (no summary, a chunk cut short):
    `hil recover` keeps the intact chunks, and replay reads the forces they hold."""
    data = session.read_bytes()
    part = tmp_path / "cut.mcap.part"
    part.write_bytes(data[: int(len(data) * 0.7)])
    code = main(["recover", str(part), "--out", str(tmp_path / "cut.mcap")])
    capfd.readouterr()
    assert code in (0, 1)  # 1: the cut chunk's messages were lost, as it says
    t_cut = [d["t_us"] for d in topic_messages(tmp_path / "cut.mcap", "/sim/dynamics")]
    t_all = [d["t_us"] for d in topic_messages(session, "/sim/dynamics")]
    assert 0 < len(t_cut) < len(t_all) and t_cut == t_all[: len(t_cut)]
    dyn = _replay(tmp_path / "cut.mcap", tmp_path / "r", capfd)
    assert dyn["source"] == "recorded"
    # the samples recovered past the last recovered SIM_DYNAMICS (a chunk holds a topic's
    # messages up to its cut) are counted as such, never invented
    assert dyn["samples"] - dyn["samples_without_record"] == len(t_cut)


def test_a_copy_of_the_recording_replays_the_same_dynamics(session, tmp_path, capfd):
    """The rewrite helper the bad-input cases use leaves a recording as it was."""
    copy = tmp_path / "copy.mcap"
    rewrite_topic(session, copy, "/sim/dynamics", lambda i, doc: doc)
    a, b = _replay(session, tmp_path / "a", capfd), _replay(copy, tmp_path / "b", capfd)
    assert a == b


def test_recorded_efforts_that_are_not_finite_are_counted_and_excluded(session, tmp_path, capfd):
    """A plant driven out of its model records null efforts (JSON has no NaN): replay counts
    them apart, its peaks and saturation come from the others, and the note says so."""
    nulls = tmp_path / "nulls.mcap"
    rewrite_topic(session, nulls, "/sim/dynamics",
                  lambda i, doc: {**doc, "force_needed": [None] * 3, "force_got": [None] * 3, "saturated": 0} if i < 5 else doc)
    _t, needed, _got, held = _recorded(session)
    assert main(["replay", str(nulls), "--out", str(tmp_path / "r")]) == 0
    printed = " ".join("".join(capfd.readouterr()).split())  # the notes, as replay prints them (wrapped)
    dyn = json.loads((tmp_path / "r" / "metrics.json").read_text())["dynamics"]
    assert dyn["samples_not_finite"] == 5 and dyn["samples_without_record"] == 0
    assert dyn["saturated_samples"] == int(held[5:].any(axis=1).sum())
    assert dyn["needed"]["leg3"]["peak_abs"] == pytest.approx(np.nanmax(np.abs(needed[5:, 2])))
    assert "5 samples whose recorded efforts are not finite (excluded)" in printed


def test_a_recording_replayed_in_blocks_reports_the_same_forces_and_saturation(session, tmp_path):
    """The long-recording replay (hil.host.replay_stream) reads /sim/dynamics one chunk at a
    time: its section agrees with the one-pass replay's, which aligns the records on the samples."""
    one = replay_session(session, stream=False).session.metrics["dynamics"]
    blocks = replay_session(session, stream=True, out_dir=tmp_path / "b").session.metrics["dynamics"]
    assert blocks["source"] == one["source"] == "recorded"
    for key in ("samples", "saturated_samples", "samples_without_record", "samples_not_finite", "limit", "unit"):
        assert blocks[key] == one[key], key
    assert one["saturated_samples"] > 0
    assert blocks["first_saturated_t_s"] == pytest.approx(one["first_saturated_t_s"])
    for name in NAMES:
        b, o = blocks["saturated_by_actuator"][name], one["saturated_by_actuator"][name]
        assert b["samples"] == o["samples"] and (b["first_t_s"] is None) == (o["first_t_s"] is None)
        assert b["first_t_s"] is None or b["first_t_s"] == pytest.approx(o["first_t_s"])
        for side in ("needed", "got"):
            assert blocks[side][name]["peak_abs"] == pytest.approx(one[side][name]["peak_abs"])
    assert blocks["series"]["saturated"] == one["series"]["saturated"]
