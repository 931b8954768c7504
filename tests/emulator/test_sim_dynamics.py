"""The emulator's SIM_DYNAMICS: one per sample of a force-limited plant, after the sample's
SIM_TRUTH and on its t_us, with the efforts clipped at the rig's limit exactly where the need went
beyond it; nothing new from a kinematic plant."""

from __future__ import annotations

import types

import numpy as np
import pytest

from firmware_proto import StreamDecoder
from firmware_proto import messages as m
from hil.core.dynamics.inverse import track_forces
from hil.core.kinematics.interface import pose_from_edge
from hil.core.rig import load_rig, resolve_rig
from hil.core.trajectory import sine_trajectory
from hil.devices.emulator.device import EmulatedDevice, EmulatorConfig, free_run
from hil.devices.emulator.dynamics_frames import DynamicsFrames
from tests.report.dynamics_session import RIGS, WEAK_LIMIT_N, weak_rig

SECONDS = 2.0
F32_LIMIT = float(np.float32(WEAK_LIMIT_N))


def _frames(rig, **config):
    dev = EmulatedDevice(rig, EmulatorConfig.for_rig(rig, **config))
    data = b"".join(b"".join(chunk) for chunk in free_run(dev, sine_trajectory(rig, SECONDS), 200, SECONDS, 20))
    decoder = StreamDecoder()
    frames = decoder.feed(data)
    assert decoder.counters.errors == 0
    return frames


@pytest.fixture(scope="module")
def weak_frames(tmp_path_factory):
    return _frames(load_rig(weak_rig(tmp_path_factory.mktemp("weak"))))


