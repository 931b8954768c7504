"""The error model's one declaration (hil.core.error_model): its defaults are the emulator's,
a rig file's [emulator] table reaches the emulated device, and options override the table."""

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from hil.core.error_model import KEYS, ErrorModel
from hil.core.rig import loads_rig, resolve_rig
from hil.devices.emulator.device import EmulatedDevice, EmulatorConfig, imu_noise_of
from hil.devices.emulator.imu_model import ImuNoise
from hil.devices.emulator.imu_timing import ImuTimingConfig
from hil.devices.emulator.options import add_emulator_arguments, emulator_config_from_args
from hil.devices.emulator.pot_model import PotNoise

ROOT = Path(__file__).resolve().parents[2]
PAPER = resolve_rig("planar_3rpr_paper")


def test_the_declared_defaults_are_the_emulators_own():
    e = ErrorModel()
    assert imu_noise_of(e) == ImuNoise()
    assert PotNoise(noise_lsb=e.pot_noise_lsb, offset_mm=e.pot_offset_mm, gain_error=e.pot_gain_error,
                    backlash_mm=e.backlash_mm) == PotNoise()
    assert ImuTimingConfig.from_error_model(e) == ImuTimingConfig()
    assert (e.joint_error_mm, e.geometry_seed) == (EmulatorConfig.joint_error_mm, EmulatorConfig.geometry_seed)
    assert EmulatorConfig.for_rig(PAPER) == EmulatorConfig()


def _rig(body: str):
    return loads_rig(PAPER.source_text + "\n[emulator]\n" + body + "\n", "bench.toml")


def test_a_rig_files_table_reaches_the_emulated_device():
    rig = _rig("pot_offset_mm = 0.05\nbacklash_mm = 0.1\ndlpf_cfg = 3\nnoise_scale = 0.5\ngeometry_seed = 11\n"
               "vibration_mps2 = [1.0, 1.0, 1.0, 2.0]")
    device = EmulatedDevice(rig)
    assert device.pots.noise.offset_mm == 0.05 and device.pots.noise.backlash_mm == 0.1
    assert device.imu_timing.config.dlpf_cfg == 3
    assert device.imus[0].noise.gyro_bias_dps == ImuNoise().gyro_bias_dps * 0.5
    assert device.imus[0].noise.vibration_mps2 == (0.5, 0.5, 0.5, 1.0)
    other = EmulatedDevice(PAPER, EmulatorConfig(geometry_seed=11))
    np.testing.assert_array_equal(device.truth.base_joints_mm, other.truth.base_joints_mm)


def test_options_override_the_rig_files_values_and_leave_the_others():
    rig = _rig("pot_offset_mm = 0.05\ndlpf = false")
    parser = argparse.ArgumentParser()
    add_emulator_arguments(parser)
    config = emulator_config_from_args(parser.parse_args(["--pot-offset-mm", "0.3", "--smplrt-div", "0"]), rig)
    assert config.pot_noise.offset_mm == 0.3
    assert config.imu_timing == dataclasses.replace(ImuTimingConfig(), dlpf=False, smplrt_div=0)
    assert emulator_config_from_args(parser.parse_args([]), rig) == EmulatorConfig.for_rig(rig)


def test_every_key_is_documented_in_the_rig_file_reference():
    text = (ROOT / "rigs" / "README.md").read_text(encoding="utf-8")
    missing = [k.name for k in KEYS if f"`{k.name}`" not in text]
    assert not missing
