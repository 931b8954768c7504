"""The homotopy's fast form (C, firmware_proto/homotopy through stewart_6ups_modes_fast) against
its numpy reference (stewart_6ups_homotopy / stewart_6ups_modes): the system and its
derivatives at random complex points, the tracker path by path (same steps, same endpoints),
the Newton polishes, and `forward_all`'s solution set on Dietmaier's 40-real-solution case, on
random geometries built from known poses, on special geometry and at a singular pose."""

from __future__ import annotations

import numpy as np
import pytest

import hil.core.kinematics.stewart_6ups_modes as modes
import hil.core.kinematics.stewart_6ups_modes_fast as fast
from hil.core.kinematics.stewart_6ups import Stewart6UPS
from hil.core.rig import resolve_rig
from tests.kinematics.test_6ups_modes import (
    DIETMAIER_BASE,
    DIETMAIER_LENGTHS,
    DIETMAIER_PLATFORM,
    Joints,
    contains,
    loop_lengths,
)


def segment_to(geom, lengths, start):
    """The parameter segment forward_all tracks (the same unit scaling)."""
    b, p = geom.base_joints_mm, geom.platform_joints_mm
    unit = float(np.sqrt(np.mean(np.sum(b * b, 1)) + np.mean(np.sum(p * p, 1))) / np.sqrt(2))
    target = (b / unit + 0j, p / unit + 0j, (np.asarray(lengths) / unit) ** 2 + 0j)
    return modes._Segment.between(start.params, target, start.chart), target


def random_geometry(seed):
    rng = np.random.default_rng(seed)
    geom = Joints(rng.normal(size=(6, 3)) * 100, rng.normal(size=(6, 3)) * 60)
    pose = np.concatenate([rng.normal(size=3) * 50 + [0, 0, 150], rng.uniform(-0.6, 0.6, 3)])
    return geom, pose, loop_lengths(geom, pose)


def assert_same_modes(a, b, tol=1e-8):
    assert (len(a.pose), a.n_complex, a.at_infinity, a.failed_paths) == (len(b.pose), b.n_complex, b.at_infinity,
                                                                          b.failed_paths)
    # both sorted the same way; match each pose to its nearest to be safe against ties
    for p, s in zip(a.pose, a.status):
        k = np.argmin(np.max(np.abs(b.pose - p), axis=1))
        assert np.max(np.abs(b.pose[k] - p)) < tol and b.status[k] == s


def test_the_c_system_equals_the_reference_at_random_complex_points():
    rng = np.random.default_rng(2)
    start = modes.shipped_start_systems()[0]
    seg, _ = segment_to(Joints(DIETMAIER_BASE, DIETMAIER_PLATFORM), DIETMAIER_LENGTHS, start)
    for _ in range(5):
        x = rng.normal(size=8) + 1j * rng.normal(size=8)
        t = complex(rng.uniform(), rng.normal())
        F, J, Ft = modes._system(seg, x[None], np.array([t]))
        F2, J2, Ft2 = fast.system(seg.packed, x, t)
        for ref, got in ((F[0], F2), (J[0], J2), (Ft[0], Ft2)):
            np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    # and F at t = 0 vanishes on the start system's own solutions (independent of the reference)
    for x in start.solutions[:5]:
        assert np.abs(fast.system(seg.packed, x, 0.0)[0]).max() < 1e-10


@pytest.mark.parametrize("detour", [0.0, 0.5])
def test_the_c_tracker_takes_the_reference_steps_path_by_path(detour):
    geom = Joints(DIETMAIER_BASE, DIETMAIER_PLATFORM)
    start = modes.shipped_start_systems()[1]
    seg, _ = segment_to(geom, DIETMAIER_LENGTHS, start)
    ref = modes._track(seg, start.solutions, detour=detour)
    got = modes._track_fast(seg, start.solutions, detour=detour)
    assert ref.done.all() and np.array_equal(got.done, ref.done)
    np.testing.assert_array_equal(got.steps, ref.steps)
    np.testing.assert_array_equal(got.t, ref.t)
    scale = np.linalg.norm(ref.x, axis=1)[:, None]
    assert np.max(np.abs(got.x - ref.x) / scale) < 1e-9


