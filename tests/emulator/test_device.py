"""The emulated controller's protocol, timing, watchdog and faults, driven through raw bytes."""

import math

import numpy as np
import pytest

from firmware_proto import FLAG_ACK_REQUESTED, PROTO_MAJOR, SCHEMA_HASH, StreamDecoder, encode_frame
from firmware_proto import messages as m
from firmware_proto.samples import as_sample, is_sample
from hil.devices.emulator.device import EmulatedDevice, EmulatorConfig
from hil.devices.emulator.faults import FaultConfig
from hil.core.estimation.pipeline import leg_set_name
from hil.core.rig import resolve_rig


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("planar_3rpr_paper")


class Host:
    """Sends frames to an in-process device and decodes what comes back."""

    def __init__(self, device):
        self.device = device
        self.decoder = StreamDecoder()
        self.seq = 0
        self.frames = []

    def send(self, msg, ack=True):
        self.device.receive(encode_frame(msg, self.seq, FLAG_ACK_REQUESTED if ack else 0))
        self.seq += 1

    def run(self, until_us):
        out = self.device.advance(until_us)
        got = self.decoder.feed(b"".join(out))
        self.frames += got
        return got

    def of(self, cls, frames=None):
        return [f.msg for f in (self.frames if frames is None else frames) if isinstance(f.msg, cls)]


def test_ping_info_and_ack_semantics(rig):
    dev = EmulatedDevice(rig)
    host = Host(dev)
    host.send(m.Ping(host_time_us=123456), ack=False)
    host.send(m.GetInfo(), ack=False)
    host.send(m.Configure(period_us=5000, sensor_mask=0x10F, work_mode=4, watchdog_ms=0))
    host.send(m.Configure(period_us=10, sensor_mask=0x10F, work_mode=4, watchdog_ms=0))  # below min period
    host.send(m.Configure(period_us=5000, sensor_mask=0x10F, work_mode=9, watchdog_ms=0))  # not a Table 2 row
    frames = host.run(1000)
    assert host.of(m.Pong)[0].host_time_us == 123456
    info = host.of(m.Info)[0]
    assert (info.proto_major, info.schema_hash, info.device_kind) == (PROTO_MAJOR, SCHEMA_HASH, 1)
    assert bytes(info.rig_id).rstrip(b"\0").decode() == rig.rig_id
    assert [(a.acked_id, a.acked_seq) for a in host.of(m.Ack)] == [(m.Configure.MSG_ID, 2)]
    assert [(n.acked_seq, n.reason) for n in host.of(m.Nack)] == [(3, 3), (4, 3)]
    assert [f.seq for f in frames] == list(range(len(frames)))  # device seq counts every frame


def test_streaming_at_the_configured_period_with_sim_truth(rig):
    dev = EmulatedDevice(rig, EmulatorConfig(jitter_us=0.0))
    host = Host(dev)
    host.send(m.Configure(period_us=2500, sensor_mask=0x10F, work_mode=4, watchdog_ms=0))
    host.send(m.Start())
    host.run(1_000_000)
    samples = host.of(m.Sample)
    truth = host.of(m.SimTruth)
    assert len(samples) == 400 and len(truth) == 400
    assert np.allclose(np.diff([s.t_us for s in samples]), 2500)
    assert [t.t_us for t in truth] == [s.t_us for s in samples]
    assert all(s.state & 0x0F == 0x0F for s in samples)
    host.send(m.Configure(period_us=5000, sensor_mask=0x10F, work_mode=4, watchdog_ms=0))
    host.send(m.Stop())
    got = host.run(1_100_000)
    assert host.of(m.Nack, got)[0].reason == 4  # busy: CONFIGURE while streaming
    assert not any(isinstance(f.msg, m.Sample) for f in host.run(1_500_000))


