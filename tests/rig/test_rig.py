"""Rig loading, validation and the raw ↔ SI / angle conversions."""

import math
from pathlib import Path

import numpy as np
import pytest

from hil.core.rig import (
    RigFileError,
    accel_angle,
    axes_to_matrix,
    body_rate,
    gyro_sensor,
    length_to_pot,
    load_rig,
    loads_rig,
    pot_to_length_mm,
    specific_force_sensor,
)

PAPER = Path(__file__).resolve().parents[2] / "rigs" / "planar_3rpr_paper.toml"


@pytest.fixture(scope="module")
def rig():
    return load_rig(PAPER)


def test_paper_rig_matches_table_1_and_section_3(rig):
    np.testing.assert_array_equal(rig.mechanism.base_joints_mm, [[40, 20], [340, 0], [0, 300]])
    np.testing.assert_array_equal(rig.mechanism.platform_joints_mm, [[0, 0], [60, 0], [0, 60]])
    for act in rig.actuators:
        assert (act.min_length_mm, act.stroke_mm, act.max_speed_mm_s, act.adc_bits) == (168, 100, 40, 10)
        assert act.resolution_mm == pytest.approx(0.0977, abs=1e-4)
    assert [i.name for i in rig.imus] == ["leg1", "leg2", "leg3", "platform"]
    assert rig.imus[0].accel_lsb_mps2 == pytest.approx(9.80665 / 16384)
    assert rig.imus[0].gyro_lsb_dps == pytest.approx(1 / 131)
    assert rig.camera.fps == 60 and rig.camera.mm_per_px == pytest.approx(0.36)
    assert rig.workspace == {"x_mm": (185, 240), "y_mm": (145, 160), "gamma_deg": (10, 46)}
    assert rig.rig_id == "3rpr-paper" and rig.source_text == PAPER.read_text()


def test_paper_mounting_makes_eq3_and_eq4_read_as_printed(rig):
    # Sensor x is the plane normal: the gyro's x axis carries the in-plane rate (eq. 4),
    # and the static reading gives phi = atan2(a_y, a_z) (eq. 3 with the in-plane pair).
    phi = np.radians(np.linspace(-170, 170, 35))
    for k in range(4):
        f = specific_force_sensor(rig, k, np.zeros(3), phi)
        np.testing.assert_allclose(f[:, 0], 0, atol=1e-12)
        np.testing.assert_allclose(np.arctan2(f[:, 1], f[:, 2]), phi, atol=1e-12)
        np.testing.assert_allclose(gyro_sensor(rig, k, 3.0), [3.0, 0, 0])


def _random_rotation_axes(rng):
    while True:
        perm = rng.permutation(3)
        signs = rng.choice([-1, 1], 3)
        axes = [("-" if s < 0 else "") + "xyz"[p] for p, s in zip(perm, signs)]
        try:
            axes_to_matrix(axes)
            return axes
        except ValueError:
            continue


def test_accel_angle_inverts_specific_force_for_any_mounting_and_tilt(rig):
    rng = np.random.default_rng(1)
    for _ in range(20):
        axes = _random_rotation_axes(rng)
        tilt = rng.uniform(-1.2, 1.2)
        heading = rng.uniform(-np.pi, np.pi)
        g = 9.80665 * np.array([math.cos(tilt) * math.cos(heading), math.cos(tilt) * math.sin(heading), math.sin(tilt)])
        text = PAPER.read_text().replace('axes = ["z", "x", "y"]', f"axes = {axes!r}".replace("'", '"'))
        text = text.replace("gravity_base = [0.0, -9.80665, 0.0]", f"gravity_base = {g.tolist()}")
        r = loads_rig(text)
        theta = rng.uniform(-np.pi, np.pi, 50)
        f = specific_force_sensor(r, 1, np.zeros(3), theta)
        err = (accel_angle(r, 1, f) - theta + np.pi) % (2 * np.pi) - np.pi
        np.testing.assert_allclose(err, 0, atol=1e-9)
        w = rng.normal(size=50)
        np.testing.assert_allclose(body_rate(r, 1, gyro_sensor(r, 1, w)), w)


def test_axes_mapping_columns_are_sensor_axes_in_body_frame():
    R = axes_to_matrix(["-z", "y", "x"])
    np.testing.assert_array_equal(R[:, 0], [0, 0, -1])
    np.testing.assert_array_equal(R[:, 1], [0, 1, 0])
    np.testing.assert_array_equal(R[:, 2], [1, 0, 0])
    for bad in (["x", "x", "z"], ["x", "y", "-z"], ["x", "y"], ["q", "y", "z"]):
        with pytest.raises(ValueError):
            axes_to_matrix(bad)


def test_pot_conversion_round_trips_and_matches_formula(rig):
    raw = np.array([[0, 511, 1023]])
    np.testing.assert_allclose(pot_to_length_mm(rig, raw), [[168.0, 168 + 511 / 1023 * 100, 268.0]])
    lengths = np.random.default_rng(2).uniform(168, 268, (100, 3))
    back = pot_to_length_mm(rig, length_to_pot(rig, lengths))
    assert np.max(np.abs(back - lengths)) <= 100 / 1023 / 2 + 1e-12
    assert length_to_pot(rig, [[100.0, 300.0, 200.0]]).tolist() == [[0, 1023, 327]]  # 32 / 100 · 1023 = 327.4


