"""Command-line options that build an `EmulatorConfig` (shared by `hil emulate` and `hil run --emulate`)."""

from __future__ import annotations

import argparse

from hil.commands import _args
from hil.devices.emulator.device import EmulatorConfig
from hil.devices.emulator.faults import FaultConfig
from hil.devices.emulator.imu_model import ImuNoise
from hil.devices.emulator.timing import DEFAULT_SPEEDUP


# The pty paces device time at `speed` x wall time: far below 0.01 a session would look hung.
SPEED = _args.number("", 0.01, 1000.0)
# Larger joint errors than a few cm make a different mechanism, not a mis-built one.
JOINT_ERROR_MM = _args.number("mm", 0.0, 50.0)
# Beyond ~100x the datasheet noise the int16 registers saturate on every sample.
NOISE_SCALE = _args.number("", 0.0, 100.0)
# A start jitter of 10 ms is a whole period at 100 Hz: beyond that it is not jitter.
JITTER_US = _args.number("µs", 0.0, 10_000.0)
DEVICE_SPEEDUP = _args.number("", 0.01, 1e5)


def add_emulator_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("emulated bench")
    group.add_argument("--seed", type=_args.seed, default=1,
                       help="seed of every random draw of the emulator (default 1)")
    group.add_argument("--speed", type=SPEED, default=1.0,
                       help="device clock speed relative to wall-clock time (default 1: real time)")
    group.add_argument("--joint-error-mm", type=JOINT_ERROR_MM, default=0.5,
                       help="rms difference between true and nominal joint coordinates (default 0.5 mm)")
    group.add_argument("--noise-scale", type=NOISE_SCALE, default=1.0,
                       help="multiplies every IMU noise and error term (0: ideal sensors)")
    group.add_argument("--jitter-us", type=JITTER_US, default=20.0, help="sample start jitter (default 20 µs)")
    group.add_argument("--device-speedup", type=DEVICE_SPEEDUP, default=DEFAULT_SPEEDUP,
                       help=f"emulated controller speed relative to the paper's Arduino Mega (default {DEFAULT_SPEEDUP:g})")
    group.add_argument("--no-sim-truth", action="store_true", help="do not send SIM_TRUTH frames")
    FaultConfig.add_arguments(parser)


def emulator_config_from_args(args: argparse.Namespace) -> EmulatorConfig:
    faults = FaultConfig.from_args(args)
    return EmulatorConfig(
        seed=args.seed,
        joint_error_mm=args.joint_error_mm,
        imu_noise=ImuNoise().scaled(args.noise_scale),
        jitter_us=args.jitter_us,
        speedup=args.device_speedup,
        sim_truth=not args.no_sim_truth,
        faults=faults,
    )
