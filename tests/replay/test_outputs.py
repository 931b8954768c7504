"""Replay outputs: the per-sample CSV and the overlay MCAP carry the same numbers."""

import json

import numpy as np
import pytest
from mcap.reader import make_reader

from hil.core.evaluation.errors import angle_error_deg
from hil.host.device_time import unwrap_u32
from hil.host.replay_outputs import write_csv, write_overlay_mcap
from tests.report.synthetic_session import synthetic_session


@pytest.fixture(scope="module")
def session():
    return synthetic_session(n=300)


def test_csv_holds_estimates_and_errors_per_sample(session, tmp_path):
    path = write_csv(session, tmp_path / "estimates.csv")
    header = path.read_text().splitlines()[0].split(",")
    data = np.genfromtxt(path, delimiter=",", skip_header=1)
    assert data.shape == (300, len(header))
    col = {name: data[:, i] for i, name in enumerate(header)}
    np.testing.assert_allclose(col["lls3_kalman_x_mm"], session.poses["lls3_kalman"][:, 0], rtol=1e-9)
    np.testing.assert_allclose(col["err_nr_y_mm"], session.poses["nr"][:, 1] - session.truth_pose[:, 1], atol=1e-6)
    np.testing.assert_allclose(col["err_accel_platform_deg"],
                               angle_error_deg(session.angles_deg["accel"][:, 3], session.truth_angles_deg[:, 3]), atol=1e-6)


def test_overlay_mcap_uses_the_recording_log_times(session, tmp_path):
    t_us = (session.t_s * 1e6).astype(np.int64) + 123
    log_ns = 1_700_000_000_000_000_000 + t_us * 1000 + 777
    path = write_overlay_mcap(session, t_us, log_ns, tmp_path / "estimates.mcap")
    per_topic: dict[str, list] = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            per_topic.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))
            assert schema.encoding == "jsonschema"
    assert {"/replay/truth", "/replay/pose/nr", "/replay/pose/lls2_kalman", "/replay/orientation/kalman"} <= set(per_topic)
    msgs = per_topic["/replay/pose/lls2_kalman"]
    assert [lt for lt, _ in msgs] == log_ns.tolist()
    assert msgs[10][1]["x_mm"] == pytest.approx(session.poses["lls2_kalman"][10, 0])
    assert msgs[10][1]["err_gamma_deg"] == pytest.approx(
        float(angle_error_deg(session.poses["lls2_kalman"][10, 2], session.truth_pose[10, 2])))


def test_u32_timestamps_unwrap_across_the_wrap():
    t = np.array([2**32 - 20_000, 2**32 - 3_000, 14_000, 31_000])
    assert np.diff(unwrap_u32(t)).tolist() == [17_000, 17_000, 17_000]
