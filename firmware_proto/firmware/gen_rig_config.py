"""Generates rig_config.h, the firmware's compiled-in constants, from the project's single
sources: the rig file (hil.core.rig: geometry, IMU mounting and scales, actuator strokes and
speeds), the estimator configuration (hil.core.estimation.config: filter gains, LLS leg set,
Newton-Raphson settings) and the on-device length controller's parameters
(hil.devices.emulator.plant.ActuatorParams, which the emulator's plant runs too).

    python firmware_proto/firmware/gen_rig_config.py            # rewrite rig_config.h
    python firmware_proto/firmware/gen_rig_config.py --check    # exit 1 if it is stale
    python firmware_proto/firmware/gen_rig_config.py --rig stewart_6ups_bench \
        --out build/stewart_6ups_bench/rig_config.h             # another rig (make RIG=...)

The IMU and actuator counts (RIG_IMU_COUNT, RIG_ACTUATOR_COUNT) size the firmware's SAMPLE
(protocol 2.0). The on-board estimators of Table 2 rows 5-7 exist for the planar 3-RPR
(estimators.c, constants below), the 6-UPS (estimators_6ups.c, constants from
gen_onboard_6ups.py) and the 3-RPS / 3-RRS (estimators_rs3.c, constants from
gen_onboard_rs3.py); a loop file (the tripod gimbal) has row 7, its direct kinematics by the
loop-closure iteration (estimators_loops.c, constants from gen_onboard_loops.py); for a rig of
another kind RIG_ONBOARD_ESTIMATORS is 0 and those rows
are refused.

The committed header is the planar rig's; built with -DRIG_CONFIG='"path"' (the Makefile's
RIG=name) it includes that rig's generated header instead.

The header is committed (a fresh clone builds without Python); tests/firmware checks it
against this generator.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent))

from hil.devices.emulator.plant import ActuatorParams  # noqa: E402
from hil.core.estimation.config import BODIES, EstimatorConfig  # noqa: E402
from hil.core.kinematics import DEFAULT_KIND  # noqa: E402
from hil.errors import HilError  # noqa: E402
from hil.core.rig import resolve_rig  # noqa: E402
import gen_onboard_6ups  # noqa: E402
import gen_onboard_loops  # noqa: E402
import gen_onboard_rs3  # noqa: E402

DEFAULT_RIG = "planar_3rpr_paper"
HEADER = HERE / "rig_config.h"
# float32 resolves lengths near 250 mm to ~2e-5 mm and |d_k| to ~1e-4 mm, so the on-board
# Newton-Raphson cannot meet the host's 1e-6 mm; it stops at this tolerance instead.
FLOAT_NR_TOL_MM = 1e-3
ACCEL_FS_SEL = {2: 0, 4: 1, 8: 2, 16: 3}  # MPU-9250 ACCEL_CONFIG[4:3], by range in g
GYRO_FS_SEL = {250: 0, 500: 1, 1000: 2, 2000: 3}  # GYRO_CONFIG[4:3], by range in deg/s


def f32(value: float) -> str:
    text = f"{float(value):.9g}"
    if not any(ch in text for ch in ".en"):
        text += ".0"  # a C float literal needs a point or an exponent
    return text + "f"


def array(values, fmt=f32) -> str:
    return "{ " + ", ".join(array(v, fmt) if isinstance(v, (list, tuple)) else fmt(v) for v in values) + " }"


def signed_axes(R) -> list[tuple[int, int]]:
    """Per body axis (row of R_body_sensor): (sensor axis index, sign). The rig's axis
    mappings make R a signed permutation, so f_b = R f_s picks and negates components;
    that is exactly what the host's products with 0 and ±1 compute, without the float
    multiplications (about 140 cycles each on the AVR)."""
    out = []
    for row in R:
        nonzero = [(i, v) for i, v in enumerate(row) if v != 0]
        if len(nonzero) != 1 or abs(nonzero[0][1]) != 1:
            raise SystemExit(f"R_body_sensor row {list(row)} is not a signed axis: the firmware needs axis mappings")
        out.append((nonzero[0][0], int(nonzero[0][1])))
    return out


ADC_BITS = 10  # the ATmega2560's converter
# AVR121 oversampling: 4^n conversions per reading for n extra bits; at 104 us a conversion, 2 bits
# (16 conversions) already make a round of six potentiometers 10 ms long
MAX_OVERSAMPLE_BITS = 2
MAX_IMUS = 8  # SAMPLE's n_imu maximum (messages.toml); 8 AD0 lines on PORTA
MAX_MOTOR_CHANNELS = 6  # Timer4 OC4A-C and Timer3 OC3A-C (board_pins.h)


def _check_counts(rig) -> None:
    if not 1 <= len(rig.imus) <= MAX_IMUS:
        raise SystemExit(f"{rig.source_path}: {len(rig.imus)} IMUs; the firmware reads 1 to {MAX_IMUS} (AD0 lines PA0-PA7)")
    if not 1 <= len(rig.actuators) <= MAX_MOTOR_CHANNELS:
        raise SystemExit(f"{rig.source_path}: {len(rig.actuators)} actuators; the board drives 1 to "
                         f"{MAX_MOTOR_CHANNELS} motor channels")
    for imu in rig.imus:
        if imu.accel_range_g not in ACCEL_FS_SEL or imu.gyro_range_dps not in GYRO_FS_SEL:
            raise SystemExit(f"{rig.source_path}: IMU {imu.name}: ranges ±{imu.accel_range_g} g / "
                             f"±{imu.gyro_range_dps} °/s are not MPU-9250 settings")
    bits = {a.adc_bits for a in rig.actuators}
    if len(bits) != 1 or not ADC_BITS <= next(iter(bits)) <= ADC_BITS + MAX_OVERSAMPLE_BITS:
        raise SystemExit(f"{rig.source_path}: adc_bits {sorted(bits)}: the firmware reads every potentiometer "
                         f"with one resolution, {ADC_BITS} bits (the Mega's ADC) or "
                         f"{ADC_BITS + 1}-{ADC_BITS + MAX_OVERSAMPLE_BITS} by oversampling")


def _head(rig, rig_name: str, redirect: bool) -> list[str]:
    lines = [
        "/* Rig constants compiled into the firmware.",
        f" * GENERATED by firmware_proto/firmware/gen_rig_config.py from rigs/{rig_name}.toml,",
        " * hil.core.estimation.config defaults and hil.devices.emulator.plant.ActuatorParams: do not edit. */",
    ]
    if redirect:
        lines += [
            "#ifdef RIG_CONFIG /* a build for another rig (make RIG=name): that rig's generated header */",
            "#include RIG_CONFIG",
            "#else",
        ]
    return lines + [
        "#ifndef RIG_CONFIG_H",
        "#define RIG_CONFIG_H",
        "",
        f'#define RIG_ID "{rig.rig_id}"',
        "",
        "/* The SAMPLE shape (protocol 2.0): IMUs by AD0 line / mux channel, actuators in rig order */",
        f"#define RIG_IMU_COUNT {len(rig.imus)}u",
        f"#define RIG_ACTUATOR_COUNT {len(rig.actuators)}u",
        f"#define RIG_IMU_ACCEL_FS_SEL {array([ACCEL_FS_SEL[int(i.accel_range_g)] for i in rig.imus], lambda v: f'{v}u')}",
        f"#define RIG_IMU_GYRO_FS_SEL {array([GYRO_FS_SEL[int(i.gyro_range_dps)] for i in rig.imus], lambda v: f'{v}u')}",
        "",
    ]


def _oversampling(rig) -> list[str]:
    """Rigs read above the ADC's 10 bits by oversampling and decimation (pots.c); a 10-bit rig's
    header has no such line, so its image stays the single-conversion one."""
    extra = rig.actuators[0].adc_bits - ADC_BITS
    if extra == 0:
        return []
    return [f"/* {ADC_BITS + extra}-bit potentiometer readings: {4**extra} conversions a reading, decimated"
            f" by {extra} bits (AVR121) */",
            f"#define RIG_POT_OVERSAMPLE_BITS {extra}u"]


def _actuators(rig, control: ActuatorParams) -> list[str]:
    acts = rig.actuators
    gain_q16 = round(127.0 / (control.full_speed_error_mm * 1000.0) * 65536.0)
    return _oversampling(rig) + [
        "/* Actuators: stroke, potentiometer scale (length = min + raw * mm_per_count) */",
        f"#define RIG_ACTUATOR_MIN_LENGTH_UM {array([round(a.min_length_mm * 1000) for a in acts], lambda v: f'{v}L')}",
        f"#define RIG_ACTUATOR_STROKE_UM {array([round(a.stroke_mm * 1000) for a in acts], lambda v: f'{v}L')}",
        f"#define RIG_ACTUATOR_MIN_LENGTH_MM {array([a.min_length_mm for a in acts])}",
        f"#define RIG_ACTUATOR_MM_PER_COUNT {array([a.stroke_mm / (2**a.adc_bits - 1) for a in acts])}",
        f"#define RIG_ACTUATOR_UM_PER_COUNT_Q8 {array([round(a.stroke_mm * 1000 / (2**a.adc_bits - 1) * 256) for a in acts], lambda v: f'{v}L')}",
        "/* Speed limit: drive d commands d / 127 * max_speed_mm_s (the plant's actuator model), so",
        " * the cap 127 * limit / max_speed keeps every leg within max_speed_mm_s; the rig file's",
        " * max_speed_mm_s is the limit. */",
        f"#define RIG_ACTUATOR_MAX_SPEED_MM_S {array([a.max_speed_mm_s for a in acts])}",
        f"#define RIG_ACTUATOR_DRIVE_CAP {array([min(127, math.floor(127 * a.max_speed_mm_s / a.max_speed_mm_s)) for a in acts], lambda v: f'{v}u')}",
        "",
        "/* Length controller: drive = round(127 * error / full-drive error), deadband */",
        f"#define RIG_CONTROL_DEADBAND_UM {round(control.deadband_mm * 1000)}L",
        f"#define RIG_CONTROL_FULL_DRIVE_ERROR_UM {round(control.full_speed_error_mm * 1000)}L",
        f"#define RIG_CONTROL_GAIN_Q16 {gain_q16}L",
        "",
    ]


def _planar_estimators(rig, config: EstimatorConfig) -> list[str]:
    """The planar 3-RPR's on-board estimators (Table 2 rows 5-7)."""
    geom = rig.mechanism
    body_imu = [rig.imu_index(b) for b in BODIES]
    imus = [rig.imus[i] for i in body_imu]
    legs = config.lls_leg_sets[0]
    leg_mask = sum(1 << (k - 1) for k in legs)
    gx, gy, gg = config.nr_initial_guess
    return [
        "/* the planar 3-RPR's on-board estimators (Table 2 rows 5-7): estimators.c, behind onboard.h */",
        "#define RIG_ONBOARD_ESTIMATORS 1",
        "#define RIG_ONBOARD_KIND_3RPR 1",
        f"#define RIG_ONBOARD_ANGLE_COUNT {len(BODIES)}u",
        f"#define RIG_ONBOARD_POSE_COUNT {len(rig.mechanism.pose_coordinates)}u",
        "",
        "/* Table 1: 1p_1J_k,1 and 2p_2J_k,2, mm */",
        f"#define RIG_BASE_JOINTS_MM {array(geom.base_joints_mm.tolist())}",
        f"#define RIG_PLATFORM_JOINTS_MM {array(geom.platform_joints_mm.tolist())}",
        "",
        "/* IMUs: index (AD0 line / mux channel) of the IMU on leg1, leg2, leg3, platform, and",
        " * per body its R_body_sensor as (sensor axis, sign) for body x, y, z, its gyro LSB;",
        " * up = -g_base in {1}. */",
        f"#define RIG_BODY_IMU {array(body_imu, lambda v: f'{int(v)}u')}",
        f"#define RIG_BODY_AXES {array([signed_axes(imu.R_body_sensor.tolist()) for imu in imus], lambda v: str(int(v)))}",
        f"#define RIG_BODY_GYRO_LSB_DPS {array([imu.gyro_lsb_dps for imu in imus])}",
        f"#define RIG_UP_ANGLE_RAD {f32(rig.up_angle_rad)}",
        "",
        "/* Orientation filters per body, eqs. (4)-(6) and (23) */",
        f"#define RIG_COMPLEMENTARY_TAU {array(config.tau)}",
        f"#define RIG_KALMAN_Q_ANGLE {array([q[0] for q in config.kalman_q])}",
        f"#define RIG_KALMAN_Q_BIAS {array([q[1] for q in config.kalman_q])}",
        f"#define RIG_KALMAN_R {array(config.kalman_r)}",
        f"#define RIG_KALMAN_P0_ANGLE {f32(config.kalman_p0[0])}",
        f"#define RIG_KALMAN_P0_BIAS {f32(config.kalman_p0[1])}",
        "/* sample spacing used as dt is clamped to this, as the host's pipeline does */",
        f"#define RIG_MAX_DT_S {f32(config.max_dt_s)}",
        "",
        f"/* LLS leg set {list(legs)} (bit k-1 = leg k), eqs. (7)-(22) */",
        f"#define RIG_LLS_LEG_MASK 0x{leg_mask:02X}u",
        f"#define RIG_LLS_COND_LIMIT {f32(config.lls_cond_limit)}",
        "",
        "/* Newton-Raphson, eq. (24) initial guess (x_mm, y_mm, gamma_rad) */",
        f"#define RIG_NR_INITIAL_GUESS {array([gx, gy, math.radians(gg)])}",
        f"#define RIG_NR_ITERATIONS {int(config.nr_iterations)}u",
        f"#define RIG_NR_INITIAL_ITERATIONS {int(config.nr_initial_iterations)}u",
        f"#define RIG_NR_TOL_MM {f32(max(config.nr_tol_mm, FLOAT_NR_TOL_MM))}",
        f"#define RIG_NR_REUSE_LIMIT_MM {f32(config.nr_reuse_limit_mm)}",
        f"#define RIG_NR_SINGULAR_LIMIT {f32(geom.nr_singular_limit)}",
        "",
    ]


