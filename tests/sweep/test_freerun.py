"""The free-running session: no pty, no clock, a recording replay reads like any session's,
the same bytes for the same parameters, and the physics of what it recorded."""

from __future__ import annotations

import base64

import numpy as np
import pytest

from firmware_proto import StreamDecoder
from firmware_proto import messages as m
from hil.core.estimation.config import EstimatorConfig
from hil.core.rig import resolve_rig
from hil.core.trajectory import trajectory_from_spec
from hil.devices.emulator.device import EmulatorConfig
from hil.host.mcap_json import read_topics
from hil.host.replay import replay_session
from hil.sweep.freerun import record_free_run
from hil.sweep.point import flatten

RATE_HZ, SECONDS = 100.0, 2.0


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("planar_3rpr_paper")


def _record(rig, path, seed=1, tau=None):
    trajectory = trajectory_from_spec(rig, "random", SECONDS, 0)
    est = EstimatorConfig.for_rig(rig) if tau is None else EstimatorConfig.for_rig(rig, tau=tau)
    return record_free_run(rig, trajectory, path, emulator=EmulatorConfig(seed=seed), rate_hz=RATE_HZ,
                           work_mode=4, estimator=est)


def _rx(path) -> bytes:
    _, messages = read_topics(path, ["/wire/rx"], need="/wire/rx")
    return b"".join(base64.b64decode(msg.data["data_b64"]) for msg in messages)


def test_same_parameters_give_the_same_wire_bytes_and_another_seed_others(rig, tmp_path):
    a, b, c = (_record(rig, tmp_path / f"{n}.mcap", seed=s) for n, s in (("a", 1), ("b", 1), ("c", 2)))
    assert _rx(a.path) == _rx(b.path)
    assert _rx(a.path) != _rx(c.path)


def test_the_recording_samples_at_the_rate_for_the_duration_and_tracks_the_trajectory(rig, tmp_path):
    run = _record(rig, tmp_path / "s.mcap")
    frames = StreamDecoder().feed(_rx(run.path))
    samples = [f.msg for f in frames if isinstance(f.msg, (m.Sample, m.SamplePots))]
    truth = [f.msg for f in frames if isinstance(f.msg, m.SimTruth)]
    assert len(samples) == run.samples
    t = np.array([s.t_us for s in samples], dtype=float)
    assert abs(np.median(np.diff(t)) - 1e6 / RATE_HZ) < 50  # the period, within the 20 µs start jitter
    assert abs((t[-1] - t[0]) * 1e-6 - SECONDS) < 2 / RATE_HZ
    # the plant follows the setpoints: its true pose stays near the trajectory's (a lag of a few mm)
    trajectory = trajectory_from_spec(rig, "random", SECONDS, 0)
    t0 = truth[0].t_us
    pose = np.array([tr.pose[:2] for tr in truth])
    planned = np.array([trajectory.pose_at((tr.t_us - t0) * 1e-6)[:2] for tr in truth])
    assert np.median(np.abs(pose - planned)) < 5.0


def test_replay_evaluates_it_with_the_recorded_estimator_configuration(rig, tmp_path):
    run = _record(rig, tmp_path / "s.mcap", tau=0.9)
    result = replay_session(run.path)
    assert result.config.tau == (0.9,) * len(rig.mechanism.bodies)
    assert result.truth.kind == "simulation"
    flat = flatten(result.session.metrics)
    assert flat["pose.lls3_kalman.x_mm.n"] == run.samples
    # flatten is a lossless view of the nested document
    assert flat["pose.lls3_kalman.x_mm.rmse"] == result.session.metrics["pose"]["lls3_kalman"]["x_mm"]["rmse"]
    assert 0 < flat["pose.lls3_kalman.x_mm.rmse"] < 20
