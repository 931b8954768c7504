"""EstimatorConfig: paper defaults, TOML round trip, errors naming file and key."""

from pathlib import Path

import pytest

from hil.core.estimation.config import EstimatorConfig, EstimatorConfigError
from hil.core.rig import load_rig


def test_defaults_are_the_papers_eq23_and_section_3():
    c = EstimatorConfig()
    assert c.tau == (0.93,) * 4
    assert c.kalman_q == ((0.001, 0.005),) * 4
    assert c.kalman_r == (3.75, 0.5, 3.75, 1.5)
    assert c.nr_iterations == 3 and c.nr_initial_guess == (230.0, 150.0, 45.0)
    assert (1, 3) in c.lls_leg_sets and (1, 2, 3) in c.lls_leg_sets


def test_toml_round_trip(tmp_path):
    c = EstimatorConfig(filter="complementary", tau=(0.9, 0.91, 0.92, 0.95), kalman_r=(1.0, 2.0, 3.0, 4.0), lls_leg_sets=((2, 3),), nr_iterations=5)
    path = tmp_path / "est.toml"
    c.save(path)
    assert EstimatorConfig.load(path) == c
    assert EstimatorConfig.from_toml("") == EstimatorConfig()


@pytest.mark.parametrize(
    "text,key",
    [
        ('[orientation]\nfilter = "median"', "orientation.filter"),
        ("[complementary]\ntau = [0.9, 0.9, 0.9, 1.5]", "complementary.tau"),
        ("[kalman]\nr = [1, 2, 3]", "kalman.r"),
        ("[kalman]\nq = [[0.001, 0.005]]", "kalman.q"),
        ("[lls]\nleg_sets = [[1, 1]]", "lls.leg_sets"),
        ("[nr]\niteration = 3", "nr.iteration"),
        ("[nr]\niterations = -1", "nr.iterations"),
        ("[bogus]\nx = 1", "bogus"),
    ],
)
def test_bad_config_names_file_and_key(text, key):
    with pytest.raises(EstimatorConfigError) as info:
        EstimatorConfig.from_toml(text, "est.toml")
    assert info.value.file == "est.toml" and info.value.key == key


def test_a_rigs_configuration_takes_its_kinds_declared_defaults():
    rigs = Path(__file__).resolve().parents[2] / "rigs"
    for name in ("planar_3rpr_paper", "stewart_6ups_bench"):
        rig = load_rig(rigs / f"{name}.toml")
        mech = rig.mechanism
        declared = type(mech).estimator_defaults(rig.workspace)
        c = EstimatorConfig.for_rig(rig)
        assert c.kind == mech.kind and c.bound(rig) is c
        assert {k: getattr(c, k) for k in declared} == declared
        assert len(c.tau) == len(c.kalman_r) == len(c.kalman_q) == len(mech.bodies)
        assert len(c.nr_initial_guess) == len(mech.pose_coordinates)
        # the TOML a rig's configuration saves reads back as the same configuration
        assert EstimatorConfig.from_toml(c.to_toml(), "<saved>", rig) == c
    # without a rig: the registry's default kind, the paper's bench (first test's numbers)
    assert EstimatorConfig() == EstimatorConfig.for_rig(load_rig(rigs / "planar_3rpr_paper.toml"))


def test_a_spatial_kind_starts_nr_at_its_workspaces_centre():
    rig = load_rig(Path(__file__).resolve().parents[2] / "rigs" / "stewart_6ups_bench.toml")
    centre = tuple((lo + hi) / 2 for lo, hi in (rig.workspace[k] for k in
                                                  ("x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg")))
    assert EstimatorConfig.for_rig(rig).nr_initial_guess == centre
    assert type(rig.mechanism).estimator_defaults(None)["nr_initial_guess"] == (0.0, 0.0, 200.0, 0.0, 0.0, 0.0)
