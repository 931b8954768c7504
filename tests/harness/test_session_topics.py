"""The session's per-sample messages (hil.host.session_topics) are json.dumps of the same dicts,
keyed as their schemas in hil.host.recording.TOPIC_SCHEMAS say, for every kind."""

import json
import math

import pytest

from hil.core.rig import resolve_rig
from hil.host.recording import TOPIC_SCHEMAS
from hil.host.session_topics import SessionTopics, topic_template


def _dumps(doc) -> bytes:
    return json.dumps(doc, separators=(",", ":")).encode()


@pytest.mark.parametrize("rig_name", ["planar_3rpr_paper", "stewart_6ups_bench"])
def test_each_topic_is_json_dumps_of_its_values_in_schema_order(rig_name):
    rig = resolve_rig(rig_name)
    topics = SessionTopics(rig)
    n_imu, n_act = len(rig.imus), len(rig.actuators)
    imu = [(-1) ** k * (97 * k + 13) for k in range(6 * n_imu)]
    pot = list(range(100, 100 + n_act))
    drive = [-(k * 7) for k in range(n_act)]
    assert topics.sample(5, 4, 3, imu, pot, drive, 6) == _dumps(
        {"t_us": 5, "t_device_us": 4, "seq": 3, "imu": imu, "pot": pot, "drive": drive, "state": 6})
    state = 0b101
    for i, (topic, data) in enumerate(topics.imus(7, imu, state)):
        assert topic == f"/imu/{rig.imus[i].name}"
        a, g = rig.imus[i].accel_lsb_mps2, rig.imus[i].gyro_lsb_dps
        assert data == _dumps({"t_us": 7, "accel_mps2": [v * a for v in imu[6 * i:6 * i + 3]],
                               "gyro_dps": [v * g for v in imu[6 * i + 3:6 * i + 6]], "valid": bool(state >> i & 1)})
    lengths = [200.0 + k / 3 for k in range(n_act)]
    for k, (topic, data) in enumerate(topics.actuators(8, pot, lengths, drive)):
        assert topic == f"/actuator/{rig.actuators[k].name}"
        assert data == _dumps({"t_us": 8, "pot_raw": pot[k], "length_mm": lengths[k], "drive": drive[k]})
    keys = [c.edge_name for c in rig.mechanism.pose_coordinates]
    pose = [1.5 * k - 2.0 for k in range(len(keys))]
    pose[-1] = math.nan  # NaN has no JSON form: null
    angles = [0.25 * k for k in range(7)]
    doc = {"t_us": 9, **dict(zip(keys, pose[:-1] + [None])), "length_mm": lengths, "angle_deg": angles}
    assert topics.sim_truth(9, pose, lengths, angles) == _dumps(doc)
    # a device that sends another count of pose values: the kind's first keys, in order
    assert topics.sim_truth(9, pose[:1], lengths, angles) == _dumps(
        {"t_us": 9, keys[0]: pose[0], "length_mm": lengths, "angle_deg": angles})
    assert topics.sim_truth(9, pose[:-1] + [0.5, 7.0], lengths, angles) == _dumps(
        {"t_us": 9, **dict(zip(keys, pose[:-1] + [0.5])), "length_mm": lengths, "angle_deg": angles})
    assert topics.estimate(10, "lls2", 1.25, None, -3.0) == _dumps(
        {"t_us": 10, "method": "lls2", "x_mm": 1.25, "y_mm": None, "gamma_deg": -3.0})
    assert topics.estimate(10, "lls2", 1.25, None, -3.0, 1) == _dumps(
        {"t_us": 10, "method": "lls2", "x_mm": 1.25, "y_mm": None, "gamma_deg": -3.0, "status": 1})
    assert topics.estimate_nr(11, None, None, None, 2, 3.5e-7) == _dumps(
        {"t_us": 11, "method": "nr", "x_mm": None, "y_mm": None, "gamma_deg": None, "status": 2, "residual_mm": 3.5e-7})
    assert topics.estimate_nr(11, 1.0, 2.0, 3.0, 32, None) == _dumps(
        {"t_us": 11, "method": "nr", "x_mm": 1.0, "y_mm": 2.0, "gamma_deg": 3.0, "status": 32, "residual_mm": None})


def test_templates_follow_the_schema_and_refuse_what_it_does_not_declare():
    for name in ("hil.DeviceSample", "hil.ImuSample", "hil.ActuatorSample", "hil.PoseEstimate"):
        props = list(TOPIC_SCHEMAS[name][0]["properties"])
        filled = topic_template(name) % tuple(["0"] * len(props))
        assert list(json.loads(filled)) == props
    with pytest.raises(ValueError, match="no properties"):
        topic_template("hil.ImuSample", ["t_us", "accel_mps2", "gyro_dps", "valid", "temperature_c"])
    with pytest.raises(ValueError, match="required"):
        topic_template("hil.SimTruth", ["t_us", "x_mm"])
