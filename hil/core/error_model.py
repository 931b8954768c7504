"""The emulated bench's error model as a rig file's `[emulator]` table: keys, units, defaults.

One declaration per parameter (name, unit, default, allowed range, what it is). The rig loader
reads the table through it (`load_error_model`, errors name the file and key), rigs/README.md
documents it, and the emulator builds its configuration from it
(`hil.devices.emulator.device.EmulatorConfig.for_rig`); a CLI option of the same name
(`--pot-offset-mm`, ...) overrides the rig's value. The defaults are the emulator's own
(tests/emulator check the two equal), so a rig without the table emulates the documented
bench. Pure: no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

# MPU-9250 register fields (register map rev 1.6): DLPF_CFG and A_DLPF_CFG are 3 bits,
# SMPLRT_DIV one byte.
_CFG_MAX = 7


@dataclass(frozen=True)
class ErrorModel:
    """Every parameter of the emulated bench's errors (the rig's `[emulator]` table)."""

    # bench: true joints differ from the rig's nominal ones (rms per coordinate), drawn from the
    # geometry seed, which also draws the potentiometers' calibration errors
    joint_error_mm: float = 1.0
    geometry_seed: int = 7
    # potentiometers (hil.devices.emulator.pot_model)
    pot_offset_mm: float = 0.2
    pot_gain_error: float = 0.003
    backlash_mm: float = 0.25
    pot_noise_lsb: float = 0.4
    # IMUs (hil.devices.emulator.imu_model.ImuNoise), each term multiplied by noise_scale
    noise_scale: float = 1.0
    accel_white_mps2: float = 0.03
    gyro_white_dps: float = 0.1
    accel_bias_mps2: float = 0.02
    gyro_bias_dps: float = 0.5
    accel_drift_mps2_per_sqrt_s: float = 0.0005
    gyro_drift_dps_per_sqrt_s: float = 0.005
    accel_scale_error: float = 0.003
    gyro_scale_error: float = 0.01
    vibration_mps2: tuple[float, float, float, float] = (1.5, 1.1, 1.9, 1.9)
    gyro_vibration_dps: float = 0.3
    # MPU-9250 digital low-pass filters as configured, and the sequential reads within a sample
    # (hil.devices.emulator.imu_timing). The defaults are the register values of the common
    # Arduino Kalman-filter example sketch (TKJ Electronics' KalmanFilter, MPU-6050 example:
    # SMPLRT_DIV 7, CONFIG 0, ACCEL_CONFIG2 left at its reset value 0), the sketch whose
    # Kalman filter (Q·Δt) the paper's resembles: its ranges (±2 g, ±250 °/s) are the paper's.
    dlpf: bool = True
    dlpf_cfg: int = 0
    accel_dlpf_cfg: int = 0
    smplrt_div: int = 7
    sequential_reads: bool = True
    i2c_clock_khz: float = 100.0  # the Arduino Wire library's default


@dataclass(frozen=True)
class Key:
    name: str
    unit: str
    lo: float
    hi: float
    doc: str


# Ranges: what a bench can be, not a tuning window (the option types in
# hil/devices/emulator/options.py use the same bounds).
KEYS: tuple[Key, ...] = (
    Key("joint_error_mm", "mm", 0.0, 50.0, "rms difference between true and nominal joint coordinates"),
    Key("geometry_seed", "", 0, 2**32 - 1, "seed of the true joints and the potentiometers' calibration errors"),
    Key("pot_offset_mm", "mm", 0.0, 10.0, "rms zero error of each potentiometer after the user's calibration"),
    Key("pot_gain_error", "", 0.0, 0.1, "rms relative slope error of each potentiometer"),
    Key("backlash_mm", "mm", 0.0, 5.0, "play between potentiometer (motor side) and rod"),
    Key("pot_noise_lsb", "counts", 0.0, 100.0, "ADC noise, rms"),
    Key("noise_scale", "", 0.0, 100.0, "multiplies every IMU noise and error term (0: ideal sensors)"),
    Key("accel_white_mps2", "m/s²", 0.0, 100.0, "accelerometer white noise, rms per axis"),
    Key("gyro_white_dps", "°/s", 0.0, 100.0, "gyro white noise, rms per axis"),
    Key("accel_bias_mps2", "m/s²", 0.0, 10.0, "accelerometer bias, standard deviation per axis"),
    Key("gyro_bias_dps", "°/s", 0.0, 50.0, "gyro bias, standard deviation per axis"),
    Key("accel_drift_mps2_per_sqrt_s", "m/s²/√s", 0.0, 1.0, "accelerometer bias random walk"),
    Key("gyro_drift_dps_per_sqrt_s", "°/s/√s", 0.0, 10.0, "gyro bias random walk"),
    Key("accel_scale_error", "", 0.0, 0.5, "accelerometer scale error, standard deviation"),
    Key("gyro_scale_error", "", 0.0, 0.5, "gyro scale error, standard deviation"),
    Key("vibration_mps2", "m/s²", 0.0, 100.0, "motor vibration at full speed: leg1, leg2, leg3, platform"),
    Key("gyro_vibration_dps", "°/s", 0.0, 100.0, "gyro vibration at full speed"),
    Key("dlpf", "", 0, 1, "model the MPU-9250's digital low-pass filters (true/false)"),
    Key("dlpf_cfg", "", 0, _CFG_MAX, "gyro DLPF_CFG (CONFIG register): 0 = 250 Hz … 6 = 5 Hz, 7 = 3600 Hz"),
    Key("accel_dlpf_cfg", "", 0, _CFG_MAX, "accelerometer A_DLPF_CFG (ACCEL_CONFIG2): 0/1 = 218 Hz … 6 = 5 Hz, 7 = 420 Hz"),
    Key("smplrt_div", "", 0, 255, "SMPLRT_DIV: the data registers update at the internal rate / (1 + div)"),
    Key("sequential_reads", "", 0, 1, "read the IMUs one after the other within a sample (true/false)"),
    Key("i2c_clock_khz", "kHz", 10.0, 1000.0, "I²C clock, which sets each IMU's read time and so the skew"),
)
KEY_BY_NAME = {k.name: k for k in KEYS}
assert set(KEY_BY_NAME) == {f.name for f in fields(ErrorModel)}


def load_error_model(reader) -> ErrorModel:
    """The `[emulator]` table through a rig `TableReader` (which names the file and key in its
    errors); absent keys take the defaults."""
    default = ErrorModel()
    values = {}
    for key in KEYS:
        if not reader.has(key.name):
            continue
        current = getattr(default, key.name)
        if isinstance(current, bool):
            value = reader.boolean(key.name)
        elif isinstance(current, int):
            value = reader.integer(key.name, lo=int(key.lo), hi=int(key.hi))
        elif isinstance(current, tuple):
            arr = reader.matrix(key.name, (len(current),))
            if arr.min() < key.lo or arr.max() > key.hi:
                reader.fail(key.name, f"values must lie in [{key.lo:g}, {key.hi:g}] {key.unit}, got {arr.tolist()}")
            value = tuple(float(v) for v in arr)
        else:
            value = reader.number(key.name)
            if not key.lo <= value <= key.hi:
                reader.fail(key.name, f"{value:g} {key.unit} outside the allowed range [{key.lo:g}, {key.hi:g}] {key.unit}"
                            .replace("  ", " "))
        values[key.name] = value
    reader.finish()
    return ErrorModel(**values)


def with_overrides(model: ErrorModel, **overrides) -> ErrorModel:
    """`model` with the parameters given (not None) replaced: CLI options over the rig file."""
    given = {k: v for k, v in overrides.items() if v is not None}
    unknown = set(given) - set(KEY_BY_NAME)
    if unknown:
        raise KeyError(f"not error-model parameters: {sorted(unknown)}")
    return ErrorModel(**{**{f.name: getattr(model, f.name) for f in fields(ErrorModel)}, **given})