def test_overruns_are_counted_and_flagged_like_firmware(rig):
    dev = EmulatedDevice(rig, EmulatorConfig(jitter_us=0.0, speedup=1.0))  # the paper's Mega speed
    host = Host(dev)
    host.send(m.Configure(period_us=5000, sensor_mask=0x10F, work_mode=4, watchdog_ms=0))
    host.send(m.Start())
    host.run(2_000_000)
    samples = host.of(m.Sample)
    rate = 1e6 / np.mean(np.diff([s.t_us for s in samples]))
    assert abs(rate - 57.85) < 0.05  # Table 2, row 4
    assert all(s.state & 0x200 for s in samples[1:])
    host.send(m.GetStatus(), ack=False)
    status = host.of(m.Status, host.run(2_001_000))[0]
    assert status.loop_overruns == len(samples) - 1
    assert status.samples_sent == len(samples)


def test_watchdog_stops_the_actuators_after_host_silence(rig):
    dev = EmulatedDevice(rig)
    host = Host(dev)
    host.send(m.Configure(period_us=5000, sensor_mask=0x10F, work_mode=4, watchdog_ms=200))
    lengths = dev.plant.state.lengths_mm
    host.send(m.SetTargets(length_um=tuple(int((v + 8.0) * 1000) for v in lengths)))
    host.send(m.Start())
    host.run(150_000)
    assert not any(s.state & 0x100 for s in host.of(m.Sample))
    host.run(600_000)  # silent for 600 ms > 200 ms
    late = [s for s in host.of(m.Sample) if s.t_us > 300_000]
    assert late and all(s.state & 0x100 for s in late) and all(s.drive == (0, 0, 0) for s in late)
    assert dev.counters.watchdog_trips == 1
    host.send(m.Ping(host_time_us=1), ack=False)  # any valid frame feeds it again
    fresh = host.of(m.Sample, host.run(700_000))
    assert fresh and not fresh[-1].state & 0x100


def test_dead_imu_stall_and_reboot_faults(rig):
    faults = FaultConfig(imu_dead=2, imu_dead_at_s=0.5, stall_at_s=1.0, stall_s=0.3, reboot_at_s=2.0)
    dev = EmulatedDevice(rig, EmulatorConfig(faults=faults, jitter_us=0.0))
    boot_id = dev.boot_id
    host = Host(dev)
    host.send(m.Configure(period_us=10_000, sensor_mask=0x10F, work_mode=4, watchdog_ms=0))
    host.send(m.Start())
    host.run(1_900_000)
    samples = host.of(m.Sample)
    dead = [s for s in samples if s.t_us >= 500_000]
    assert all(not s.state & 0x04 and s.imu[12:18] == (0,) * 6 for s in dead)
    assert all(s.state & 0x0B == 0x0B for s in samples)
    gaps = np.diff([s.t_us for s in samples])
    assert gaps.max() >= 300_000  # nothing during the stall ...
    after = [s for s in samples if s.t_us > 1_000_000][0]
    assert after.state & 0x200  # ... and the loop reports the overrun
    assert dev.counters.i2c_errors == len(dead)
    host.run(2_500_000)
    assert dev.boot_id != boot_id and dev.boots == 2
    assert not dev.streaming
    logs = host.of(m.Log)
    assert bytes(logs[-1].text) == b"boot"
    host.send(m.GetInfo(), ack=False)
    assert host.of(m.Info, host.run(2_600_000))[0].boot_id == dev.boot_id


def test_muted_samples_fault_keeps_answering_commands(rig):
    dev = EmulatedDevice(rig, EmulatorConfig(faults=FaultConfig(mute_samples_at_s=0.5), jitter_us=0.0))
    host = Host(dev)
    host.send(m.Configure(period_us=10_000, sensor_mask=0x10F, work_mode=4, watchdog_ms=0))
    host.send(m.Start())
    host.run(1_000_000)
    samples = host.of(m.Sample)
    # 0.01, 0.02, ... 0.49 s: the samples before the fault, then none, SIM_TRUTH included
    assert [s.t_us for s in samples] == list(range(10_000, 500_000, 10_000))
    assert [t.t_us for t in host.of(m.SimTruth)] == [s.t_us for s in samples]
    host.send(m.Ping(host_time_us=7), ack=False)
    host.send(m.GetStatus(), ack=False)
    later = host.run(1_500_000)
    assert host.of(m.Pong, later)[0].host_time_us == 7
    assert host.of(m.Status, later)[0].samples_sent == len(samples)  # it counts what it sent
    assert not any(is_sample(f.msg) for f in later) and dev.streaming


