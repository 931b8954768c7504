"""The 3-RPS / 3-RRS all-solutions direct kinematics' C fast form (firmware_proto/rs3dk through
_rs3_forward_c) gives the reference's solution set: the same count and the same poses, on
random workspace poses whose solution set must hold the pose itself and its mirror image in
the base plane (independently known solutions); and an empty set where the legs cannot close.
The dispatch: C when built, the reference otherwise."""

from __future__ import annotations

import numpy as np
import pytest

from hil.core.kinematics import _rs3_forward_c
from hil.core.rig import resolve_rig

RIGS = ("rps3_bench", "rrs3_bench")
# Dedup keeps one candidate per solution within 1e-7 rad of the leg angles, and the two forms
# may keep different ones near a double root: poses agree to this (mm, rad).
SAME = 1e-6


def _mirror(pose):
    """The platform reflected in the base plane (the base joints lie in it, so every leg keeps
    its length): z, roll and pitch change sign; x, y and yaw stay."""
    return pose * np.array([1, 1, -1, -1, -1, 1])


def _contains(poses, pose):
    d = np.abs(poses - pose)
    d[:, 3:] = np.abs((d[:, 3:] + np.pi) % (2 * np.pi) - np.pi)
    return len(poses) and np.min(np.max(d, axis=1)) < SAME


def _assert_same_set(got, ref):
    assert len(got.pose) == len(ref.pose)
    for p in ref.pose:
        assert _contains(got.pose, p)
    for p in got.pose:
        assert _contains(ref.pose, p)
    assert np.all(got.residual < 1e-6) and np.all(got.status == 0)


@pytest.fixture(scope="module", params=RIGS)
def rig(request):
    return resolve_rig(request.param)


def test_the_library_is_built():
    assert _rs3_forward_c.available(), _rs3_forward_c._missing


def test_fast_form_gives_the_reference_solution_set_with_the_known_and_mirrored_poses(rig):
    mech = rig.mechanism
    poses = mech.sample_workspace(np.random.default_rng(7), 25, rig.workspace)
    values = mech.inverse(poses).actuators
    counts = set()
    for pose, v in zip(poses, values):
        got, ref = mech.forward_all(v, form="c"), mech.forward_all(v, form="reference")
        _assert_same_set(got, ref)
        mirrored = _mirror(pose)
        np.testing.assert_allclose(mech.inverse(mirrored[None]).actuators[0], v, atol=1e-9)
        assert _contains(got.pose, pose) and _contains(got.pose, mirrored)
        # every solution closes: its actuator values are the input's
        np.testing.assert_allclose(mech.inverse(got.pose).actuators, np.broadcast_to(v, (len(got.pose), 3)),
                                   atol=1e-6)
        counts.add(len(got.pose))
    # mirrored pairs: always an even count
    assert all(c % 2 == 0 for c in counts)


def test_fast_form_and_reference_agree_off_the_workspace_and_on_impossible_values(rig):
    mech = rig.mechanism
    rng = np.random.default_rng(11)
    lo, hi = mech.actuator_limits(rig).T
    for v in lo + (hi - lo) * rng.uniform(-0.2, 1.2, size=(15, 3)):
        _assert_same_set(mech.forward_all(v, form="c"), mech.forward_all(v, form="reference"))
    for bad in (np.array([np.nan, 1.0, 1.0]), np.array([-1.0, 1.0, 1.0]), np.full(3, 1e5)):
        assert len(mech.forward_all(bad, form="c").pose) == 0
        assert len(mech.forward_all(bad, form="reference").pose) == 0


def test_the_c_form_is_the_default_when_built_and_the_reference_otherwise(rig, monkeypatch, tmp_path):
    mech = rig.mechanism
    v = mech.inverse(mech.sample_workspace(np.random.default_rng(3), 1, rig.workspace)).actuators[0]
    calls = []
    real = _rs3_forward_c.solve
    monkeypatch.setattr(_rs3_forward_c, "solve", lambda *a: calls.append(1) or real(*a))
    mech.forward_all(v)
    assert calls == [1] and mech.forward_all_form() == "c"
    monkeypatch.setattr(_rs3_forward_c, "_lib", None)
    monkeypatch.setattr(_rs3_forward_c, "_missing", None)
    monkeypatch.setattr(_rs3_forward_c, "LIBRARY_PATH", tmp_path / "librs3dk.so")
    with pytest.raises(_rs3_forward_c.RS3LibraryError, match="librs3dk.so: .* not built; run `make build`"):
        _rs3_forward_c.load_library(_rs3_forward_c.LIBRARY_PATH)
    assert not _rs3_forward_c.available() and mech.forward_all_form() == "reference"
    _assert_same_set(mech.forward_all(v), mech.forward_all(v, form="reference"))
    assert calls == [1]
    # a file there that is no library (a broken build): the reference runs as well
    (tmp_path / "librs3dk.so").write_bytes(b"not an ELF file")
    monkeypatch.setattr(_rs3_forward_c, "_missing", None)
    with pytest.raises(_rs3_forward_c.RS3LibraryError, match="librs3dk.so: cannot load"):
        _rs3_forward_c.load_library()
    assert not _rs3_forward_c.available()
    _assert_same_set(mech.forward_all(v), mech.forward_all(v, form="reference"))
    assert calls == [1]
    with pytest.raises(ValueError, match="form must be auto, c or reference"):
        mech.forward_all(v, form="fast")
