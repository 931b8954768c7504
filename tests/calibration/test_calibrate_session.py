"""`hil calibrate` end to end on the emulated paper bench (issue 15, item 7): a four-minute
session along the calibration trajectory gives back the emulator's true joints within 0.1 mm
and its potentiometer zeros, with every parameter free, and NR with the calibrated rig is
unbiased on a held-out session in the paper's workspace. The truth is the emulator's own
(its device's `truth` and `pots`, drawn from the rig's geometry seed), read from a device
built here, not from the session."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hil.cli import main as hil_main
from hil.core.rig import resolve_rig
from hil.core.trajectory import trajectory_from_spec
from hil.devices.emulator.device import EmulatedDevice, EmulatorConfig
from hil.devices.urls.devices import local_device_url
from hil.host.session import SessionConfig, SessionRunner

RIG = "planar_3rpr_paper"


def _record(out, spec, duration_s, rate_hz, seed):
    rig = resolve_rig(RIG)
    SessionRunner(SessionConfig(rig=rig, trajectory=trajectory_from_spec(rig, spec, duration_s, seed), out=out,
                                rate_hz=rate_hz, trajectory_spec=spec,
                                port=local_device_url(rig, EmulatorConfig.for_rig(rig, seed=seed), speed=12.0)),
                  progress=False).run()
    return out


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("calibrate")
    session = _record(tmp / "cal.mcap", "calibration", 240.0, 100.0, 2)
    held = _record(tmp / "held.mcap", "random", 8.0, 57.85, 4)
    out, report = tmp / "cal.toml", tmp / "cal.json"
    assert hil_main(["calibrate", str(session), "--rig", RIG, "--out", str(out), "--report", str(report),
                     "--check", str(held)]) == 0
    return resolve_rig(str(out)), json.loads(report.read_text())


def _bench():
    """The emulated bench's true joints, potentiometers and play, as its device draws them."""
    rig = resolve_rig(RIG)
    device = EmulatedDevice(rig, EmulatorConfig.for_rig(rig))
    return device.truth, device.pots, device.config.pot_noise.backlash_mm


def test_joints_within_a_tenth_of_a_millimetre_of_the_true_ones(calibrated):
    rig, report = calibrated
    truth, _, _ = _bench()
    assert report["fixed"] == []  # nothing held: the zeros are identified with the joints
    for field in ("base_joints_mm", "platform_joints_mm"):
        error = np.linalg.norm(getattr(rig.mechanism, field) - getattr(truth, field), axis=1)
        assert np.all(error < 0.1), (field, error)


def test_zeros_gains_and_play_come_back(calibrated):
    _, report = calibrated
    _, pots, play = _bench()
    est = {p["parameter"]: p["estimate"] for p in report["parameters"]}
    offsets = np.array([est[f"offset[{k}]"] for k in (1, 2, 3)])
    gains = np.array([est[f"gain[{k}]"] for k in (1, 2, 3)])
    np.testing.assert_allclose(offsets, pots.offset_mm, atol=0.1)
    np.testing.assert_allclose(gains, pots.gain_error, atol=5e-4)
    np.testing.assert_allclose(report["backlash_mm"], play, atol=0.03)
    # the residual left is the readings' noise: 0.4 counts of ADC noise and the rounding to a
    # count (0.0977 mm), sqrt(0.039² + 0.028²) = 0.048 mm
    assert np.all(np.array(report["rms_after_mm"]) < 0.055)


def test_nr_with_the_calibrated_rig_is_unbiased_on_a_held_out_session(calibrated):
    _, report = calibrated
    after, before = report["check"]["calibrated"], report["check"]["nominal"]
    for name, limit in (("x_mm", 0.5), ("y_mm", 0.5), ("gamma_deg", 0.5)):
        assert abs(after[name]["median"]) < limit
    # and the nominal rig was not already that good: the calibration did the work
    assert max(abs(before[n]["median"]) for n in ("x_mm", "y_mm", "gamma_deg")) > 0.5
