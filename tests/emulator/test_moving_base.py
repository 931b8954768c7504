"""The emulator on a moving base (issue 13, item 3): every IMU reads its body's world motion (the
base's composed with the body's relative one), checked against finite differences of the world
positions and rotations; the base IMU reads gravity only on a still base and the disturbance's
analytic rate on a moving one; the tripod's servo keys reach the plant; 2 s tripod sessions with
and without --disturbance record /sim/base or not, and the platform's world attitude in it is
the base's composed with the recorded pose."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from hil.core.disturbance import UavParams, realise
from hil.core.kinematics.interface import rotation_rpy
from hil.core.rig import resolve_rig
from hil.core.trajectory import trajectory_from_spec
from hil.devices.emulator.device import EmulatorConfig
from hil.devices.emulator.imu_model import ImuBank, ImuModel, ImuNoise
from hil.devices.emulator.plant import ActuatorParams, Plant, actuator_params
from hil.devices.urls.devices import local_device_url
from hil.host.base_truth import MOVING_BASE_NOTE, base_truth, recorded_disturbance
from hil.host.mcap_json import read_topics
from hil.host.recorded import read_recording
from hil.host.recorded_samples import decode_samples
from hil.host.replay import replay_session
from hil.host.session import SessionConfig, SessionRunner
from hil.host.stabilization_recording import read_stabilized, stabilization_section

G = np.array([0.0, 0.0, -9.80665])


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("tripod_gimbal")


def _bank(rig):
    return ImuBank([ImuModel(rig, i, np.random.default_rng(i), ImuNoise().scaled(0.0)) for i in range(len(rig.imus))])


def _platform_motion(rig, t):
    """A platform pose relative to the base over t with exact derivatives (N, 6) x 3."""
    home = rig.mechanism.home_pose
    amp = np.array([0.4, -0.3, 0.8, 0.02, -0.03, 0.01])
    w = np.array([7.0, 5.0, 9.0, 11.0, 6.0, 4.0])
    arg = np.outer(t, w)
    return home + amp * np.sin(arg), amp * w * np.cos(arg), -amp * w * w * np.sin(arg)


def _state(rig, t):
    plant = Plant(rig, rng=np.random.default_rng(0))
    one = plant.state
    pose, pd, pdd = _platform_motion(rig, t)
    n = len(t)
    return dataclasses.replace(one, t_s=t, pose=pose, pose_dot=pd, pose_ddot=pdd,
                               lengths_mm=np.repeat(one.lengths_mm[None], n, 0),
                               length_rate_mm_s=np.zeros((n, 6)), drive=np.zeros((n, 6), dtype=np.int64),
                               targets_mm=np.repeat(one.targets_mm[None], n, 0), stopped=np.zeros(n, dtype=bool))


def _world(rig, disturbance, t, imu):
    """An IMU's world rotation and mount position (mm) at t, from the base's and the platform's poses."""
    base = disturbance.at(t)
    R_base, p_base = base.rotation, base.position_mm
    mount = np.asarray(imu.mount_point_body_mm, dtype=float)
    if imu.body == "base":
        return R_base, p_base + R_base @ mount if R_base.ndim == 2 else p_base + np.einsum("nij,j->ni", R_base, mount)
    pose = _platform_motion(rig, t)[0]
    R_rel = rotation_rpy(pose[:, 3], pose[:, 4], pose[:, 5])
    R = R_base @ R_rel
    return R, p_base + np.einsum("nij,nj->ni", R_base, pose[:, :3] + np.einsum("nij,j->ni", R_rel, mount))


def test_every_imu_reads_its_world_motion_by_finite_differences(rig):
    disturbance = realise(dataclasses.replace(rig.uav, heave_mm=(0.05, 0.02, 0.0)), np.random.default_rng(2))
    t = np.linspace(0.05, 1.5, 25)
    bank = _bank(rig)
    bank.set_base(disturbance)
    got = bank.ideal_arrays(_state(rig, t))
    h = 1e-5
    for j, imu in enumerate(rig.imus):
        R, _ = _world(rig, disturbance, t, imu)
        (Rp, xp), (Rm, xm), (_, x0) = (_world(rig, disturbance, t + s, imu) for s in (h, -h, 0.0))
        acc_w = (xp - 2 * x0 + xm) / (h * h) * 1e-3  # m/s²
        # the body rate in the world frame: the skew part of dR/dt·Rᵀ
        w = np.einsum("nij,nkj->nik", (Rp - Rm) / (2 * h), R)
        omega_w = np.stack([w[:, 2, 1], w[:, 0, 2], w[:, 1, 0]], axis=1)
        Rs = R @ imu.R_body_sensor
        f_ref = np.einsum("nji,nj->ni", Rs, acc_w - G)
        w_ref = np.degrees(np.einsum("nji,nj->ni", Rs, omega_w))
        np.testing.assert_allclose(got[j, :, :3], f_ref, atol=2e-3)  # the second difference's rounding
        np.testing.assert_allclose(got[j, :, 3:], w_ref, atol=1e-4)


