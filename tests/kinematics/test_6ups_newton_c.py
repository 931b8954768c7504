"""The 6-UPS Newton-Raphson's C fast form (firmware_proto/newton6) gives the Python float form's
doubles, status and steps, bit for bit: converged, stopped by the iteration count, singular."""

import math

import numpy as np
import pytest

from hil.core.kinematics import _stewart_6ups_newton_c as newton_c
from hil.core.rig import resolve_rig


@pytest.fixture(scope="module")
def geom():
    assert newton_c.available(), newton_c._missing
    return resolve_rig("stewart_6ups_bench").mechanism


def _python_form(geom, monkeypatch, *args):
    with monkeypatch.context() as m:
        m.setattr(newton_c, "available", lambda: False)
        return geom.forward_nr_float(*args)


def _same(a, b):
    assert a.status == b.status and a.iterations == b.iterations
    assert all((x == y) or (math.isnan(x) and math.isnan(y)) for x, y in zip(a.pose, b.pose)), (a.pose, b.pose)
    assert a.residual == b.residual or (math.isnan(a.residual) and math.isnan(b.residual))


def test_the_c_form_equals_the_python_float_form_bit_for_bit(geom, monkeypatch):
    rng = np.random.default_rng(6)
    centre = np.array([0.0, 0.0, 202.5, 0.0, 0.0, 0.0])
    span = np.array([15.0, 15.0, 12.0, np.radians(6), np.radians(6), np.radians(8)])
    statuses = set()
    for i in range(300):
        pose = centre + span * rng.uniform(-1, 1, 6)
        lengths = geom.lengths(pose)
        # warm starts near the pose, far from it, and far with too few iterations
        guess = pose + span * rng.normal(0, (0.05, 0.5, 2.0)[i % 3], 6)
        for iterations in (1, 3, 20):
            fast = geom.forward_nr_float(lengths, guess, iterations)
            ref = _python_form(geom, monkeypatch, lengths, guess, iterations)
            _same(fast, ref)
            statuses.add(fast.status)
    assert {0} < statuses  # converged, and stopped by the iteration count too


def test_a_singular_configuration_is_flagged_alike(geom, monkeypatch):
    # every leg at the same length with the platform folded onto the base: a degenerate system
    lengths = np.full(6, 1e-3)
    guess = np.zeros(6)
    fast = geom.forward_nr_float(lengths, guess, 3)
    ref = _python_form(geom, monkeypatch, lengths, guess, 3)
    _same(fast, ref)
    assert fast.status != 0


def test_a_missing_library_falls_back_to_the_python_form(geom, monkeypatch, tmp_path):
    monkeypatch.setattr(newton_c, "_lib", None)
    monkeypatch.setattr(newton_c, "_missing", None)
    monkeypatch.setattr(newton_c, "LIBRARY_PATH", tmp_path / "libnewton6.so")
    assert not newton_c.available()
    pose = np.array([1.0, -2.0, 205.0, 0.02, -0.01, 0.03])
    assert geom.forward_nr_float(geom.lengths(pose), pose + [0.5, 0.5, 0.5, 0.01, 0.01, 0.01], 3).status == 0
