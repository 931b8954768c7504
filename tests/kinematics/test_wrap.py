"""The bench's one angle wrap: [-180°, 180°) and [-π, π), the same for floats and arrays, and the
same function wherever a module offers one."""

import math

import numpy as np
import pytest

import hil.core.estimation.accel as accel
import hil.core.estimation.complementary as complementary
import hil.core.estimation.kalman as kalman
import hil.core.evaluation as evaluation
import hil.core.kinematics._planar_3rpr_kinematics as planar_3rpr_kinematics
import hil.core.rig as rig
from hil.core.kinematics.interface import wrap_angle, wrap_deg


def test_plus_180_wraps_to_minus_180_and_minus_180_stays():
    assert wrap_deg(180.0) == -180.0 and wrap_deg(-180.0) == -180.0
    assert wrap_deg(540.0) == -180.0 and wrap_deg(-540.0) == -180.0
    assert wrap_angle(math.pi) == -math.pi and wrap_angle(-math.pi) == -math.pi
    # the float just below 180 rounds to a whole turn in (a + 180) % 360 and wraps to -180: the
    # same angle; every form of the wrap (floats, arrays) does so alike
    below = float(np.nextafter(180.0, 0.0))
    assert wrap_deg(below) == -180.0 == wrap_deg(np.array([below]))[0]
    assert wrap_deg(179.9) == pytest.approx(179.9, abs=1e-12)


def test_floats_stay_floats_and_arrays_give_the_same_values():
    values = np.array([-725.5, -360.0, -180.0, -179.999, -0.0, 0.0, 0.25, 179.999, 180.0, 359.0, 1e6, 1e-300])
    as_floats = [wrap_deg(float(v)) for v in values]
    assert all(type(v) is float for v in as_floats)
    np.testing.assert_array_equal(wrap_deg(values), as_floats)
    wrapped = wrap_deg(values)
    assert np.all((wrapped >= -180.0) & (wrapped < 180.0))
    # an independent check: the wrapped angle differs from the input by whole turns
    np.testing.assert_allclose(np.mod(values - wrapped, 360.0) % 360.0, 0.0, atol=1e-6)
    np.testing.assert_array_equal(wrap_angle(np.radians(values)), [wrap_angle(float(v)) for v in np.radians(values)])


def test_nan_and_inf_give_nan():
    assert math.isnan(wrap_deg(math.nan)) and math.isnan(wrap_deg(math.inf))


@pytest.mark.parametrize("module", [rig, accel, complementary, kalman, evaluation])
def test_every_module_reaches_the_one_wrap_deg(module):
    assert module.wrap_deg is wrap_deg


def test_the_radian_wrap_is_one_function_too():
    assert rig.wrap_rad is wrap_angle and planar_3rpr_kinematics.wrap_angle is wrap_angle
