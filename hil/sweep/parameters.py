"""What a sweep may vary: the emulated session's options, the estimator configuration's keys and
two scales of the kind's Kalman defaults, each checked by the validator the rest of the bench uses
for it (the CLI's argparse types, `EstimatorConfig`'s ranges), so a value the spec accepts is one
`hil run --emulate` or `hil replay --config` would accept.

A run's settings are a flat dict {spec name: value}; `session_settings` fills the defaults
(`hil run`'s) and `estimator_config` builds the configuration a run records and replays with.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from typing import Any, Callable

from hil.commands import _args
from hil.core.estimation.config import KEY_PATHS, EstimatorConfig, EstimatorConfigError
from hil.core.table2 import DEFAULT_WORK_MODE, WORK_MODES
from hil.devices.emulator.device import EmulatorConfig
from hil.devices.emulator.imu_model import ImuNoise
from hil.devices.emulator.options import DEVICE_SPEEDUP, JITTER_US, JOINT_ERROR_MM, NOISE_SCALE
from hil.devices.emulator.timing import DEFAULT_SPEEDUP
from hil.errors import HilError

TRAJECTORIES = ("random", "sine")
# the Kalman Q / R of the kind's defaults times this: the paper's tuning question (0.1–10×)
SCALE = _args.number("", 0.0, 1e6, lo_open=True)
SCALES = {"kalman.q_scale": "kalman_q", "kalman.r_scale": "kalman_r"}


class SweepSpecError(HilError):
    """A sweep spec that cannot run; names the file, the key and the problem."""

    def __init__(self, file, key: str, problem: str):
        self.file, self.key, self.problem = str(file), key, problem
        super().__init__(f"{self.file}: {key}: {problem}")


@dataclass(frozen=True)
class SessionParameter:
    default: Any
    parse: Callable[[str], Any]  # an argparse type of hil.commands._args / the emulator's options
    kind: type
    help: str


def _trajectory(text: str) -> str:
    if text not in TRAJECTORIES:
        raise argparse.ArgumentTypeError(f"must be one of {', '.join(TRAJECTORIES)}, got {text!r}")
    return text


def _boolean(text: str) -> bool:
    if text not in ("true", "false"):
        raise argparse.ArgumentTypeError(f"must be true or false, got {text!r}")
    return text == "true"


_MAX_RATE_HZ = 1e6 / EmulatorConfig().min_period_us  # the device refuses shorter periods (INFO.min_period_us)

SESSION: dict[str, SessionParameter] = {
    "rate_hz": SessionParameter(200.0, _args.number("Hz", _args.MIN_RATE_HZ, min(_args.MAX_RATE_HZ, _MAX_RATE_HZ)),
                                float, "sample rate, Hz"),
    "duration_s": SessionParameter(14.0, _args.trajectory_s, float, "trajectory length, s"),
    "trajectory": SessionParameter("random", _trajectory, str, "random or sine"),
    "trajectory_seed": SessionParameter(0, _args.seed, int, "seed of the random trajectory"),
    "seed": SessionParameter(1, _args.seed, int, "emulator seed (a repeat adds its index)"),
    "work_mode": SessionParameter(DEFAULT_WORK_MODE, _args.choice_int(WORK_MODES, what="a work mode of the paper's Table 2:"),
                                  int, "on-board work mode (Table 2 row)"),
    "noise_scale": SessionParameter(1.0, NOISE_SCALE, float, "IMU noise and error terms × this"),
    "joint_error_mm": SessionParameter(0.5, JOINT_ERROR_MM, float, "geometry error σ: rms true-vs-nominal joint error, mm"),
    "geometry_seed": SessionParameter(7, _args.seed, int, "seed of the true geometry's draw"),
    "jitter_us": SessionParameter(20.0, JITTER_US, float, "sample start jitter, µs"),
    "device_speedup": SessionParameter(DEFAULT_SPEEDUP, DEVICE_SPEEDUP, float, "emulated controller speed vs the Mega"),
    "camera": SessionParameter(False, _boolean, bool, "record the synthetic camera; replay takes optical truth"),
}
ESTIMATOR = tuple(KEY_PATHS) + tuple(SCALES)
ALL = tuple(SESSION) + ESTIMATOR


def known_names() -> str:
    return ", ".join(ALL)


def _toml_text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def check_value(source, key: str, name: str, value):
    """`value` for parameter `name` as the run uses it; SweepSpecError naming `key` otherwise."""
    if name in SESSION:
        p = SESSION[name]
        if isinstance(value, (list, dict)) or (p.kind is not bool and isinstance(value, bool)) \
                or (p.kind in (int, float) and not isinstance(value, (int, float))) \
                or (p.kind is int and isinstance(value, float) and not value.is_integer()):
            raise SweepSpecError(source, key, f"{value!r} is not {'an integer' if p.kind is int else 'a ' + p.kind.__name__}"
                                              f" ({p.help})")
        text = _toml_text(int(value) if p.kind is int else value)
        try:
            return p.parse(text)
        except argparse.ArgumentTypeError as exc:
            raise SweepSpecError(source, key, str(exc)) from None
    if name in SCALES:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SweepSpecError(source, key, f"{value!r} is not a number")
        try:
            return SCALE(str(value))
        except argparse.ArgumentTypeError as exc:
            raise SweepSpecError(source, key, str(exc)) from None
    if name == "lls.leg_sets":
        return _leg_sets(source, key, value)
    if name in KEY_PATHS:
        return value  # checked against the rig's kind by `estimator_config`
    raise SweepSpecError(source, key, f"unknown parameter {name!r} (known: {known_names()})")


def _leg_sets(source, key: str, value) -> list:
    """Legs fused: one leg set ([1, 2, 3]) or several ([[1, 3], [1, 2, 3]]), as a list of sets."""
    def is_set(v):
        return isinstance(v, list) and v and all(isinstance(k, int) and not isinstance(k, bool) for k in v)

    if is_set(value):
        return [value]
    if isinstance(value, list) and value and all(is_set(v) for v in value):
        return value
    raise SweepSpecError(source, key, f"{value!r}: a leg set is a list of leg numbers, e.g. [1, 2, 3], "
                                      "or several, e.g. [[1, 3], [1, 2, 3]]")


def session_settings(settings: dict) -> dict:
    """Every session parameter: the defaults, then `settings`."""
    return {**{k: p.default for k, p in SESSION.items()}, **{k: v for k, v in settings.items() if k in SESSION}}


def estimator_config(base: EstimatorConfig, settings: dict, source: str = "<sweep>") -> EstimatorConfig:
    """`base` with the run's estimator keys set, then the Kalman scales applied."""
    keys = {k: v for k, v in settings.items() if k in KEY_PATHS}
    try:
        config = base.with_keys(keys, source)
    except EstimatorConfigError as exc:
        raise SweepSpecError(source, exc.key, exc.problem) from None
    changes = {}
    for name, field in SCALES.items():
        if name in settings:
            scale = float(settings[name])
            value = getattr(config, field)
            changes[field] = tuple(tuple(v * scale for v in q) if isinstance(q, tuple) else q * scale for q in value)
    try:
        return config.with_(**changes) if changes else config
    except EstimatorConfigError as exc:
        raise SweepSpecError(source, f"{' × '.join(n for n in SCALES if n in settings)}", exc.problem) from None


def emulator_config(session: dict) -> EmulatorConfig:
    return EmulatorConfig(seed=int(session["seed"]), joint_error_mm=float(session["joint_error_mm"]),
                          geometry_seed=int(session["geometry_seed"]),
                          imu_noise=ImuNoise().scaled(float(session["noise_scale"])),
                          jitter_us=float(session["jitter_us"]), speedup=float(session["device_speedup"]))


def column_value(value):
    """A parameter value as a results-table cell: lists (leg sets, per-body values) as text."""
    if isinstance(value, (list, tuple)):
        return str(list(value)).replace("(", "[").replace(")", "]")
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