def test_base_imu_reads_gravity_alone_on_a_still_base_and_the_analytic_rate_on_a_moving_one(rig):
    base = rig.imu_index("base")
    t = np.linspace(0.0, 1.0, 30)
    state = _state(rig, t)
    still = _bank(rig).ideal_arrays(state)[base]
    np.testing.assert_allclose(still[:, :3], np.tile(-G @ rig.imus[base].R_body_sensor, (len(t), 1)), atol=1e-12)
    np.testing.assert_allclose(still[:, 3:], 0.0, atol=1e-12)
    # a base that does not move reads as a still one
    flat = UavParams(roll_deg=(0.0,) * 3, pitch_deg=(0.0,) * 3, broadband_rms_deg=0.0, manoeuvre_deg=0.0)
    bank = _bank(rig)
    bank.set_base(realise(flat, np.random.default_rng(0)))
    np.testing.assert_allclose(bank.ideal_arrays(state), _bank(rig).ideal_arrays(state), atol=1e-12)
    # moving: the gyro is the disturbance's own rate (base frame), the accelerometer the base's
    # gravity (its mount point sits at the base origin, which does not translate)
    disturbance = realise(rig.uav, np.random.default_rng(9))
    bank.set_base(disturbance)
    moving = bank.ideal_arrays(state)[base]
    m = disturbance.at(t)
    Rbs = rig.imus[base].R_body_sensor
    np.testing.assert_allclose(moving[:, 3:], np.degrees(m.omega) @ Rbs, atol=1e-9)
    np.testing.assert_allclose(moving[:, :3], -np.einsum("nji,j->ni", m.rotation, G) @ Rbs, atol=1e-9)
    assert np.degrees(np.abs(m.omega)).max() > 30.0  # 0.5 deg at 12 Hz: ~38 deg/s


def test_imu_timing_reads_each_imu_at_its_own_instant_on_the_moving_base(rig):
    # the reference per model on its own rows equals the bank's fast form, at shifted instants
    from hil.devices.emulator.imu_timing import ideal_at_reads

    disturbance = realise(rig.uav, np.random.default_rng(9))
    t = np.linspace(0.0, 0.5, 12)
    offsets = np.array([0.0, 4.1e-4])
    bank = _bank(rig)
    bank.set_base(disturbance)
    got = ideal_at_reads(bank, _state(rig, t), offsets)
    for j in range(len(rig.imus)):
        single = _bank(rig)
        single.set_base(disturbance)
        shifted = _state(rig, t + offsets[j])
        # the state at the shifted instant is taken on at constant acceleration: within its error
        np.testing.assert_allclose(got[j], single.ideal_arrays(shifted)[j], atol=5e-3)


def test_rig_servo_keys_reach_the_plant_and_other_rigs_keep_the_l16(rig):
    params = actuator_params(rig)
    assert {(p.motor_tau_s, p.full_speed_error_mm, p.deadband_mm) for p in params} == {(0.005, 2.0, 0.002)}
    assert actuator_params(resolve_rig("stewart_6ups_bench")) == [ActuatorParams()] * 6
    # a step of the target: one millisecond later each length rate is the first-order lag's,
    # v_cmd·(1 − exp(−h/τ)) with the drive round(127/e_full · error) and τ the rig's
    for name, tau in (("tripod_gimbal", 0.005), ("stewart_6ups_bench", 0.03)):
        other = resolve_rig(name)
        plant = Plant(other, rng=np.random.default_rng(0))
        target = np.array(plant.state.lengths_mm) + 0.5
        plant.set_targets(target.tolist())
        plant.step(0.001)
        drive = round(127 / 2.0 * 0.5)
        v_cmd = np.array([drive / 127 * a.max_speed_mm_s for a in other.actuators])
        np.testing.assert_allclose(plant.state.length_rate_mm_s, v_cmd * (1 - np.exp(-0.001 / tau)), rtol=1e-12)


