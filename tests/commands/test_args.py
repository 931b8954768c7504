"""The validated argparse types: finite, in range, the unit and the range in the message."""

import argparse

import numpy as np
import pytest

from hil.commands import _args
from hil.devices.emulator.faults import FAULT_TIME_S, RATE
from hil.core.trajectory import GRID_S, MAX_DURATION_S, MIN_DURATION_S, random_trajectory


@pytest.mark.parametrize("text", ["nan", "NaN", "inf", "-inf", "1e309", "x", "", "0", "-1", "1e-300", "14400.001"])
def test_trajectory_seconds_refuses_what_is_not_finite_positive_and_bounded(text):
    with pytest.raises(argparse.ArgumentTypeError) as info:
        _args.trajectory_s(text)
    assert str(info.value) == f"must be a finite number of seconds in [0.01, 14400], got {text!r}"


@pytest.mark.parametrize("text,value", [("0.01", 0.01), ("14400", 14400.0), ("2.5", 2.5), (" 7 ", 7.0)])
def test_trajectory_seconds_accepts_its_range(text, value):
    assert _args.trajectory_s(text) == value


def test_open_and_closed_ends():
    rate = _args.number("", 0.0, 1.0, hi_open=True)
    assert rate("0") == 0.0 and rate("0.999") == 0.999
    with pytest.raises(argparse.ArgumentTypeError, match=r"in \[0, 1\), got '1'"):
        rate("1")
    positive = _args.number("mm", 0.0, lo_open=True)
    with pytest.raises(argparse.ArgumentTypeError, match="must be a finite number of mm > 0, got '0'"):
        positive("0")
    assert positive("1e300") == 1e300
    with pytest.raises(argparse.ArgumentTypeError, match="must be a finite number of mm > 0, got 'inf'"):
        positive("inf")


def test_integers_refuse_floats_and_out_of_range():
    assert _args.seed("0") == 0 and _args.seed(str(2**64 - 1)) == 2**64 - 1
    for text in ("-1", "1.0", "1e3", str(2**64), "9" * 5000):
        with pytest.raises(argparse.ArgumentTypeError, match=r"must be an integer in \[0, 2\^64 - 1\]"):
            _args.seed(text)
    with pytest.raises(argparse.ArgumentTypeError, match=r"must be an integer of ms in \[0, 65535\], got '65536'"):
        _args.integer("ms", 0, 65535)("65536")


def test_choice_int_takes_hex_and_names_the_choices():
    mode = _args.choice_int((1, 4, 0x5A), what="one of")
    assert mode("0x5a") == 0x5A and mode("4") == 4
    with pytest.raises(argparse.ArgumentTypeError, match=r"must be one of 1, 4, 0x5A, got '5'"):
        mode("5")


def test_rate_limits_match_the_devices_shortest_period():
    assert _args.MAX_RATE_HZ == 1e6 / 100  # INFO.min_period_us of the emulator and the firmware
    from hil.devices.emulator.device import EmulatorConfig

    assert EmulatorConfig().min_period_us == 100


def test_trajectory_limits_are_the_generators():
    assert (_args.MIN_TRAJECTORY_S, _args.MAX_TRAJECTORY_S) == (MIN_DURATION_S, MAX_DURATION_S)
    # the longest allowed trajectory fits a 5 ms grid within a few million poses
    assert MAX_DURATION_S / GRID_S < 5e6


def test_fault_types():
    assert RATE("0.5") == 0.5
    for bad in ("1", "-0.1", "nan"):
        with pytest.raises(argparse.ArgumentTypeError):
            RATE(bad)
    for bad in ("-1", "nan", "inf"):
        with pytest.raises(argparse.ArgumentTypeError, match="seconds"):
            FAULT_TIME_S(bad)


def test_every_numeric_option_of_every_command_has_a_validating_type():
    from hil.cli import build_parser

    parser = build_parser()
    unchecked = []

    def walk(p, path):
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, f"{path} {name}")
            elif action.type in (int, float):
                unchecked.append(f"{path} {'/'.join(action.option_strings) or action.dest}")

    walk(parser, "hil")
    assert not unchecked, f"plain int/float options (no range, NaN accepted): {unchecked}"


def test_a_short_random_trajectory_from_the_smallest_duration_is_valid():
    from hil.core.rig import resolve_rig

    rig = resolve_rig("planar_3rpr_paper")
    traj = random_trajectory(rig, _args.trajectory_s(repr(_args.MIN_TRAJECTORY_S)), 0)
    assert len(traj.t_s) == 3 and np.all(np.isfinite(traj.pose))