def test_disconnect_fault_ends_the_link(rig):
    dev = EmulatedDevice(rig, EmulatorConfig(faults=FaultConfig(disconnect_at_s=0.25), jitter_us=0.0))
    host = Host(dev)
    host.send(m.Configure(period_us=5000, sensor_mask=0x10F, work_mode=4, watchdog_ms=0))
    host.send(m.Start())
    host.run(1_000_000)
    assert dev.disconnected
    assert max(s.t_us for s in host.of(m.Sample)) <= 250_000


def test_accelerometer_angle_variances_are_of_the_papers_order(rig):
    """Accelerometer-only angles (eq. (3)) on the paper-like randomised 14 s trajectory have error
    variances of the paper's order (9.15-32.43 deg²), with the project's estimators."""
    from hil.core.estimation.config import EstimatorConfig
    from hil.core.estimation.pipeline import estimate_batch
    from hil.core.trajectory import random_trajectory

    traj = random_trajectory(rig, 14.0, seed=0)
    dev = EmulatedDevice(rig)
    host = Host(dev)
    period = int(1e6 / 57.85)  # the paper's rate
    host.send(m.Configure(period_us=period, sensor_mask=0x10F, work_mode=4, watchdog_ms=0))
    host.send(m.SetTargets(length_um=tuple(int(v * 1000) for v in traj.lengths_at(0.0))))
    host.send(m.Start())
    t = 0
    while t < 14_000_000:
        host.send(m.SetTargets(length_um=tuple(int(v * 1000) for v in traj.lengths_at(t * 1e-6))), ack=False)
        t += 20_000
        host.run(t)
    samples = host.of(m.Sample)
    truth = host.of(m.SimTruth)
    t_us = np.array([s.t_us for s in samples], dtype=np.int64)
    imu = np.array([s.imu for s in samples]).reshape(-1, 4, 6)
    est = estimate_batch(rig, EstimatorConfig(filter="accel"), t_us, imu)
    err = (est.angle_acc_deg - np.array([tr.angle_deg for tr in truth]) + 180.0) % 360.0 - 180.0
    variances = err.var(axis=0)
    assert np.all(variances > 9.15 / 3) and np.all(variances < 32.43 * 2), variances
    assert variances.max() > 9.15 and variances.min() < 32.43
    # and the true geometry makes potentiometer lengths differ from the nominal IK of the true pose
    from hil.core.kinematics import planar_3rpr
    from hil.core.rig import pot_to_length_mm

    pose = np.array([tr.pose for tr in truth])
    pose[:, 2] = np.radians(pose[:, 2])
    length_err = pot_to_length_mm(rig, np.array([s.pot for s in samples])) - planar_3rpr.inverse(rig.mechanism, pose)[0]
    assert -6.0 < length_err.min() < -0.5 and 0.5 < length_err.max() < 4.0
    assert dev.plant.jams == 0
    assert math.isfinite(variances.sum())


def test_work_modes_read_what_their_table_2_row_reads(rig):
    for mode, imus_read, pots_read, moves in ((1, False, True, False), (2, True, False, False),
                                               (3, False, True, True), (4, True, True, True)):
        dev = EmulatedDevice(rig)
        host = Host(dev)
        host.send(m.Configure(period_us=5000, sensor_mask=0x10F, work_mode=mode, watchdog_ms=0))
        start = dev.plant.state.lengths_mm
        host.send(m.SetTargets(length_um=tuple(int((v + 3.0) * 1000) for v in start)))
        host.send(m.Start())
        host.run(500_000)
        sent = [f.msg for f in host.frames if is_sample(f.msg)]
        assert sent and all(isinstance(s, m.Sample if imus_read else m.SamplePots) for s in sent), mode
        samples = [as_sample(s, len(rig.imus)) for s in sent]
        assert all(any(s.imu) == imus_read and (s.state & 0x0F == 0x0F) == imus_read for s in samples), mode
        assert all(any(s.pot) == pots_read for s in samples), mode
        moved = np.abs(dev.plant.state.lengths_mm - start).max() > 1.0
        assert moved == moves, mode
        assert not host.of(m.Onboard)


