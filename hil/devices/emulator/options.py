"""Command-line options that build an `EmulatorConfig` (shared by `hil emulate` and `hil run --emulate`)."""

from __future__ import annotations

import argparse

from hil.commands import _args
from hil.devices.emulator.device import EmulatorConfig
from hil.devices.emulator.faults import FaultConfig
from hil.devices.emulator.imu_model import ImuNoise
from hil.devices.emulator.pot_model import PotNoise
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
# Beyond a few mm a zero calibration was not done at all; beyond 10 % a gain not either.
POT_OFFSET_MM = _args.number("mm", 0.0, 10.0)
POT_GAIN_ERROR = _args.number("", 0.0, 0.1)
# More play than a few mm is a broken gearbox, not a worn one.
BACKLASH_MM = _args.number("mm", 0.0, 5.0)


def add_emulator_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("emulated bench")
    group.add_argument("--seed", type=_args.seed, default=1,
                       help="seed of every random draw of the emulator (default 1)")
    group.add_argument("--speed", type=SPEED, default=1.0,
                       help="device clock speed relative to wall-clock time (default 1: real time)")
    group.add_argument("--geometry-seed", type=_args.seed, default=EmulatorConfig.geometry_seed,
                       help="seed of the true joint positions alone, so sessions of other --seed values share "
                            f"one mis-built bench (default {EmulatorConfig.geometry_seed})")
    group.add_argument("--joint-error-mm", type=JOINT_ERROR_MM, default=EmulatorConfig.joint_error_mm,
                       help="rms difference between true and nominal joint coordinates "
                            f"(default {EmulatorConfig.joint_error_mm:g} mm)")
    group.add_argument("--noise-scale", type=NOISE_SCALE, default=1.0,
                       help="multiplies every IMU noise and error term (0: ideal sensors)")
    pots = PotNoise()
    group.add_argument("--pot-offset-mm", type=POT_OFFSET_MM, default=pots.offset_mm,
                       help=f"rms zero error of each potentiometer after the user's calibration (default {pots.offset_mm:g} mm)")
    group.add_argument("--pot-gain-error", type=POT_GAIN_ERROR, default=pots.gain_error,
                       help=f"rms relative slope error of each potentiometer (default {pots.gain_error:g})")
    group.add_argument("--backlash-mm", type=BACKLASH_MM, default=pots.backlash_mm,
                       help=f"play between each potentiometer and its rod, read on the side of the last motion "
                            f"(default {pots.backlash_mm:g} mm)")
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
        geometry_seed=args.geometry_seed,
        imu_noise=ImuNoise().scaled(args.noise_scale),
        pot_noise=PotNoise(offset_mm=args.pot_offset_mm, gain_error=args.pot_gain_error,
                           backlash_mm=args.backlash_mm),
        jitter_us=args.jitter_us,
        speedup=args.device_speedup,
        sim_truth=not args.no_sim_truth,
        faults=faults,
    )
