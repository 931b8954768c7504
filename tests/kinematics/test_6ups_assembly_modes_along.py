"""Assembly modes along a 6-UPS trajectory (hil/core/evaluation/assembly_modes.py): the true
pose is always among the modes, NR warm-started in a wrong mode ends on a real mode of the last
lengths that is not the true pose (it stays), the orientation-based pose returns to the truth."""

from __future__ import annotations

import json

import numpy as np
import pytest

import hil.core.kinematics.stewart_6ups_modes as modes
from hil.core.evaluation.assembly_modes import assembly_modes_metrics, modes_along, sample_indices, wrong_mode_starts
from hil.core.kinematics.interface import pose_from_edge
from hil.core.kinematics.stewart_6ups import Stewart6UPS
from hil.core.rig import resolve_rig


@pytest.fixture(autouse=True)
def forward_all_hook(monkeypatch):
    # Until the 6-UPS kind delegates `forward_all` to stewart_6ups_modes (a two-line hook in
    # stewart_6ups.py, owned by another change), the tests give it that delegation.
    if "forward_all" not in Stewart6UPS.capabilities:
        monkeypatch.setattr(Stewart6UPS, "capabilities", Stewart6UPS.capabilities | {"forward_all"})
        monkeypatch.setattr(Stewart6UPS, "forward_all", lambda self, lengths: modes.forward_all(self, lengths))


@pytest.fixture(scope="module")
def trajectory():
    rig = resolve_rig("stewart_6ups_bench")
    mech = rig.mechanism
    centre = pose_from_edge(mech, [sum(rig.workspace[k]) / 2 for k in mech.pose_names])
    t = np.arange(60) / 200.0  # 0.3 s at 200 Hz
    amp = np.array([10.0, -8.0, 6.0, np.radians(4), np.radians(-3), np.radians(5)])
    truth = centre + amp * np.sin(2 * np.pi * 1.5 * t[:, None] + np.arange(6))
    return mech, truth, mech.lengths(truth), mech.body_angles(truth)


def test_the_true_pose_is_among_the_modes_and_they_come_in_mirror_pairs(trajectory):
    mech, truth, lengths, _ = trajectory
    along = modes_along(mech, lengths, truth, sample_indices(len(truth), 3))
    assert along.truth_found.all() and (along.warnings == 0).all()
    assert np.all(along.count % 2 == 0) and np.all(along.count >= 2)  # planar base: (z, −z) pairs


def test_nr_from_a_wrong_mode_stays_on_a_wrong_mode_and_orientation_dk_does_not(trajectory):
    mech, truth, lengths, angles = trajectory
    index = sample_indices(len(truth), 2, horizon=20)
    out = wrong_mode_starts(mech, lengths, truth, angles, index, horizon=20)
    n = out.nr["starts"]
    assert n > 0 and out.nr["stays"] + out.nr["recovers"] + out.nr["lost"] == n
    # independently: where NR stayed is an assembly mode of the last sample's lengths (the
    # per-leg lengths of its pose match them) that is not the true pose
    stays = np.flatnonzero(~np.all(np.abs(out.nr_pose - truth[out.end]) < 1e-3, axis=1))
    assert len(stays) == out.nr["stays"] >= 0.5 * n and out.nr["recovers"] == 0
    np.testing.assert_allclose(mech.lengths(out.nr_pose[stays]), lengths[out.end[stays]], atol=1e-6)
    assert out.orientation["starts"] == n and out.orientation["recovers"] == n and out.orientation["stays"] == 0
    np.testing.assert_allclose(out.orientation_pose, truth[out.end], atol=1e-6)


def test_the_replay_section_with_noisy_angles_is_json_and_keeps_the_contrast(trajectory):
    mech, truth, lengths, angles = trajectory
    noisy = angles + np.radians(np.random.default_rng(4).normal(0, 0.2, angles.shape))
    lengths = lengths.copy()
    lengths[7] = np.nan  # a sample without lengths is left out
    out = json.loads(json.dumps(assembly_modes_metrics(mech, lengths, truth, noisy, instants=3, horizon=15)))
    assert 7 not in out["instants"] and all(out["truth_among_modes"])
    nr, orient = out["wrong_mode_starts"]["nr"], out["wrong_mode_starts"]["orientation"]
    assert nr["starts"] == orient["starts"] > 0
    assert nr["stays_fraction"] >= 0.5 and orient["stays"] == 0 and orient["recovers"] == orient["starts"]