def test_one_sim_dynamics_follows_each_sample_and_its_truth(weak_frames):
    kinds = [type(f.msg) for f in weak_frames if not isinstance(f.msg, m.Ack)]
    assert kinds[:3] == [m.Sample, m.SimTruth, m.SimDynamics]
    assert kinds == [m.Sample, m.SimTruth, m.SimDynamics] * (len(kinds) // 3)
    samples = [f.msg for f in weak_frames if isinstance(f.msg, m.Sample)]
    dyn = [f for f in weak_frames if isinstance(f.msg, m.SimDynamics)]
    assert [d.msg.t_us for d in dyn] == [s.t_us for s in samples]
    assert all(len(d.msg.force_needed) == len(d.msg.force_got) == 3 for d in dyn)
    # consecutive sequence numbers: the message is counted like any other on the link
    seqs = [f.seq for f in weak_frames if not isinstance(f.msg, m.Ack)]
    assert np.all(np.diff(seqs) == 1)


def test_the_got_efforts_are_clipped_at_the_limit_exactly_where_the_need_exceeded_it(weak_frames):
    dyn = [f.msg for f in weak_frames if isinstance(f.msg, m.SimDynamics)]
    needed = np.array([d.force_needed for d in dyn])
    got = np.array([d.force_got for d in dyn])
    held = (np.array([d.saturated for d in dyn])[:, None] >> np.arange(3)) & 1 == 1
    # the trajectory saturates some legs some of the time, not all of them all the time
    assert 0 < held.sum() < held.size and held.any(axis=1).sum() < len(dyn)
    assert np.all(np.abs(got) <= F32_LIMIT)
    # beyond the limit: held there, with the sign of the need (the plant's saturation)
    beyond = np.abs(needed) > F32_LIMIT
    assert beyond.any() and np.all(held[beyond])
    np.testing.assert_array_equal(got[beyond], np.sign(needed[beyond]) * F32_LIMIT)
    assert np.all(np.abs(got[held]) == F32_LIMIT)
    # a sample where nothing saturated got exactly what it needed (f32 of the same double)
    free = ~held.any(axis=1)
    np.testing.assert_array_equal(got[free], needed[free])


def test_the_got_efforts_are_the_inverse_dynamics_of_the_true_motion_saturated_or_not(weak_frames, tmp_path):
    """Independent of the plant's affine force model: the paper's dynamics (virtual work, on the
    nominal geometry) along the SIM_TRUTH poses, differentiated on the sample grid."""
    rig = load_rig(weak_rig(tmp_path))
    truth = [f.msg for f in weak_frames if isinstance(f.msg, m.SimTruth)]
    dyn = [f.msg for f in weak_frames if isinstance(f.msg, m.SimDynamics)]
    t_s = np.array([x.t_us for x in truth]) * 1e-6
    pose = pose_from_edge(rig.mechanism, np.array([x.pose for x in truth], dtype=float))
    forces = track_forces(rig.mechanism, rig.mechanism.masses_kg, t_s, pose, rig.gravity_base)
    got = np.array([d.force_got for d in dyn])
    saturated = np.array([d.saturated for d in dyn]) != 0
    for rows in (saturated, ~saturated):
        # 0.1 N: the truth's 0.5 mm joint errors and the model's 0.1 s refresh, under 3 % of the load
        assert np.all(np.nanmedian(np.abs(forces[rows] - got[rows]), axis=0) < 0.1)


def test_the_rigs_limit_decides_the_saturation_and_its_unit(tmp_path):
    """The rig's own 75 N actuators hold the platform everywhere: the message is still sent, no
    actuator is ever flagged, and needed equals got."""
    frames = _frames(resolve_rig("rps3_bench"))
    dyn = [f.msg for f in frames if isinstance(f.msg, m.SimDynamics)]
    assert len(dyn) == sum(isinstance(f.msg, m.Sample) for f in frames) > 0
    assert all(d.saturated == 0 and d.force_needed == d.force_got for d in dyn)


@pytest.mark.parametrize("rig_name", ["planar_3rpr_paper", "stewart_6ups_bench"])
def test_a_kinematic_plant_sends_no_sim_dynamics(rig_name):
    frames = _frames(resolve_rig(rig_name))
    assert not any(isinstance(f.msg, m.SimDynamics) for f in frames)
    assert any(isinstance(f.msg, m.SimTruth) for f in frames)


def test_without_simulation_truth_the_device_sends_no_sim_dynamics_either(tmp_path):
    frames = _frames(load_rig(weak_rig(tmp_path)), sim_truth=False)
    assert not any(isinstance(f.msg, (m.SimDynamics, m.SimTruth)) for f in frames)
    assert sum(isinstance(f.msg, m.Sample) for f in frames) == 400


def test_the_payloads_plain_float_bits_equal_the_array_form():
    rng = np.random.default_rng(3)
    needed = rng.normal(0.0, 2.0 * WEAK_LIMIT_N, (40, 3))
    got = np.clip(needed, -WEAK_LIMIT_N, WEAK_LIMIT_N)
    state = types.SimpleNamespace(force_needed=needed, force_got=got)
    frames = DynamicsFrames(3, WEAK_LIMIT_N)
    payloads = frames.payloads(np.arange(40) * 5000, state)
    decoded = [m.SimDynamics.decode_payload(p) for p in payloads]
    assert [d.saturated for d in decoded] == frames.saturated_bits(got).tolist()
    assert 0 < sum(d.saturated != 0 for d in decoded) < 40
    np.testing.assert_array_equal([d.force_got for d in decoded], got.astype(np.float32))
    assert frames.payloads(np.arange(3), types.SimpleNamespace(force_needed=None, force_got=None)) is None


def test_a_rotary_actuators_torque_is_clipped_at_the_servos_stall_torque(tmp_path):
    """The 3-RRS's knees turn: the efforts are torques (N·m) against the rig's stall_torque_nm."""
    text = (RIGS / "rrs3_bench.toml").read_text()
    assert "stall_torque_nm = 1.08" in text
    path = tmp_path / "weak_rrs.toml"
    path.write_text(text.replace("stall_torque_nm = 1.08", "stall_torque_nm = 0.2"))
    rig = load_rig(path)
    assert rig.mechanism.generalised_force == ("torque", "N·m")
    dyn = [f.msg for f in _frames(rig) if isinstance(f.msg, m.SimDynamics)]
    needed, got = np.array([d.force_needed for d in dyn]), np.array([d.force_got for d in dyn])
    held = (np.array([d.saturated for d in dyn])[:, None] >> np.arange(3)) & 1 == 1
    limit = float(np.float32(0.2))
    beyond = np.abs(needed) > limit
    assert beyond.any() and np.all(held[beyond]) and np.all(np.abs(got) <= limit)
    np.testing.assert_array_equal(got[beyond], np.sign(needed[beyond]) * limit)
