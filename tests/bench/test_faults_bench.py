"""`hil bench faults` at a tiny size (one fault, one rate, the emulator), and the fault model's
detectors on hand-made input: what the JSON claims must follow from the injector's own counts."""

from __future__ import annotations

import json

import pytest

from firmware_proto import messages as m
from hil.perf import fault_model as fm
from hil.cli import main as hil_main


@pytest.fixture(scope="module")
def tx_corrupt_case(tmp_path_factory):
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = hil_main(["bench", "faults", "--targets", "emulator", "--faults", "tx-corrupt", "--rates", "200",
                         "--seconds", "2", "--fault-at", "1", "--json"])
    assert code == 0
    doc = json.loads(buf.getvalue())
    assert len(doc["cases"]) == 1
    return doc["cases"][0]


def test_tx_corruption_session_ends_cleanly_and_records_no_corrupted_sample(tx_corrupt_case):
    c = tx_corrupt_case
    assert c["clean"] and c["error"] is None and c["recording_finished"]
    assert c["corrupted_samples_recorded"] == 0
    assert c["checks"]["recorded_equals_received"]["pass"]


def test_host_counters_follow_the_injected_counts(tx_corrupt_case):
    c = tx_corrupt_case
    tx = c["injected"]["tx"]
    host = c["host"]
    assert tx["corrupted"] > 20 and tx["dropped"] == 0  # 1e-3 per byte over ~100 kB
    assert tx["frames_damaged_min"] <= tx["corrupted"]
    # each damaged frame is one decoder error; only hits on or into a delimiter can move that
    errors = host["crc"] + host["cobs"] + host["length"] + host["other_decode_errors"]
    damaged = tx["frames_damaged_min"]
    assert damaged - 0.1 * damaged - 3 <= errors <= damaged + 0.1 * damaged + 3
    assert damaged - 3 <= host["frames_lost"] <= damaged + 0.1 * damaged + 3
    # a damaged SAMPLE frame never reaches the host; all undamaged ones do, but for a neighbour's delimiter
    sent, hit = c["injected"]["sample_frames_sent"], c["injected"]["sample_frames_damaged"]
    assert sent - hit - 0.1 * hit - 3 <= host["samples_received"] <= sent - hit
    assert c["checks"]["samples_received_binomial"]["pass"]
    assert c["after_fault"]["recorded"] <= c["after_fault"]["sent"] and c["after_fault"]["sent"] > 100


def _sample(t_us: int, pot0: int = 500) -> m.Sample:
    return m.Sample(t_us=t_us, imu=tuple(range(24)), pot=(pot0, 501, 502), drive=(0, 1, -1), state=15)


def _as_recorded(s: m.Sample) -> dict:
    return {"t_device_us": s.t_us, "imu": list(s.imu), "pot": list(s.pot), "drive": list(s.drive), "state": s.state}


def test_a_recorded_sample_that_differs_from_every_sent_one_is_counted_corrupted():
    sent = [_sample(1000), _sample(2000), _sample(3000)]
    recorded = [_as_recorded(sent[0]), _as_recorded(_sample(2000, pot0=499)), _as_recorded(sent[2])]
    matched, corrupted = fm.match_recording(recorded, sent)
    assert corrupted == 1 and matched == [0, None, 2]
    # the same sent sample recorded twice is one too many
    matched, corrupted = fm.match_recording([_as_recorded(sent[0])] * 2, sent)
    assert corrupted == 1


def test_reboot_splits_the_stream_at_the_device_clock_going_back():
    sent = [_sample(t) for t in (10, 20, 30, 5, 15)]
    assert fm.after_fault_mask(sent, "reboot", 0) == [False, False, False, True, True]
    assert fm.after_fault_mask(sent, "stall", 15) == [False, True, True, False, True]


def test_survival_expectation_is_the_binomial_of_frame_survival():
    # 1000 frames of 49 bytes at 1e-2 per byte: each survives with 0.99^50 = 0.605
    check = fm.survival_check(1000, 49.0, 1e-2, 605)
    assert check["expected"] == pytest.approx(605.0, abs=0.5) and check["pass"]
    assert check["sigma"] == pytest.approx((1000 * 0.605 * 0.395) ** 0.5, rel=1e-2)
    assert not fm.survival_check(1000, 49.0, 1e-2, 605 - 80)["pass"]  # 5.2 sigma away