def _session(rig, out: Path, disturbance) -> Path:
    config = SessionConfig(rig=rig, trajectory=trajectory_from_spec(rig, "random", 2.0, 0), out=out, rate_hz=100.0,
                           port=local_device_url(rig, EmulatorConfig.for_rig(rig, disturbance=disturbance), speed=1.5),
                           trajectory_spec="random")
    SessionRunner(config, progress=False).run()
    return out


def test_tripod_sessions_with_and_without_the_disturbance(rig, tmp_path):
    still = _session(rig, tmp_path / "still.mcap", None)
    moving = _session(rig, tmp_path / "uav.mcap", rig.uav)
    counts = {}
    for path in (still, moving):
        _, msgs = read_topics(path, ["/sim/base", "/device/sample"])
        counts[path.stem] = (sum(m.topic == "/sim/base" for m in msgs), sum(m.topic == "/device/sample" for m in msgs))
    assert counts["still"][0] == 0 and counts["still"][1] >= 150
    assert counts["uav"][0] == counts["uav"][1] >= 150  # one SIM_BASE per sample
    rec = read_recording(moving)
    samples = decode_samples(rec.rx_bytes, str(moving), rig)
    assert base_truth(decode_samples(read_recording(still).rx_bytes, str(still), rig)) is None
    truth = base_truth(samples).on_samples(samples.t_us)
    assert np.all(np.isfinite(truth.base_rpy_deg))
    # the platform's world attitude: the base's composed with the recorded pose relative to it
    _, sim = read_topics(moving, ["/sim/truth"])
    pose = {m.data["t_us"]: [m.data[k] for k in ("roll_deg", "pitch_deg", "yaw_deg")] for m in sim}
    rows = [i for i, t in enumerate(truth.t_us) if int(t) in pose]
    rel = np.radians([pose[int(truth.t_us[i])] for i in rows])
    world = rotation_rpy(*np.radians(truth.base_rpy_deg[rows]).T) @ rotation_rpy(*rel.T)
    np.testing.assert_allclose(world, rotation_rpy(*np.radians(truth.platform_rpy_deg[rows]).T), atol=1e-6)
    # the base IMU's gyro follows the rotor: tens of deg/s at 12 Hz (the still base's reads noise)
    base = rig.imu_index("base")
    gyro = samples.imu_raw.reshape(len(samples.t_us), len(rig.imus), 6)[:, base, 3:] * rig.imus[base].gyro_lsb_dps
    assert np.std(gyro[:, 0]) > 15.0
    # replay judges the platform's filters against its world tilt (what gravity tells its IMU)
    result = replay_session(moving)
    assert MOVING_BASE_NOTE in result.notes
    col = [b.name for b in rig.mechanism.bodies].index("platform") * 2
    world = truth.platform_rpy_deg[:, :2]
    ok = np.all(np.isfinite(world), axis=1)
    np.testing.assert_allclose(result.session.truth_angles_deg[ok, col:col + 2], world[ok], atol=1e-9)
    assert MOVING_BASE_NOTE not in replay_session(still).notes
    # the report's stabilisation section of a session that only rode the base: its lines are the
    # disturbance's (their amplitudes need more than this session's settling time)
    rec = read_stabilized(moving)
    assert rec.f1_hz == 12.0 and rec.orders == (1, 2, 3) and read_stabilized(still) is None
    lines = stabilization_section(rec)["metrics"]["harmonics"]
    assert [h["freq_hz"] for h in lines] == [12.0, 24.0, 36.0]


def test_the_recorded_disturbance_is_the_session_urls_over_the_rigs_table(rig):
    def meta(port):
        return {"session": {"configuration": json.dumps({"port": port})}}

    assert recorded_disturbance(meta("emu://tripod_gimbal?disturbance=uav"), rig) == rig.uav
    faster = recorded_disturbance(meta("emu://tripod_gimbal?seed=2&disturbance=uav&disturbance-rpm=540"), rig)
    assert faster.f1_hz == 2 * 540 / 60 and faster.orders == rig.uav.orders
    for port in ("emu://tripod_gimbal?seed=2", "/dev/ttyACM0", "emu://tripod_gimbal?disturbance=none"):
        assert recorded_disturbance(meta(port), rig) is None