def test_the_c_polishes_equal_the_reference():
    geom, _, lengths = random_geometry(8)
    start = modes.shipped_start_systems()[0]
    seg, target = segment_to(geom, lengths, start)
    ends = modes._track(seg, start.solutions).x
    (x, cond), (x2, cond2) = modes._polish(seg, ends), modes._polish_fast(seg, ends)
    np.testing.assert_allclose(x2, x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cond2, cond, rtol=1e-6)
    # real up to the chart's complex scale: divide by e's largest component
    xn = x / x[np.arange(len(x)), np.argmax(np.abs(x[:, :4]), axis=1)][:, None]
    real = np.max(np.abs(xn.imag), axis=1) < 1e-7 * np.max(np.abs(xn), axis=1)
    xr = xn[real].real / np.linalg.norm(xn[real].real[:, :4], axis=1)[:, None]
    base, plat, lsq = (np.real(v) for v in target)
    (y, rc), (y2, rc2) = (modes._real_newton(base, plat, lsq, xr, fast=f) for f in (False, True))
    assert real.sum() >= 2
    np.testing.assert_allclose(y2, y, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(rc2, rc, rtol=1e-6)


@pytest.mark.parametrize("start_index", [0, 1])
def test_dietmaier_40_modes_are_the_same_from_either_form(start_index):
    geom = Joints(DIETMAIER_BASE, DIETMAIER_PLATFORM)
    start = modes.shipped_start_systems()[start_index]
    ref = modes.forward_all(geom, DIETMAIER_LENGTHS, start, form="reference")
    got = modes.forward_all(geom, DIETMAIER_LENGTHS, start, form="fast")
    assert len(got.pose) == 40 and got.tracker == "fast" and ref.tracker == "reference"
    assert_same_modes(got, ref)
    np.testing.assert_array_equal(got.iterations, ref.iterations)


@pytest.mark.parametrize("seed", [3, 5, 8, 11, 13])
def test_random_geometries_built_from_known_poses_give_the_same_set(seed):
    geom, pose, lengths = random_geometry(seed)
    ref = modes.forward_all(geom, lengths, form="reference")
    got = modes.forward_all(geom, lengths, form="fast")
    assert contains(got, pose)
    assert_same_modes(got, ref)


def test_special_geometry_and_a_singular_pose_give_the_same_set():
    rig = resolve_rig("stewart_6ups_bench")
    pose = rig.mechanism.sample_workspace(np.random.default_rng(3), 1, rig.workspace)[0]
    mech = Stewart6UPS.semi_regular()
    for m, lengths in ((rig.mechanism, rig.mechanism.lengths(pose)),
                       (mech, mech.lengths(np.array([3.0, -2.0, 0.0, 0.0, 0.0, 0.2])))):
        ref, got = (modes.forward_all(m, lengths, form=f) for f in ("reference", "fast"))
        assert got.at_infinity > 0 and got.warnings == ref.warnings
        assert_same_modes(got, ref, tol=1e-6)


def test_the_fast_form_is_the_default_when_built_and_the_reference_otherwise(monkeypatch, tmp_path):
    geom, _, lengths = random_geometry(5)
    assert fast.available()
    assert modes.forward_all(geom, lengths).paths["tracker"] == "fast"
    monkeypatch.setattr(fast, "_lib", None)
    monkeypatch.setattr(fast, "LIBRARY_PATH", tmp_path / "libhomotopy.so")
    assert not fast.available()
    with pytest.raises(fast.HomotopyLibraryError, match="libhomotopy.so: homotopy path tracker not built; run `make"):
        fast.load_library()
    assert modes.forward_all(geom, lengths).paths["tracker"] == "reference"
    # a file there that is no library (a broken build) is the same: the reference runs
    (tmp_path / "libhomotopy.so").write_bytes(b"not an ELF file")
    with pytest.raises(fast.HomotopyLibraryError, match="libhomotopy.so: cannot load"):
        fast.load_library()
    assert not fast.available() and modes.forward_all(geom, lengths).tracker == "reference"
    with pytest.raises(ValueError, match="form 'c' is not 'fast' or 'reference'"):
        modes.forward_all(geom, lengths, form="c")