def render(rig, config: EstimatorConfig, control: ActuatorParams, rig_name: str, redirect: bool = False) -> str:
    """rig_config.h for `rig`: the counts, IMU scales, actuators and controller of every rig,
    and the on-board estimator constants of the planar 3-RPR, the 6-UPS or the 3-RPS / 3-RRS (other kinds have
    none: rows 5-7 are then refused). `redirect`: the committed header, which a build for another rig
    (-DRIG_CONFIG) replaces by that rig's."""
    _check_counts(rig)
    if rig.mechanism.kind == DEFAULT_KIND:  # the paper's bench: estimators.c
        estimators = _planar_estimators(rig, config)
    elif gen_onboard_6ups.serves(rig.mechanism):  # estimators_6ups.c, with the kind's own defaults
        estimators = gen_onboard_6ups.lines(rig, f32, array)
    elif gen_onboard_rs3.serves(rig.mechanism):  # estimators_rs3.c, the generalised 3-RPS / 3-RRS scheme
        estimators = gen_onboard_rs3.lines(rig, f32, array)
    elif gen_onboard_loops.serves(rig.mechanism):  # estimators_loops.c: a loop file's direct kinematics, row 7
        estimators = gen_onboard_loops.lines(rig, f32, array)
    else:
        estimators = [f"/* {rig.mechanism.kind}: no on-board estimators (Table 2 rows 5-7 are refused) */",
                      "#define RIG_ONBOARD_ESTIMATORS 0", ""]
    lines = _head(rig, rig_name, redirect) + estimators + _actuators(rig, control)
    lines += ["#endif"] + (["#endif"] if redirect else []) + [""]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rig", default=DEFAULT_RIG, help=f"rig name in rigs/ (default {DEFAULT_RIG})")
    parser.add_argument("--check", action="store_true", help="only compare with the committed header")
    parser.add_argument("--out", type=Path, default=HEADER)
    args = parser.parse_args(argv)
    # the committed header (the default rig's) redirects to another rig's when RIG_CONFIG is set
    redirect = args.out.resolve() == HEADER
    try:
        rig = resolve_rig(args.rig)
    except HilError as exc:  # a missing or malformed rig file: one line, as the hil CLI prints it
        raise SystemExit(f"gen_rig_config: error: {exc}") from None
    text = render(rig, EstimatorConfig(), ActuatorParams(), args.rig, redirect)
    if args.check:
        current = args.out.read_text() if args.out.exists() else ""
        if current != text:
            print(f"{args.out} is stale: run python {Path(__file__).relative_to(HERE.parent.parent)}", file=sys.stderr)
            return 1
        return 0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
