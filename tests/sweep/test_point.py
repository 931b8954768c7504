"""A worker's task never raises: a bad point is a failed row with its reason."""

from __future__ import annotations

from hil.core.rig import resolve_rig
from hil.sweep import point


def _task(tmp_path, **changes):
    rig = resolve_rig("planar_3rpr_paper")
    task = {"hash": "0123456789abcdef", "out_dir": str(tmp_path), "rig_toml": rig.source_text,
            "rig_source": rig.source_path, "estimator_toml": "", "settings": {"duration_s": 1.0, "rate_hz": 50.0},
            "metrics": ["pose.*"], "keep_recording": False}
    task.update(changes)
    return task


def test_a_point_whose_rig_cannot_be_read_is_a_failed_row_with_the_rig_files_words(tmp_path):
    row = point.run_point(_task(tmp_path, rig_toml="[rig\n", rig_source="my_rig.toml"))
    assert row["status"] == "failed" and row["metrics"] == {}
    assert row["error"].startswith("my_rig.toml: (syntax): not valid TOML")
    assert row["wall_s"] >= 0 and row["hash"] == "0123456789abcdef"


def test_an_unexpected_exception_is_a_failed_row_naming_the_bug(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(point, "trajectory_from_spec", broken)
    row = point.run_point(_task(tmp_path))
    assert row["status"] == "failed"
    assert row["error"].startswith("internal error ZeroDivisionError: division by zero (at ")


def test_a_recording_that_is_not_there_is_a_failed_row(tmp_path):
    row = point.run_recording({"hash": "h", "path": str(tmp_path / "gone.mcap"), "config_path": None,
                               "metrics": ["pose.*"]})
    assert (row["status"], row["error"]) == ("failed", f"{tmp_path / 'gone.mcap'}: no such recording")
