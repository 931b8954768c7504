"""Replay of an emulated session whose leg-2 IMU dies (--fault-imu-dead): its angles are NaN
from the hold time on, metrics.json counts them, and the statistics exclude them."""

import json
from pathlib import Path

import numpy as np

from hil.devices.emulator.device import EmulatorConfig
from hil.devices.emulator.faults import FaultConfig
from hil.core.estimation.pipeline import STATUS_IMU_DEAD
from hil.host.replay import replay_session
from hil.host.replay_outputs import write_replay_outputs
from hil.core.rig import resolve_rig
from hil.host.session import SessionConfig, SessionRunner
from hil.core.trajectory import trajectory_from_spec
from hil.devices.urls.devices import local_device_url

from .conftest import RATE_HZ


def test_a_dead_imu_is_counted_and_excluded_in_replay_metrics(tmp_path):
    rig = resolve_rig("planar_3rpr_paper")
    index = rig.imu_index("leg2")
    out = tmp_path / "dead.mcap"
    SessionRunner(SessionConfig(rig=rig, trajectory=trajectory_from_spec(rig, "random", 3.0, 2), out=Path(out),
                                rate_hz=RATE_HZ,
                                port=local_device_url(rig, EmulatorConfig(seed=2, faults=FaultConfig(
                                    imu_dead=index, imu_dead_at_s=1.0)), speed=8.0),
                                trajectory_spec="random"), progress=False).run()
    result = replay_session(out)
    t = result.samples.t_us
    est = result.estimates.by_filter["kalman"]
    # Independently of the pipeline: the emulator zeroes the dead IMU's registers from 1.0 s of device
    # time; the estimator calls it dead once they have stayed unchanged for the hold time.
    zero = np.all(result.samples.imu_raw.reshape(-1, 4, 6)[:, index] == 0, axis=1)
    first_zero = int(np.argmax(zero))
    assert zero[first_zero:].all() and 0.95e6 <= result.samples.t_device_us[first_zero] <= 1.05e6
    expected = (t - t[first_zero]) >= round(result.config.dead_imu_hold_s * 1e6)
    assert est.imu_dead[:, 1].tolist() == expected.tolist()
    for filt, angles in result.estimates.angles_deg.items():
        assert np.all(np.isnan(angles[expected, 1])), filt
    assert np.all(est.status[expected] & STATUS_IMU_DEAD)
    paths = write_replay_outputs(result, tmp_path / "replay")
    metrics = json.loads(paths["metrics"].read_text())
    assert metrics["invalid_samples"]["imu_dead"] == {"leg1": 0, "leg2": int(expected.sum()), "leg3": 0, "platform": 0}
    have_truth = np.isfinite(result.session.truth_angles_deg[:, 1])
    for filt in ("accel", "complementary", "kalman"):
        n = metrics["orientation"][filt]["leg2"]["n"]
        assert n == int(np.sum(have_truth & np.isfinite(result.estimates.angles_deg[filt][:, 1])))
        assert n <= int(np.sum(have_truth & ~expected))
    # The fused LLS falls back to legs 1 and 3 while leg 2 is dead; the paper's {1, 3} is untouched.
    assert np.isfinite(result.estimates.poses["lls3_kalman"][expected]).all()
    assert any("dead IMU" in note for note in result.notes)
