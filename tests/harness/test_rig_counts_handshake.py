"""Protocol 2.0 sizes the samples by the rig: INFO reports the device's IMU and actuator counts,
the handshake refuses a device built for another rig in one line naming both, and a device
for the session's rig streams samples of exactly its shape."""

import numpy as np
import pytest

from firmware_proto import messages as m
from firmware_proto.samples import is_sample
from hil.host.device import DeviceClient, IncompatibleDevice
from hil.devices.emulator.device import EmulatedDevice
from hil.devices.emulator.pty import PtyLink
from hil.core.kinematics.interface import pose_to_edge
from hil.cli import main as hil_main
from hil.host.recorded import ReplayError, read_recording
from hil.host.recorded_samples import decode_samples
from hil.host.truth import simulation_truth
from hil.core.rig import resolve_rig


@pytest.fixture(scope="module")
def rigs():
    return {name: resolve_rig(name) for name in ("planar_3rpr_paper", "stewart_6ups_bench")}


@pytest.mark.parametrize("device_rig, session_rig, message", [
    ("planar_3rpr_paper", "stewart_6ups_bench", "device reports 4 IMUs and 3 actuators; the rig stewart_6ups_bench has 7 and 6"),
    ("stewart_6ups_bench", "planar_3rpr_paper", "device reports 7 IMUs and 6 actuators; the rig planar_3rpr_paper has 4 and 3"),
])
def test_a_device_built_for_another_rig_is_refused_naming_both_counts(rigs, device_rig, session_rig, message):
    with PtyLink(EmulatedDevice(rigs[device_rig])) as link:
        client = DeviceClient(link.path, rig=rigs[session_rig])
        with pytest.raises(IncompatibleDevice) as err:
            client.open()
        assert str(err.value) == f"{link.path}: {message}"
        assert "\n" not in str(err.value)


@pytest.mark.parametrize("name", ["planar_3rpr_paper", "stewart_6ups_bench"])
def test_a_device_for_the_rig_reports_its_counts_and_streams_samples_of_its_shape(rigs, name):
    rig = rigs[name]
    n_imu, n_act = len(rig.imus), len(rig.actuators)
    with PtyLink(EmulatedDevice(rig)) as link:
        client = DeviceClient(link.path, rig=rig)
        try:
            info = client.open()
            assert (info.imu_count, info.act_count) == (n_imu, n_act)
            assert info.sensor_mask == (1 << n_imu) - 1 | m.SensorMask.POTS
            client.configure(5000, watchdog_ms=0)  # default mask: every sensor INFO reported
            client.set_targets([a.min_length_mm + 0.5 * a.stroke_mm for a in rig.actuators], wait_ack=True)
            with pytest.raises(Exception, match="NACK|refused|reason"):
                client.set_targets([a.min_length_mm for a in rig.actuators][:-1], wait_ack=True)  # another rig's count
            client.start()
            samples = []
            while len(samples) < 5:
                frame = client.frames.get(timeout=5)
                if is_sample(frame.msg):
                    samples.append(frame.msg)
            client.stop()
        finally:
            client.close()
    assert all(type(s) is m.Sample and len(s.imu) == 6 * n_imu and len(s.pot) == len(s.drive) == n_act
               for s in samples)
    assert all(s.state & m.SampleState.IMU_VALID == (1 << n_imu) - 1 for s in samples)


def test_a_6ups_session_records_and_replays_arrays_of_the_rigs_sizes(rigs, tmp_path, capsys):
    """The recording of a 6-UPS session decodes to 6·7 IMU registers and 6 pots per sample, its
    truth to the kind's 6 pose coordinates and 14 body angles (12 U-joint, roll, pitch), and
    the /sim/truth topic names the kind's pose keys; the recorded rig checks the counts."""
    rig = rigs["stewart_6ups_bench"]
    out = tmp_path / "s.mcap"
    assert hil_main(["run", "--emulate", "--rig", "stewart_6ups_bench", "--trajectory", "random", "--duration", "1",
                     "--rate", "200", "--no-progress", "--out", str(out)]) == 0
    capsys.readouterr()
    rec = read_recording(out, with_frames=False)
    samples = decode_samples(rec.rx_bytes, str(out), rig)
    assert samples.imu_raw.shape[1:] == (42,) and samples.pot_raw.shape[1:] == samples.drive.shape[1:] == (6,)
    assert len(samples.t_us) >= 190
    truth = simulation_truth(samples, rec)
    assert truth.pose.shape[1] == 6 and truth.angles.shape[1] == 14
    keys = [c.edge_name for c in rig.mechanism.pose_coordinates]
    assert keys == ["x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg"]
    assert all(set(keys) <= set(m) and len(m["angle_deg"]) == 14 and len(m["length_mm"]) == 6 for m in rec.sim_truth)
    # the wire and the topic carry the same truth (replay's truth is in mm + rad)
    wire_pose = pose_to_edge(rig.mechanism, truth.pose[: len(rec.sim_truth)])
    topic_pose = np.array([[m[k] for k in keys] for m in rec.sim_truth])
    assert np.allclose(wire_pose, topic_pose, rtol=1e-12, atol=1e-12)
    with pytest.raises(ReplayError, match="recorded samples carry 7 IMUs and 6 actuators; the recorded rig has 4 and 3"):
        decode_samples(rec.rx_bytes, str(out), rigs["planar_3rpr_paper"])
