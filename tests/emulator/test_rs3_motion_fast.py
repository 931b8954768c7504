"""The 3-RPS / 3-RRS plant's C fast forms (firmware_proto/rs3motion through _rs3_motion_c) equal
their references: the pose rates and accelerations on the constraint
(`coupled_pose_derivatives`), the bodies' motion (`body_motion`), the force model's affine map
(`affine_forces`) and the actuator forces (`actuator_forces_fast`), on the emulator's true
geometries (joints displaced from the nominal ones); and a force-limited plant gives the same
states either way."""

import dataclasses

import numpy as np
import pytest

from hil.core.kinematics import _rs3_motion_c
from hil.core.rig import resolve_rig
from hil.devices.emulator.plant import Plant, truth_geometry
from hil.devices.emulator.plant_dynamics import ForceLimit, affine_forces, coupled_pose_derivatives

STEP_S = 1e-3  # plant_dynamics' second-difference step



@pytest.fixture(autouse=True, scope="module")
def _fast_forms_built():
    # without the library every "fast" call below falls back to the reference and the
    # comparisons could not fail: `make build` (which `make test` runs) builds it
    assert _rs3_motion_c.available(), _rs3_motion_c._missing


def _case(name):
    rig = resolve_rig(name)
    mech = truth_geometry(rig, np.random.default_rng(7), 0.5)
    rng = np.random.default_rng(11)
    pose = mech.sample_workspace(rng, 40, rig.workspace)
    ldot = rng.normal(0.0, 20.0, (40, 3))  # mm/s: the actuators' speeds
    lddot = rng.normal(0.0, 600.0, (40, 3))  # mm/s²: their lag's accelerations
    return rig, mech, pose, ldot, lddot


@pytest.fixture(scope="module", params=["rps3_bench", "rrs3_bench"])
def case(request):
    return _case(request.param)


@pytest.fixture(scope="module")
def rrs_case():
    """The 3-RRS alone: its leg bodies are a crank and a coupler (the 3-RPS's are its legs)."""
    return _case("rrs3_bench")


def _curvature_rounding():
    """The reference's second difference divides the lengths' rounding (a few ulps of ~200 mm)
    by h²: what the two forms may differ by in the accelerations, mm/s² (rad/s² per mm)."""
    return 64 * np.finfo(float).eps * 300.0 / STEP_S ** 2


def test_pose_derivatives_equal_the_reference(case):
    _, mech, pose, ldot, lddot = case
    ref = coupled_pose_derivatives(mech, mech.lengths, pose, ldot, lddot, mech.length_jacobian, form="reference")
    fast = mech.pose_motion_of_lengths(pose, ldot, lddot, STEP_S)
    np.testing.assert_allclose(fast[0], ref[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fast[1], ref[1], rtol=1e-10, atol=_curvature_rounding())
    # and the default form is the fast one
    auto = coupled_pose_derivatives(mech, mech.lengths, pose, ldot, lddot, mech.length_jacobian)
    np.testing.assert_array_equal(auto[0], fast[0])


def test_pose_rates_give_the_length_rates_and_stay_on_the_constraint(case):
    _, mech, pose, ldot, lddot = case
    pd, _ = mech.pose_motion_of_lengths(pose, ldot, lddot, STEP_S)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", mech.length_jacobian(pose), pd), ldot, atol=1e-9)
    # the dependent rates are what the constraint makes of the independent ones
    completed, _ = mech.complete_motion(pose, pd, np.zeros(pose.shape))
    np.testing.assert_allclose(completed, pd, atol=1e-12)


def test_body_motion_equals_the_reference(case):
    _, mech, pose, ldot, lddot = case
    pd, pdd = mech.pose_motion_of_lengths(pose, ldot, lddot, STEP_S)
    # the IMU model's (K·N, 6) rows and a single pose
    for rows in ((pose, pd, pdd), (pose[3], pd[3], pdd[3])):
        ref, fast = mech.body_motion(*rows, form="reference"), mech.body_motion(*rows)
        for name in ("rotations", "angular_velocity", "angular_acceleration"):
            a, b = getattr(fast, name), getattr(ref, name)
            assert a.shape == b.shape
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12, err_msg=name)


