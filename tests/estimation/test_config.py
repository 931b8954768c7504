"""EstimatorConfig: paper defaults, TOML round trip, errors naming file and key."""

import pytest

from hil.core.estimation.config import EstimatorConfig, EstimatorConfigError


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
