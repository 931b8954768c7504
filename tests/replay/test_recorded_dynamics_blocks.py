"""hil.host.replay_dynamics.RecordedDynamics, the long-recording replay's forces section built
message by message: exact counts, peaks and first times over any number of records, its series
thinned to at most MAX_SERIES_POINTS, a record sized for another rig refused naming it."""

from __future__ import annotations

import numpy as np
import pytest

from hil.core.rig import resolve_rig
from hil.host.mcap_json import TopicMessage
from hil.host.recorded import ReplayError
from hil.host.replay_dynamics import MAX_SERIES_POINTS, RecordedDynamics

LIMIT_N = 75.0  # rps3_bench's


def _messages(n, rng):
    needed = rng.normal(0.0, 60.0, (n, 3))
    got = np.clip(needed, -LIMIT_N, LIMIT_N)
    bits = (np.abs(needed) > LIMIT_N).astype(int) @ np.array([1, 2, 4])
    t_us = 1_000_000 + 5000 * np.arange(n)
    docs = [{"t_us": int(t), "force_needed": a.tolist(), "force_got": b.tolist(), "saturated": int(s)}
            for t, a, b, s in zip(t_us, needed, got, bits)]
    return [TopicMessage("/sim/dynamics", i, 0, d) for i, d in enumerate(docs)], needed, got, bits, (t_us - t_us[0]) * 1e-6


def test_counts_peaks_and_first_times_are_exact_and_the_series_is_thinned():
    rng = np.random.default_rng(5)
    n = 3 * MAX_SERIES_POINTS + 17
    messages, needed, got, bits, t_s = _messages(n, rng)
    acc = RecordedDynamics("x.mcap", resolve_rig("rps3_bench"))
    for msg in messages:
        acc.add(msg)
    section = acc.section(n + 4)
    held = (bits[:, None] >> np.arange(3)) & 1 == 1
    assert section["samples"] == n + 4 and section["samples_without_record"] == 4
    assert section["saturated_samples"] == int(held.any(axis=1).sum())
    assert section["first_saturated_t_s"] == pytest.approx(t_s[np.argmax(held.any(axis=1))])
    for k, name in enumerate(["leg1", "leg2", "leg3"]):
        assert section["saturated_by_actuator"][name]["samples"] == int(held[:, k].sum())
        assert section["saturated_by_actuator"][name]["first_t_s"] == pytest.approx(t_s[np.argmax(held[:, k])])
        assert section["needed"][name]["peak_abs"] == pytest.approx(np.abs(needed[:, k]).max())
        assert section["got"][name]["peak_abs"] == pytest.approx(np.abs(got[:, k]).max())
    series = section["series"]
    assert MAX_SERIES_POINTS // 2 <= len(series["t_s"]) <= MAX_SERIES_POINTS
    step = round(series["t_s"][1] / 0.005)
    assert step in (2, 4) and series["t_s"] == pytest.approx(list(t_s[::step]))
    assert series["saturated"] == bits[::step].tolist()


def test_a_record_sized_for_another_rig_is_refused_naming_it():
    acc = RecordedDynamics("x.mcap", resolve_rig("rps3_bench"))
    bad = TopicMessage("/sim/dynamics", 12, 0, {"t_us": 1, "force_needed": [1.0] * 3, "force_got": [1.0] * 6,
                                                 "saturated": 0})
    with pytest.raises(ReplayError, match=r"^x.mcap: topic /sim/dynamics message 12: force_got has 6 values, "
                                          r"the rig has 3 actuators$"):
        acc.add(bad)


def test_a_kinematic_rig_takes_nothing_and_a_recording_without_records_gets_no_section():
    planar = RecordedDynamics("x.mcap", resolve_rig("planar_3rpr_paper"))
    planar.add(TopicMessage("/sim/dynamics", 0, 0, {"t_us": 1, "force_needed": [1.0], "force_got": [1.0],
                                                     "saturated": 0}))
    assert planar.section(10) is None
    assert RecordedDynamics("x.mcap", resolve_rig("rps3_bench")).section(10) is None