def test_body_angles_equal_the_reference(case):
    _, mech, pose, _, _ = case
    for rows in (pose, pose[5], np.full(6, np.nan)):
        np.testing.assert_allclose(mech.body_angles(rows), mech.body_angles(rows, form="reference"), rtol=1e-13,
                                   atol=1e-15)
    assert mech.body_angles(pose).shape == mech.body_angles(pose, form="reference").shape


def test_leg_body_angles_equal_the_reference(rrs_case):
    _, mech, pose, ldot, lddot = rrs_case
    pd, pdd = mech.pose_motion_of_lengths(pose, ldot, lddot, STEP_S)
    (theta, td, tdd), (L, Ld, Ldd) = mech.leg_motion(pose, pd, pdd)
    fast = mech._leg_body_angles(theta, td, tdd, L, Ld, Ldd)
    ref = mech._leg_body_angles(theta, td, tdd, L, Ld, Ldd, form="reference")
    for a, b in zip(fast, ref):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    # a crank's and a coupler's angles differ by the triangle's two angles at the equivalent leg
    m, n = mech._mn
    alpha = np.arccos((m * m + n * n - L * L) / (2 * m * n))  # the knee, eq. (8)
    np.testing.assert_allclose(fast[0][:, :3] - fast[0][:, 3:], np.pi - alpha, atol=1e-9)


def test_nr_from_lengths_is_nr_from_the_actuator_values(case):
    _, mech, pose, _, _ = case
    L = mech.lengths(pose)
    guess = pose + np.array([0.3, -0.2, 1.0, 0.01, -0.01, 0.002])
    direct = mech.forward_nr_lengths(L, guess, 20)
    via = mech.forward_nr(mech.actuators_from_lengths(L), guess, 20)
    assert np.all(direct.ok) and np.all(via.ok)
    np.testing.assert_allclose(direct.pose, pose, atol=1e-7)
    np.testing.assert_allclose(direct.pose, via.pose, atol=1e-9)


def test_affine_force_model_equals_the_reference(case):
    rig, mech, pose, ldot, lddot = case
    limit = ForceLimit.of_rig(rig)
    pd, _ = mech.pose_motion_of_lengths(pose, ldot, lddot, STEP_S)
    for k in range(0, 40, 7):
        A_ref, b_ref = affine_forces(mech, limit, mech.lengths, pose[k], pd[k], mech.length_jacobian, form="reference")
        A, b = mech.affine_length_forces(limit.masses_kg, limit.gravity_mps2, pose[k], pd[k], STEP_S)
        scale = np.max(np.abs(A_ref))
        np.testing.assert_allclose(A, A_ref, rtol=0, atol=1e-12 * scale)
        # b holds A times the lengths' curvature: the second difference's rounding, through A
        np.testing.assert_allclose(b, b_ref, rtol=1e-12, atol=scale * _curvature_rounding())


def test_actuator_forces_equal_the_kinds_fast_form(case):
    rig, mech, pose, _, _ = case
    limit = ForceLimit.of_rig(rig)
    rng = np.random.default_rng(5)
    s = pose[0, list(mech.independent)]
    n = 12
    sd = rng.normal(0, [20.0, 0.3, 0.3], (n, 3))
    sdd = rng.normal(0, [500.0, 3.0, 3.0], (n, 3))
    want = mech.actuator_forces_fast(limit.masses_kg, np.broadcast_to(s, (n, 3)), sd, sdd, limit.gravity_mps2)
    geom = mech._motion_geometry()
    L_m = _rs3_motion_c.independent_lengths(geom, s)
    per_m = mech._actuator_per_length(L_m * 1000) * np.array(
        [1.0 if a.kind == "prismatic" else 1000.0 for a in mech.actuators])
    chain = _rs3_motion_c.pack_chain(mech._leg_chain(L_m, limit.masses_kg))
    got = _rs3_motion_c.actuator_forces(geom, chain, limit.masses_kg[0], per_m, limit.gravity_mps2, np.broadcast_to(
        s, (n, 3)), sd, sdd)
    np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-12 * np.max(np.abs(want)))


