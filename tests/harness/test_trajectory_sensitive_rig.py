"""The random trajectory on a mechanism that is sensitive everywhere: the tripod gimbal's 10 mm
platform on 206 mm legs turns 6.6 °/mm at home, above the 6 °/mm singularity guard, so a
guard without its relative floor held the platform at its centre for the whole session."""

import numpy as np
import pytest

from hil.core import trajectory as T
from hil.core.rig import resolve_rig


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("tripod_gimbal")


def test_the_tripods_home_is_above_the_absolute_guard(rig):
    lo, hi = T._workspace(rig)
    centre = T.follow_constraints(rig.mechanism, 0.5 * (lo + hi))
    assert T._sensitivity_deg_per_mm(rig.mechanism, centre[None])[0] > T.MAX_SENSITIVITY_DEG_PER_MM


@pytest.mark.parametrize("seed", [1, 2])
def test_random_trajectory_covers_the_tripods_box_within_the_relative_guard(rig, seed):
    traj = T.random_trajectory(rig, 20.0, seed)
    lo, hi = T._workspace(rig)
    # every coordinate spans most of its range (the fill is 0.9 of it)
    assert np.all(np.ptp(traj.pose, axis=0) >= 0.8 * (hi - lo))
    centre = T.follow_constraints(rig.mechanism, 0.5 * (lo + hi))
    home = T._sensitivity_deg_per_mm(rig.mechanism, centre[None])[0]
    sens = T._sensitivity_deg_per_mm(rig.mechanism, traj.pose[::20])
    assert sens.max() <= T.SENSITIVITY_OVER_CENTRE * home * 1.05
    vmax = min(a.max_speed_mm_s for a in rig.actuators)
    assert traj.describe()["max_leg_speed_mm_s"] <= vmax * T.RANDOM_SPEED_MARGIN * (1 + 1e-6)
