"""The 3-RPS / 3-RRS Newton-Raphson's C fast form (firmware_proto/rs3dk's rs3_forward_nr through
_rs3_forward_c) equals the numpy reference sample for sample: the same status, the same number
of steps, NaN in the same places, the poses and residuals to rounding; on warm starts near and
far from the truth (some not converged after the iterations allowed), NaN starts and lengths no
leg can have; every converged pose closes (its actuator values are the input's)."""

from __future__ import annotations

import numpy as np
import pytest

from hil.core.kinematics import _rs3_forward_c
from hil.core.kinematics.interface import DK_INVALID_INPUT, DK_NOT_CONVERGED
from hil.core.rig import resolve_rig

RIGS = ("rps3_bench", "rrs3_bench")


@pytest.fixture(scope="module", params=RIGS)
def case(request):
    rig = resolve_rig(request.param)
    mech = rig.mechanism
    rng = np.random.default_rng(4)
    poses = mech.sample_workspace(rng, 3000, rig.workspace)
    values = mech.inverse(poses).actuators
    # near (a replay's previous sample) and far (several mm and degrees off) warm starts
    scale = np.where(np.arange(len(poses)) % 2 == 0, 0.1, 8.0)[:, None]
    guess = poses + scale * rng.normal(0, 1, poses.shape) * [1, 1, 1, 0.02, 0.02, 0.02]
    guess[::50, 3] = np.nan
    values[7::61, 2] = -1.0 if mech.actuators[0].kind == "prismatic" else np.nan
    return mech, poses, values, guess


def _assert_equal(got, ref):
    np.testing.assert_array_equal(got.status, ref.status)
    np.testing.assert_array_equal(got.iterations, ref.iterations)
    np.testing.assert_array_equal(np.isnan(got.pose), np.isnan(ref.pose))
    np.testing.assert_array_equal(np.isnan(got.residual), np.isnan(ref.residual))
    np.testing.assert_allclose(got.pose, ref.pose, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.residual, ref.residual, rtol=0, atol=1e-9)


@pytest.mark.parametrize("iterations", [0, 1, 3, 12])
def test_c_form_equals_the_reference_sample_for_sample(case, iterations):
    mech, _, values, guess = case
    got = mech.forward_nr(values, guess, iterations, form="c")
    ref = mech.forward_nr(values, guess, iterations, form="reference")
    _assert_equal(got, ref)
    invalid = ~np.all(np.isfinite(guess), axis=1) | ~np.all(np.isfinite(values) & (values > 0), axis=1)
    assert np.all(got.status[invalid] == DK_INVALID_INPUT) and np.all((got.status[~invalid] & ~DK_NOT_CONVERGED) == 0)
    if iterations == 3:
        # far starts need more than one step; the near ones converge
        assert 0 < np.count_nonzero(got.status[~invalid] == DK_NOT_CONVERGED) < np.count_nonzero(~invalid)


def test_converged_poses_close_and_batch_shapes_are_kept(case):
    mech, poses, values, guess = case
    got = mech.forward_nr(values, guess, 12)
    ok = got.status == 0
    assert np.count_nonzero(ok) > 0.9 * len(poses)
    np.testing.assert_allclose(mech.inverse(got.pose[ok]).actuators, values[ok], atol=1e-6)
    shaped = mech.forward_nr(values[:12].reshape(3, 4, 3), guess[:12].reshape(3, 4, 6), 3)
    flat = mech.forward_nr(values[:12], guess[:12], 3)
    np.testing.assert_array_equal(shaped.pose.reshape(12, 6), flat.pose)
    np.testing.assert_array_equal(shaped.status.reshape(12), flat.status)
    # one warm start for every sample (broadcast), and the one-sample form
    one = mech.forward_nr(values[:5], guess[0], 3)
    _assert_equal(one, mech.forward_nr(values[:5], guess[0], 3, form="reference"))
    s = mech.forward_nr_float(values[1], guess[1], 3)
    np.testing.assert_allclose(s.pose, flat.pose[1], atol=0)
    with pytest.raises(ValueError, match="form must be auto, c or reference"):
        mech.forward_nr(values, guess, 3, form="fast")


def test_the_reference_runs_when_the_library_is_not_built(case, monkeypatch, tmp_path):
    mech, _, values, guess = case
    calls = []
    real = _rs3_forward_c.solve_nr
    monkeypatch.setattr(_rs3_forward_c, "solve_nr", lambda *a: calls.append(1) or real(*a))
    c_form = mech.forward_nr(values[:50], guess[:50], 3)
    assert calls == [1]
    monkeypatch.setattr(_rs3_forward_c, "_lib", None)
    monkeypatch.setattr(_rs3_forward_c, "_missing", None)
    monkeypatch.setattr(_rs3_forward_c, "LIBRARY_PATH", tmp_path / "librs3dk.so")
    _assert_equal(mech.forward_nr(values[:50], guess[:50], 3), c_form)
    assert calls == [1]
