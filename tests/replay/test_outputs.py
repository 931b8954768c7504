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


def test_overlay_number_text_is_json_dumps_byte_for_byte():
    from hil.host.replay_outputs import _Objects, _tokens

    rng = np.random.default_rng(4)
    v = np.concatenate([rng.choice([-1, 1], 4000) * 10.0 ** rng.uniform(-320, 308, 4000), rng.normal(size=2000),
                        [0.0, -0.0, 1e-4, 9.999999999999999e-05, 1e16, 5e-324, np.nan, np.inf, -np.inf]])
    rows = v[: v.size // 3 * 3].reshape(-1, 3)
    t_us = np.arange(rows.shape[0]) * 2000 - 7
    text = _Objects(t_us).string("kind", "sim\"ulation").number("x_mm", _tokens(rows[:, 0])).array(
        "angle_deg", rows[:, 1:]).encoded()

    def finite(x):
        return x if np.isfinite(x) else None

    expected = [json.dumps({"t_us": int(t), "kind": "sim\"ulation", "x_mm": finite(r[0]),
                            "angle_deg": [finite(r[1]), finite(r[2])]}, separators=(",", ":")).encode()
                for t, r in zip(t_us.tolist(), rows.tolist())]
    assert text == expected


def test_csv_text_reads_back_to_the_same_doubles(tmp_path):
    from hil.host.replay_outputs import csv_text

    rng = np.random.default_rng(8)
    v = rng.normal(size=(50, 4)) * 10.0 ** rng.uniform(-8, 8, (50, 4))
    v[3, 1], v[7, 2], v[9, 0] = np.nan, np.inf, -np.inf
    lines = csv_text(v).splitlines()
    assert len(lines) == 50 and lines[3].split(",")[1] == "nan" and lines[7].split(",")[2] == "inf"
    back = np.array([[float(x) for x in line.split(",")] for line in lines])
    assert np.array_equal(back, v, equal_nan=True)  # exact: the shortest text of each double


def test_csv_written_in_batches_is_the_whole_tables_text(tmp_path):
    from hil.host.replay_outputs import OVERLAY_BATCH, csv_columns, csv_text

    big = synthetic_session(n=2 * OVERLAY_BATCH + 7)
    names, values = csv_columns(big)
    text = write_csv(big, tmp_path / "estimates.csv").read_text()
    assert text == ",".join(names) + "\n" + csv_text(values)
    assert len(text.splitlines()) == values.shape[0] + 1