def test_a_pose_that_does_not_assemble_gives_none(case):
    rig, mech, _, _, _ = case
    limit = ForceLimit.of_rig(rig)
    assert mech.affine_length_forces(limit.masses_kg, limit.gravity_mps2, np.full(6, np.nan), np.zeros(6),
                                     STEP_S) is None


def _plant_blocks(rig, blocks=30, targets_offset_mm=6.0):
    """States of a plant driven block by block towards targets that make the actuators run
    at full speed (saturating a weak limit), as the emulator drives it."""
    truth = truth_geometry(rig, np.random.default_rng(3), 0.5)
    plant = Plant(rig, truth, np.random.default_rng(4))
    start = np.array(plant.state.lengths_mm)
    states = []
    for k in range(blocks):
        plant.set_targets(start + targets_offset_mm * np.sin(0.4 * k + np.arange(3)))
        states.append(plant.step_many([0.005, 0.0051, 0.0049, 0.005]))
    return plant, states


@pytest.mark.parametrize("limit_scale", [1.0, 0.05])
def test_a_force_limited_plant_gives_the_same_states_with_either_form(case, monkeypatch, limit_scale):
    rig = case[0]
    mech = rig.mechanism
    if limit_scale != 1.0:
        rig = dataclasses.replace(rig, mechanism=dataclasses.replace(mech, actuator_limit=mech.actuator_limit * limit_scale))
    fast_plant, fast = _plant_blocks(rig)
    monkeypatch.setattr(_rs3_motion_c, "available", lambda: False)
    ref_plant, ref = _plant_blocks(rig)
    assert (fast_plant.dynamics.saturated_substeps > 0) == (limit_scale < 1.0)
    assert fast_plant.dynamics.saturated_substeps == ref_plant.dynamics.saturated_substeps
    for a, b in zip(fast, ref):
        np.testing.assert_allclose(a.lengths_mm, b.lengths_mm, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(a.pose, b.pose, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(a.pose_dot, b.pose_dot, rtol=1e-9, atol=1e-7)
        np.testing.assert_allclose(a.pose_ddot, b.pose_ddot, rtol=1e-7, atol=1e-4)
        np.testing.assert_allclose(a.force_needed, b.force_needed, rtol=1e-7, atol=1e-7)
        np.testing.assert_allclose(a.force_got, b.force_got, rtol=1e-7, atol=1e-7)


def test_the_references_run_when_the_library_is_not_built(case, monkeypatch, tmp_path):
    rig, mech, pose, ldot, lddot = case
    fast = mech.pose_motion_of_lengths(pose, ldot, lddot, STEP_S)
    monkeypatch.setattr(_rs3_motion_c, "_lib", None)
    monkeypatch.setattr(_rs3_motion_c, "_missing", None)
    monkeypatch.setattr(_rs3_motion_c, "LIBRARY_PATH", tmp_path / "librs3motion.so")
    assert mech.pose_motion_of_lengths(pose, ldot, lddot, STEP_S) is None
    limit = ForceLimit.of_rig(rig)
    assert mech.affine_length_forces(limit.masses_kg, limit.gravity_mps2, pose[0], fast[0][0], STEP_S) is None
    ref = coupled_pose_derivatives(mech, mech.lengths, pose, ldot, lddot, mech.length_jacobian)
    np.testing.assert_allclose(ref[1], fast[1], rtol=1e-10, atol=_curvature_rounding())
    with pytest.raises(_rs3_motion_c.RS3MotionLibraryError, match="librs3motion.so: .* not built; run `make build`"):
        _rs3_motion_c.load_library()
    monkeypatch.setattr(_rs3_motion_c, "_missing", None)


def test_form_names_are_checked(case):
    _, mech, pose, ldot, lddot = case
    with pytest.raises(ValueError, match="form must be auto or reference"):
        coupled_pose_derivatives(mech, mech.lengths, pose, ldot, lddot, mech.length_jacobian, form="c")