@pytest.mark.parametrize(
    "old,new,key,problem",
    [
        ("stroke_mm = 100.0", "stroke_mm = -5.0", "actuators[0].stroke_mm", "outside"),
        ('kind = "planar_3rpr"', 'kind = "hexapod"', "mechanism.kind", "not one of"),
        ("adc_bits = 10", "adc_bits = 10.5", "actuators[0].adc_bits", "integer"),
        ('axes = ["z", "x", "y"]', 'axes = ["z", "x", "-y"]', "imus[0].axes", "reflection"),
        ("gravity_base = [0.0, -9.80665, 0.0]", "gravity_base = [0.0, -9806.65, 0.0]", "mechanism.gravity_base", "unit"),
        ("gravity_base = [0.0, -9.80665, 0.0]", "gravity_base = [0.0, 0.0, -9.80665]", "mechanism.gravity_base", "normal"),
        ("[340.0, 0.0]", "[340.0, 0.0, 1.0]", "mechanism.base_joints_mm", "shape"),
        ("platform_joints_mm = [[0.0, 0.0], [60.0, 0.0], [0.0, 60.0]]", "platform_joints_mm = [[0.0, 0.0], [60.0, 0.0], [120.0, 0.0]]", "mechanism.platform_joints_mm", "collinear"),
        ("min_length_mm = 168.0", "min_lenght_mm = 168.0", "actuators[0].min_length_mm", "missing"),
        ('id = "3rpr-paper"', 'id = "a-very-long-rig-identifier"', "rig.id", "16"),
        ("gamma_deg = [10.0, 46.0]", "gamma_deg = [46.0, 10.0]", "workspace.gamma_deg", "low < high"),
        ('name = "platform"', 'name = "leg3"', "imus", "more than one"),
        ("accel_range_g = 2", "accel_range_g = 3", "imus[0].accel_lsb_mps2", "datasheet"),
        ("fps = 60.0", "fps = 60.0\nshutter = 1", "camera.shutter", "unknown"),
        ("x_mm = [185.0, 240.0]", "x_mm = [0.185, 0.240]", "workspace", "outside the actuator range"),
        ("min_length_mm = 168.0", "min_length_mm = 0.168", "actuators[0].min_length_mm", "outside"),
    ],
)
def test_bad_rig_file_names_file_key_and_problem(old, new, key, problem):
    lines = PAPER.read_text().splitlines()
    first = next(i for i, line in enumerate(lines) if old in line and not line.lstrip().startswith("#"))
    lines[first] = lines[first].replace(old, new)
    with pytest.raises(RigFileError) as info:
        loads_rig("\n".join(lines), "rigs/bad.toml")
    assert info.value.file == "rigs/bad.toml"
    assert info.value.key == key
    assert problem in info.value.problem
    assert str(info.value).startswith(f"rigs/bad.toml: {key}: ")


def test_unreadable_and_invalid_toml_are_rig_file_errors(tmp_path):
    with pytest.raises(RigFileError, match="cannot read"):
        load_rig(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[rig\nname=")
    with pytest.raises(RigFileError, match="not valid TOML"):
        load_rig(bad)


def test_a_new_mechanism_kind_loads_through_the_same_rig_loader():
    # A spatial kind (here a toy tripod) only registers a class; rig.py is untouched.
    from dataclasses import dataclass

    from hil.core.kinematics import MECHANISM_KINDS, register_kind
    from hil.core.kinematics.interface import Actuator, Body, PoseCoordinate

    @dataclass(frozen=True)
    class ToyTripod:
        base_radius_mm: float
        kind = "toy_tripod_for_test"
        planar = False
        # the loader reads counts and names from these interface attributes only
        pose_coordinates = (PoseCoordinate("z", False), PoseCoordinate("roll", True), PoseCoordinate("pitch", True))
        bodies = (*(Body(f"leg{k + 1}", "leg", ("theta",), k) for k in range(3)), Body("platform", "platform", ("roll", "pitch")))
        actuators = tuple(Actuator(f"leg{k + 1}", "prismatic") for k in range(3))

        @classmethod
        def from_table(cls, reader):
            return cls(reader.number("base_radius_mm", lo=0.0, lo_open=True))

    register_kind(ToyTripod)
    try:
        text = PAPER.read_text()
        mech_start = text.index("[mechanism]")
        mech_end = text.index("[[actuators]]")
        ws_start = text.index("[workspace]")
        text = (
            text[:mech_start]
            + '[mechanism]\nkind = "toy_tripod_for_test"\ngravity_base = [0.0, 0.0, -9.80665]\nbase_radius_mm = 120.0\n\n'
            + text[mech_end:ws_start]
            + "[workspace]\nz_mm = [200.0, 300.0]\nroll_deg = [-20.0, 20.0]\npitch_deg = [-20.0, 20.0]\n"
        )
        rig = loads_rig(text, "tripod.toml")
        assert rig.mechanism == ToyTripod(120.0)
        assert rig.workspace["roll_deg"] == (-20.0, 20.0)
        with pytest.raises(RigFileError, match="workspace.pitch_deg: missing"):
            loads_rig(text.replace("pitch_deg = [-20.0, 20.0]\n", ""), "tripod.toml")
    finally:
        MECHANISM_KINDS.pop("toy_tripod_for_test")
