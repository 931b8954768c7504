"""Command-line options that build an `EmulatorConfig` (shared by `hil emulate` and `hil run --emulate`).

Every parameter of the error model (hil.core.error_model, the rig file's `[emulator]` table) is
an option of the same name (`pot_offset_mm` → `--pot-offset-mm`); an option not given takes the
rig file's value, and a rig without the table the documented default."""

from __future__ import annotations

import argparse

from hil.commands import _args
from hil.core.disturbance import DISTURBANCES, DisturbanceError, with_rpm
from hil.core.error_model import KEYS, ErrorModel, with_overrides
from hil.devices.emulator.device import EmulatorConfig
from hil.devices.emulator.faults import FaultConfig
from hil.devices.emulator.timing import DEFAULT_SPEEDUP
from hil.errors import HilError


# The pty paces device time at `speed` x wall time: far below 0.01 a session would look hung.
SPEED = _args.number("", 0.01, 1000.0)
# Larger joint errors than a few cm make a different mechanism, not a mis-built one.
JOINT_ERROR_MM = _args.number("mm", 0.0, 50.0)
# Beyond ~100x the datasheet noise the int16 registers saturate on every sample.
NOISE_SCALE = _args.number("", 0.0, 100.0)
# A start jitter of 10 ms is a whole period at 100 Hz: beyond that it is not jitter.
JITTER_US = _args.number("µs", 0.0, 10_000.0)
DEVICE_SPEEDUP = _args.number("", 0.01, 1e5)
# Beyond a few mm a zero calibration was not done at all; beyond 10 % a gain not either.
POT_OFFSET_MM = _args.number("mm", 0.0, 10.0)
POT_GAIN_ERROR = _args.number("", 0.0, 0.1)
# More play than a few mm is a broken gearbox, not a worn one.
BACKLASH_MM = _args.number("mm", 0.0, 5.0)
# an engine speed: 100 000 rev/min is beyond any UAV motor's
RPM = _args.number("rev/min", 0.0, 100000.0, lo_open=True)


class DisturbanceOptionError(HilError):
    """--disturbance on a rig that cannot have it (names the option, the rig and what it lacks)."""


def _flag(value: str) -> str:
    # kept as "on"/"off" (not a bool) so that a device URL written from the options keeps an "off"
    if value.lower() in ("1", "true", "on", "yes"):
        return "on"
    if value.lower() in ("0", "false", "off", "no"):
        return "off"
    raise argparse.ArgumentTypeError(f"expected on or off (1/0), got {value!r}")


class _Levels(tuple):
    """Per-body values that print back as the option's text (`1.5,1.1,1.9,1.9`)."""

    def __str__(self) -> str:
        return ",".join(repr(v) for v in self)


def _option_type(key):
    current = getattr(ErrorModel(), key.name)
    if isinstance(current, bool):
        return _flag
    if isinstance(current, int):
        return _args.seed if key.name == "geometry_seed" else _args.integer("", int(key.lo), int(key.hi))
    if isinstance(current, tuple):
        one = _args.number(key.unit, key.lo, key.hi)

        def levels(text: str, n=len(current)):
            parts = text.split(",")
            if len(parts) != n:
                raise argparse.ArgumentTypeError(f"expected {n} comma-separated values, got {text!r}")
            return _Levels(one(p) for p in parts)
        return levels
    # the bounds of the rig file's keys, and the option types' own limits where they are tighter
    return {"joint_error_mm": JOINT_ERROR_MM, "noise_scale": NOISE_SCALE, "pot_offset_mm": POT_OFFSET_MM,
            "pot_gain_error": POT_GAIN_ERROR, "backlash_mm": BACKLASH_MM}.get(
        key.name, _args.number(key.unit, key.lo, key.hi))


def _default_text(key) -> str:
    value = getattr(ErrorModel(), key.name)
    if isinstance(value, bool):
        value = "on" if value else "off"
    elif isinstance(value, tuple):
        value = ",".join(f"{v:g}" for v in value)
    elif isinstance(value, float):
        value = f"{value:g}"
    return f"{value}{' ' + key.unit if key.unit else ''}"


