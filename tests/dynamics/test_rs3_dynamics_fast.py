"""The 3-RPS / 3-RRS inverse dynamics' component-arithmetic fast form (`actuator_forces_fast`,
_rs3_dynamics) against the Lagrangian reference (`actuator_forces_lagrange`, on the paper's
energies alone) within 1e-9 relative on random trajectories, and against the virtual-work form
over the kinds' rigid bodies to rounding (with gravity off the base normal); NaN where the pose
does not assemble; `actuator_forces` reaches it by default."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil.core.dynamics import inverse
from hil.core.dynamics.inverse import actuator_forces, actuator_forces_lagrange
from hil.core.rig import load_rig

ROOT = Path(__file__).resolve().parents[2]
RIGS = {name: load_rig(ROOT / "rigs" / f"{name}.toml") for name in ("rps3_bench", "rrs3_bench")}
CASES = ((0.8, 0.3, 0.1), (0.1, 0.3, 0.5), (2.0, 0.05, 1.5))


def _samples(rig, n, seed, rate_scale=1.0):
    rng = np.random.default_rng(seed)
    poses = rig.mechanism.sample_workspace(rng, n, rig.workspace)
    s = poses[:, list(rig.mechanism.independent)]
    sd = rng.normal(0, 1, (n, 3)) * [40.0, 0.8, 0.8] * rate_scale
    sdd = rng.normal(0, 1, (n, 3)) * [400.0, 8.0, 8.0] * rate_scale
    return s, sd, sdd


def _relative(a, b):
    """Largest difference per sample over that sample's largest force."""
    return np.max(np.max(np.abs(a - b), axis=-1) / np.max(np.abs(b), axis=-1))


@pytest.mark.parametrize("name", sorted(RIGS))
@pytest.mark.parametrize("masses", CASES)
def test_fast_form_equals_the_lagrangian_reference_within_1e_9(name, masses):
    rig = RIGS[name]
    mech = rig.mechanism
    s, sd, sdd = _samples(rig, 40, seed=len(name) + int(10 * masses[0]))
    fast = mech.actuator_forces_fast(masses, s, sd, sdd, rig.gravity_base)
    lag = actuator_forces_lagrange(mech, masses, s, sd, sdd, rig.gravity_base)
    assert np.all(np.isfinite(fast))
    assert _relative(fast, lag) < 1e-9


@pytest.mark.parametrize("name", sorted(RIGS))
def test_fast_form_equals_virtual_work_over_the_rigid_bodies_to_rounding(name):
    rig = RIGS[name]
    s, sd, sdd = _samples(rig, 500, seed=3, rate_scale=3.0)
    g = np.array([0.3, -0.2, -9.7])  # a tilted rig: gravity off the base normal
    fast = actuator_forces(rig.mechanism, CASES[1], s, sd, sdd, g)
    vw = actuator_forces(rig.mechanism, CASES[1], s, sd, sdd, g, form="virtual_work")
    assert _relative(fast, vw) < 1e-12
    # at rest the forces hold the weight only: the static case of both
    rest = np.zeros_like(sd)
    assert _relative(actuator_forces(rig.mechanism, CASES[1], s, rest, rest, g),
                     actuator_forces(rig.mechanism, CASES[1], s, rest, rest, g, form="virtual_work")) < 1e-12


@pytest.mark.parametrize("name", sorted(RIGS))
def test_fast_form_keeps_the_batch_shape_and_gives_nan_off_the_assembly(name):
    rig = RIGS[name]
    mech = rig.mechanism
    s, sd, sdd = _samples(rig, 6, seed=5)
    flat = mech.actuator_forces_fast(CASES[0], s, sd, sdd, rig.gravity_base)
    shaped = mech.actuator_forces_fast(CASES[0], s.reshape(2, 3, 3), sd.reshape(2, 3, 3), sdd.reshape(2, 3, 3),
                                       rig.gravity_base)
    np.testing.assert_array_equal(shaped.reshape(6, 3), flat)
    bad = s.copy()
    bad[1, 1] = np.nan
    out = mech.actuator_forces_fast(CASES[0], bad, sd, sdd, rig.gravity_base)
    assert np.all(np.isnan(out[1])) and np.all(np.isfinite(np.delete(out, 1, axis=0)))


def test_actuator_forces_takes_the_fast_form_and_checks_masses_and_form(monkeypatch):
    rig = RIGS["rps3_bench"]
    mech = rig.mechanism
    s, sd, sdd = _samples(rig, 4, seed=9)
    calls = []
    real = type(mech).actuator_forces_fast
    monkeypatch.setattr(type(mech), "actuator_forces_fast", lambda self, *a: calls.append(1) or real(self, *a))
    actuator_forces(mech, CASES[0], s, sd, sdd, rig.gravity_base)
    assert calls == [1]
    actuator_forces(mech, CASES[0], s, sd, sdd, rig.gravity_base, form="virtual_work")
    assert calls == [1]
    with pytest.raises(inverse.DynamicsError, match="m1 = -1 kg must be a positive finite mass"):
        actuator_forces(mech, (0.8, -1.0, 0.1), s, sd, sdd, rig.gravity_base)
    with pytest.raises(ValueError, match="form must be auto, fast or virtual_work"):
        actuator_forces(mech, CASES[0], s, sd, sdd, rig.gravity_base, form="quick")