@pytest.mark.parametrize("mode, mask, kind", [
    (1, 0x100, m.SamplePots), (3, 0x10F, m.SamplePots), (7, 0x100, m.SamplePots), (2, 0x100, m.SamplePots),
    (0x6C, 0x100, m.SamplePots), (4, 0x10F, m.Sample), (2, 0x0F, m.Sample), (0x5A, 0x101, m.Sample),
], ids=["row1", "row3-mask-with-imus", "row7", "row2-mask-without-imus", "row6c-mask-without-imus", "row4", "row2",
        "row5a-one-imu"])
def test_streams_that_read_no_imu_send_sample_pots_as_the_firmware(rig, mode, mask, kind):
    """The firmware's rule (tests/firmware/test_link_and_control.py has the same cases): a
    stream whose mode and mask read no IMU sends SAMPLE_POTS, 24 bytes on the wire."""
    dev = EmulatedDevice(rig, EmulatorConfig(sim_truth=False))
    host = Host(dev)
    host.send(m.Configure(period_us=5000, sensor_mask=mask, work_mode=mode, watchdog_ms=0))
    host.send(m.Start())
    host.run(200_000)
    host.send(m.Stop())
    host.send(m.GetStatus())
    host.run(210_000)
    samples = [f.msg for f in host.frames if is_sample(f.msg)]
    assert len(samples) >= 10 and all(isinstance(s, kind) for s in samples)
    assert len(encode_frame(samples[0], 0)) == (24 if kind is m.SamplePots else 72)
    assert host.of(m.Status)[-1].samples_sent == len(samples)
    if kind is m.SamplePots:
        assert all(s.state & 0x0F == 0 for s in samples)


def test_onboard_results_of_modes_5_to_7_match_the_host_estimators(rig):
    from hil.core.estimation.config import EstimatorConfig
    from hil.core.estimation.pipeline import estimate_batch
    from hil.core.trajectory import sine_trajectory

    traj = sine_trajectory(rig, 2.0)
    for mode, filt in ((0x5B, "complementary"), (0x6C, "kalman"), (7, None)):
        dev = EmulatedDevice(rig)
        host = Host(dev)
        host.send(m.Configure(period_us=10_000, sensor_mask=0x10F, work_mode=mode, watchdog_ms=0))
        host.send(m.Start())
        t = 0
        while t < 2_000_000:
            host.send(m.SetTargets(length_um=tuple(int(v * 1000) for v in traj.lengths_at(t * 1e-6))), ack=False)
            t += 20_000
            host.run(t)
        samples = [as_sample(f.msg, len(rig.imus)) for f in host.frames if is_sample(f.msg)]
        onboard = host.of(m.Onboard)
        assert [o.t_us for o in onboard] == [s.t_us for s in samples]
        assert all(o.work_mode == mode and o.compute_us > 0 for o in onboard)
        t_us = np.array([s.t_us for s in samples], dtype=np.int64)
        imu = np.array([s.imu for s in samples]).reshape(-1, 4, 6)
        pot = np.array([s.pot for s in samples])
        if filt is None:  # row 7: Newton-Raphson on the potentiometer lengths
            est = estimate_batch(rig, EstimatorConfig(), t_us, imu, pot)
            host_pose = np.column_stack([est.nr_x_mm, est.nr_y_mm, est.nr_gamma_deg])
            assert all(np.isnan(o.angle_deg).all() for o in onboard)
        else:
            est = estimate_batch(rig, EstimatorConfig(filter=filt, lls_leg_sets=((1, 3),)), t_us, imu)
            np.testing.assert_allclose([o.angle_deg for o in onboard], est.angle_deg, atol=1e-3)
            track = est.lls[leg_set_name((1, 3))]
            host_pose = np.column_stack([track.x_mm, track.y_mm, track.gamma_deg])
        got = np.array([o.pose for o in onboard])
        if mode == 0x5B:
            assert np.isnan(got).all()  # row 5: angles only
        else:
            np.testing.assert_allclose(got, host_pose, atol=2e-2, rtol=1e-5)
