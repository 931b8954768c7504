"""Bad input to `hil kin fk --method all` on the 6-UPS bench rig: lengths no pose can
assemble (an empty list, exit 1, never an error), NaN, a typo'd method, a wrong count."""

from __future__ import annotations

import json

import numpy as np
import pytest

import hil.core.kinematics.stewart_6ups_modes as modes
from hil.core.kinematics.interface import DK_INCONSISTENT, DK_INVALID_INPUT
from hil.core.kinematics.stewart_6ups import Stewart6UPS
from hil.core.rig import resolve_rig
from tests.badinput.conftest import Case, check_case, parametrize, run_hil


@pytest.fixture(autouse=True)
def forward_all_hook(monkeypatch):
    # Until the 6-UPS kind delegates `forward_all` to stewart_6ups_modes (a two-line hook in
    # stewart_6ups.py, which another change owns), the tests give it that delegation; once it
    # does, this fixture does nothing.
    if "forward_all" not in Stewart6UPS.capabilities:
        monkeypatch.setattr(Stewart6UPS, "capabilities", Stewart6UPS.capabilities | {"forward_all"})
        monkeypatch.setattr(Stewart6UPS, "forward_all", lambda self, lengths: modes.forward_all(self, lengths))


FK = ["kin", "fk", "--rig", "stewart_6ups_bench"]
SIX = ["200", "200", "200", "200", "200", "200"]

CASES = [
    Case("lengths-no-pose-assembles", FK + ["--lengths"] + ["10"] * 6 + ["--ignore-limits"],
         "hil: lengths [10.0, 10.0, 10.0, 10.0, 10.0, 10.0] mm: no real assembly mode (the legs cannot close): "
         "of 40 homotopy paths, 28 end on complex solutions, 12 at infinity", code=1),
    Case("lengths-nan", FK + ["--lengths", "nan"] + SIX[1:],
         "hil kin fk: error: argument --lengths: must be a finite number of mm in (0, 1e+06], got 'nan'"),
    Case("lengths-negative", FK + ["--lengths", "-5"] + SIX[1:],
         "hil kin fk: error: argument --lengths: must be a finite number of mm in (0, 1e+06], got '-5'"),
    Case("lengths-count", FK + ["--lengths", "200", "200", "200"],
         "hil: error: --lengths: rig '6ups-desk' (6ups) has 6 actuators (leg1 leg2 leg3 leg4 leg5 leg6), got 3 values"),
    Case("method-typo", FK + ["--lengths"] + SIX + ["--method", "al"],
         "hil kin fk: error: argument --method: invalid choice: 'al' (choose from 'all', 'nr')"),
    Case("length-outside-actuator", FK + ["--lengths", "300"] + SIX[1:],
         "hil: error: length of leg1 = 300 mm is outside its actuator range [168, 268] mm "
         "(--ignore-limits to solve the geometry anyway)"),
    Case("rig-missing", ["kin", "fk", "--rig", "{tmp}/none.toml", "--lengths"] + SIX,
         "re:hil: error: .*none\\.toml.*"),
    Case("perf-modes-fksgp-missing", ["perf", "modes", "--fksgp", "{tmp}/nowhere"],
         "hil: error: --fksgp {tmp}/nowhere: no solver66.py there (give the fkSGP repository's python/ folder)"),
    Case("perf-modes-fksgp-not-a-6-6-rig", ["perf", "modes", "--rig", "planar_3rpr_paper", "--fksgp", "{tmp}"],
         "hil: error: --fksgp: solver66 solves 6-6 platforms; rig '3rpr-paper' (planar_3rpr) is not one"),
    Case("perf-modes-lengths-nan", ["perf", "modes", "--lengths", "nan"] + SIX[1:],
         "hil perf modes: error: argument --lengths: must be a finite number of mm in (0, 1e+06], got 'nan'"),
    Case("perf-modes-lengths-count", ["perf", "modes", "--lengths", "100", "100"],
         "hil: error: --lengths: rig '6ups-dietmaier40' has 6 actuators, got 2 values"),
    Case("perf-orientation-planar-rig", ["perf", "orientation", "--rig", "planar_3rpr_paper"],
         "hil: error: --rig planar_3rpr_paper: a planar_3rpr rig; `hil perf orientation` times a spatial kind's "
         "orientation-based direct kinematics (the planar one is in `hil perf kin`)"),
]


@parametrize(CASES)
def test_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)


def test_no_mode_prints_the_empty_list_and_where_the_paths_ended(capfd):
    code, out, _ = run_hil(FK + ["--lengths"] + ["10"] * 6 + ["--ignore-limits", "--compact"], capfd=capfd)
    doc = json.loads(out)
    assert code == 1 and doc["solutions"] == []
    assert doc["paths"]["complex"] + doc["paths"]["at_infinity"] == doc["paths"]["tracked"] == 40


# --- the orientation-based direct kinematics' bad samples (issue 11, "Bad input") ---------------


def _bench_sample():
    mech = resolve_rig("stewart_6ups_bench").mechanism
    pose = np.array([4.0, -3.0, 205.0, 0.05, -0.04, 0.1])
    return mech, pose, mech.body_angles(pose)


def test_a_leg_direction_inconsistent_with_the_geometry_flags_the_sample():
    mech, pose, angles = _bench_sample()
    bad = angles.copy()
    bad[4] += np.radians(15)  # leg 3's u1: its line now misses its platform joint by centimetres
    batch = mech.forward_orientation(bad)
    single = mech.forward_orientation_float(bad)
    assert int(batch.status) & DK_INCONSISTENT and single[2] & DK_INCONSISTENT
    assert float(batch.residual) > 20.0  # mm, the default tolerance
    assert mech.forward_orientation(angles).status == 0


def test_nan_flags_the_sample_and_never_reaches_the_next_warm_start():
    # the streaming rule: a sample's yaw becomes the next warm start only if it is a pose
    mech, pose, angles = _bench_sample()
    nan = angles.copy()
    nan[7] = np.nan
    yaw = pose[5]
    outputs = []
    for sample in (angles, nan, angles):
        p, residual, status = mech.forward_orientation_float(sample, yaw_guess=yaw)
        outputs.append((p, status))
        if np.isfinite(p[5]):
            yaw = p[5]
    assert outputs[1][1] & DK_INVALID_INPUT and np.all(np.isnan(outputs[1][0]))
    assert yaw == pytest.approx(pose[5], abs=1e-9)
    np.testing.assert_allclose(outputs[2][0], pose, atol=1e-6)
    assert outputs[2][1] == 0
