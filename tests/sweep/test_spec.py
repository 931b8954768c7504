"""The sweep spec: the issue's minimal form as written, grids, ranges and Latin hypercubes
against independent constructions, and the run hash that resuming relies on."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hil.core.estimation.config import EstimatorConfig
from hil.core.rig import resolve_rig
from hil.sweep import parameters as P
from hil.sweep.spec import load_spec

MINIMAL = '''rig = "planar_3rpr_paper"
duration_s = 14
repeats = 2
[vary]
rate_hz = [50, 100]
"complementary.tau" = [0.9, 0.93]   # an estimator-configuration key; a scalar sets every body
'''


def write(tmp_path, text, name="spec.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_the_minimal_form_of_the_issue_expands_to_every_combination_and_repeat(tmp_path):
    spec = load_spec(write(tmp_path, MINIMAL))
    runs = spec.runs()
    assert spec.varied == ("rate_hz", "complementary.tau")
    combos = {(r.point["rate_hz"], r.point["complementary.tau"], r.repeat) for r in runs}
    assert combos == set(itertools.product([50.0, 100.0], [0.9, 0.93], [0, 1]))
    for r in runs:
        assert r.settings["duration_s"] == 14.0
        assert r.settings["seed"] == P.SESSION["seed"].default + r.repeat  # a repeat is another noise draw
    assert len({r.hash for r in runs}) == len(runs) == 8


def test_a_scalar_tau_sets_every_body_of_the_rigs_kind(tmp_path):
    rig = resolve_rig("planar_3rpr_paper")
    config = P.estimator_config(EstimatorConfig.for_rig(rig), {"complementary.tau": 0.9})
    assert config.tau == (0.9,) * len(rig.mechanism.bodies)
    assert config.to_toml() == EstimatorConfig.for_rig(rig, tau=0.9).to_toml()


def test_the_q_scale_multiplies_the_kinds_default_q_and_nothing_else(tmp_path):
    rig = resolve_rig("planar_3rpr_paper")
    base = EstimatorConfig.for_rig(rig)
    scaled = P.estimator_config(base, {"kalman.q_scale": 10.0})
    np.testing.assert_allclose(np.array(scaled.kalman_q), 10.0 * np.array(base.kalman_q))
    assert scaled.with_(kalman_q=base.kalman_q) == base


def test_a_log_grid_is_numpys_geomspace_and_a_linear_one_its_linspace(tmp_path):
    spec = load_spec(write(tmp_path, 'rig = "planar_3rpr_paper"\n[vary]\n'
                                     'rate_hz = {min = 25, max = 400, steps = 5, log = true}\n'
                                     'noise_scale = {min = 0, max = 2, steps = 3}\n'))
    rates = sorted({p["rate_hz"] for p in spec.point_list()})
    noise = sorted({p["noise_scale"] for p in spec.point_list()})
    np.testing.assert_allclose(rates, np.geomspace(25, 400, 5))
    np.testing.assert_allclose(noise, [0.0, 1.0, 2.0])
    assert len(spec.point_list()) == 15


def test_a_latin_hypercube_puts_one_point_in_each_stratum_of_every_parameter(tmp_path):
    n = 16
    spec = load_spec(write(tmp_path, f'rig = "planar_3rpr_paper"\nsampling = "lhs"\npoints = {n}\n[vary]\n'
                                     'rate_hz = {min = 25, max = 400, log = true}\n'
                                     '"complementary.tau" = {min = 0.8, max = 0.99}\n'))
    points = spec.point_list()
    assert len(points) == n
    u_rate = (np.log([p["rate_hz"] for p in points]) - np.log(25)) / (np.log(400) - np.log(25))
    u_tau = (np.array([p["complementary.tau"] for p in points]) - 0.8) / (0.99 - 0.8)
    for u in (u_rate, u_tau):
        assert sorted(np.floor(u * n).astype(int)) == list(range(n))


def test_random_sampling_stays_inside_its_bounds_and_follows_its_seed(tmp_path):
    text = 'rig = "planar_3rpr_paper"\nsampling = "random"\npoints = 50\nsampling_seed = {}\n[vary]\n' \
           'joint_error_mm = {{min = 0.1, max = 2.0}}\nwork_mode = [4, 0x5C]\n'
    a = load_spec(write(tmp_path, text.format(3))).point_list()
    b = load_spec(write(tmp_path, text.format(3))).point_list()
    c = load_spec(write(tmp_path, text.format(4))).point_list()
    assert a == b and a != c
    assert all(0.1 <= p["joint_error_mm"] <= 2.0 for p in a)
    assert {p["work_mode"] for p in a} == {4, 0x5C}


@pytest.mark.parametrize("change", ["duration_s = 3\n", "noise_scale = 2\n", "trajectory_seed = 5\n"])
def test_the_run_hash_changes_with_any_fixed_setting_and_not_with_comments(tmp_path, change):
    base = load_spec(write(tmp_path, MINIMAL.replace("duration_s = 14\n", ""))).runs()
    commented = load_spec(write(tmp_path, "# a note\n" + MINIMAL.replace("duration_s = 14\n", ""))).runs()
    changed = load_spec(write(tmp_path, MINIMAL.replace("duration_s = 14\n", change))).runs()
    assert [r.hash for r in base] == [r.hash for r in commented]
    assert not {r.hash for r in base} & {r.hash for r in changed}


def test_legs_fused_takes_one_leg_set_or_several(tmp_path):
    spec = load_spec(write(tmp_path, 'rig = "planar_3rpr_paper"\n[vary]\n"lls.leg_sets" = [[1, 3], [[1, 3], [1, 2, 3]]]\n'))
    rig = resolve_rig("planar_3rpr_paper")
    sets = [P.estimator_config(EstimatorConfig.for_rig(rig), p).lls_leg_sets for p in spec.point_list()]
    assert sets == [((1, 3),), ((1, 3), (1, 2, 3))]
