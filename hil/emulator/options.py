"""Command-line options that build an `EmulatorConfig` (shared by `hil emulate` and `hil run --emulate`)."""

from __future__ import annotations

import argparse

from hil.emulator.device import EmulatorConfig
from hil.emulator.faults import FaultConfig
from hil.emulator.imu_model import ImuNoise
from hil.emulator.timing import DEFAULT_SPEEDUP


def add_emulator_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("emulated bench")
    group.add_argument("--seed", type=int, default=1, help="seed of every random draw of the emulator (default 1)")
    group.add_argument("--speed", type=float, default=1.0,
                       help="device clock speed relative to wall-clock time (default 1: real time)")
    group.add_argument("--joint-error-mm", type=float, default=0.5,
                       help="rms difference between true and nominal joint coordinates (default 0.5 mm)")
    group.add_argument("--noise-scale", type=float, default=1.0,
                       help="multiplies every IMU noise and error term (0: ideal sensors)")
    group.add_argument("--jitter-us", type=float, default=20.0, help="sample start jitter (default 20 µs)")
    group.add_argument("--device-speedup", type=float, default=DEFAULT_SPEEDUP,
                       help=f"emulated controller speed relative to the paper's Arduino Mega (default {DEFAULT_SPEEDUP:g})")
    group.add_argument("--no-sim-truth", action="store_true", help="do not send SIM_TRUTH frames")
    FaultConfig.add_arguments(parser)


def emulator_config_from_args(args: argparse.Namespace) -> EmulatorConfig:
    try:
        faults = FaultConfig.from_args(args)
    except ValueError as exc:
        raise SystemExit(f"hil: error: {exc}") from None
    return EmulatorConfig(
        seed=args.seed,
        joint_error_mm=args.joint_error_mm,
        imu_noise=ImuNoise().scaled(args.noise_scale),
        jitter_us=args.jitter_us,
        speedup=args.device_speedup,
        sim_truth=not args.no_sim_truth,
        faults=faults,
    )