def add_emulator_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("emulated bench")
    group.add_argument("--seed", type=_args.seed, default=1,
                       help="seed of every random draw of the emulator (default 1)")
    group.add_argument("--speed", type=SPEED, default=1.0,
                       help="device clock speed relative to wall-clock time (default 1: real time)")
    errors = parser.add_argument_group("error model (default: the rig file's [emulator] value, else the one given)")
    for key in KEYS:
        errors.add_argument("--" + key.name.replace("_", "-"), dest=key.name, type=_option_type(key), default=None,
                            metavar="ON|OFF" if isinstance(getattr(ErrorModel(), key.name), bool) else None,
                            help=f"{key.doc} (default {_default_text(key)})")
    group.add_argument("--jitter-us", type=JITTER_US, default=20.0, help="sample start jitter (default 20 µs)")
    group.add_argument("--device-speedup", type=DEVICE_SPEEDUP, default=DEFAULT_SPEEDUP,
                       help=f"emulated controller speed relative to the paper's Arduino Mega (default {DEFAULT_SPEEDUP:g})")
    group.add_argument("--no-sim-truth", action="store_true", help="do not send SIM_TRUTH frames")
    group.add_argument("--disturbance", choices=DISTURBANCES, default="none",
                       help="move the mechanism's base: uav (the rig's [disturbance.uav]: rotor harmonics, "
                            "broadband buffeting, slow manoeuvres; SIM_BASE truth) or none (default)")
    group.add_argument("--disturbance-rpm", type=RPM, default=None, metavar="RPM",
                       help="engine speed of --disturbance uav over the rig's rpm (blade-pass f1 = blades * rpm / 60)")
    FaultConfig.add_arguments(parser)


def error_model_from_args(args: argparse.Namespace, rig=None) -> ErrorModel:
    """The rig's error model (the defaults without a rig) with the options given on top."""
    base = rig.error_model if rig is not None else ErrorModel()
    given = {k.name: getattr(args, k.name, None) for k in KEYS}
    given = {k: (v == "on" if isinstance(v, str) else tuple(v) if isinstance(v, tuple) else v) for k, v in given.items()}
    return with_overrides(base, **given)


def disturbance_from_args(args: argparse.Namespace, rig=None):
    """The moving base's parameters (hil.core.disturbance.UavParams) the options ask for, or None;
    DisturbanceOptionError where the rig cannot have it (checked only when `rig` is given)."""
    kind = getattr(args, "disturbance", "none") or "none"
    rpm = getattr(args, "disturbance_rpm", None)
    if kind == "none":
        if rpm is not None:
            raise DisturbanceOptionError("--disturbance-rpm needs --disturbance uav")
        return None
    if rig is None:
        return None
    if getattr(rig.mechanism, "planar", False):
        raise DisturbanceOptionError(f"--disturbance {kind}: rig {rig.rig_id!r} is planar; a moving base needs a "
                                     "spatial mechanism")
    if rig.uav is None:
        raise DisturbanceOptionError(f"--disturbance {kind}: rig {rig.rig_id!r} ({rig.source_path}) has no "
                                     "[disturbance.uav] table (rpm, blades, orders, amplitudes: rigs/README.md)")
    if rpm is None:
        return rig.uav
    try:
        return with_rpm(rig.uav, rpm)
    except DisturbanceError as exc:
        raise DisturbanceOptionError(f"--disturbance-rpm: {exc.problem}") from None


def emulator_config_from_args(args: argparse.Namespace, rig=None) -> EmulatorConfig:
    faults = FaultConfig.from_args(args)
    model = error_model_from_args(args, rig)
    carrier = _ModelRig(model)
    return EmulatorConfig.for_rig(
        carrier,
        seed=args.seed,
        jitter_us=args.jitter_us,
        speedup=args.device_speedup,
        sim_truth=not args.no_sim_truth,
        faults=faults,
        disturbance=disturbance_from_args(args, rig),
    )


class _ModelRig:
    """What `EmulatorConfig.for_rig` reads of a rig: its error model."""

    def __init__(self, error_model: ErrorModel):
        self.error_model = error_model
