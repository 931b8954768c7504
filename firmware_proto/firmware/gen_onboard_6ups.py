"""The 6-UPS's part of rig_config.h (gen_rig_config.py): the constants of estimators_6ups.c, the
on-board form of the host's chain for the kind (hil.core.estimation: observe.ujoint_angles /
ujoint_rates, platform_tilt / platform_rates, one filter per angle column, the kind's
forward_orientation over the configuration's fullest leg set, forward_nr on the six lengths).

Everything comes from the rig (geometry, U-joint frames through observe.ujoint_frame, IMU
mounting and scales, actuator range) and the estimator configuration of the rig's kind
(EstimatorConfig.for_rig): one source of truth, nothing typed in twice."""

from __future__ import annotations

import inspect
import math

import numpy as np

from gen_common import FLOAT_NR_TOL_MM, column_filters, signed_axes, snap
from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.observe import MIN_SINE, ujoint_frame, up_sign

N_LEGS = 6
POSE = ("x", "y", "z", "roll", "pitch", "yaw")


def serves(mech) -> bool:
    """Whether estimators_6ups.c computes this mechanism's on-board work: it is written for what
    the kind declares through the interface (six prismatic legs on U joints, each observed as
    (u1, u2), a platform observed as roll and pitch, the pose x, y, z, roll, pitch, yaw and an
    orientation-based direct kinematics), not for a kind's name."""
    legs = [b for b in mech.bodies if b.role == "leg"]
    platforms = [b for b in mech.bodies if b.role == "platform"]
    return (len(legs) == N_LEGS and all(b.angles == ("u1", "u2") for b in legs)
            and len(platforms) == 1 and platforms[0].angles == ("roll", "pitch")
            and len(mech.actuators) == N_LEGS and all(a.kind == "prismatic" for a in mech.actuators)
            and tuple(c.name for c in mech.pose_coordinates) == POSE
            and "forward_orientation" in getattr(mech, "capabilities", ()) and hasattr(mech, "u_axes"))


def lines(rig, f32, array) -> list[str]:
    """The #defines of the 6-UPS's on-board estimators; f32 / array format C literals."""
    mech = rig.mechanism
    config = EstimatorConfig.for_rig(rig).bound(rig)
    legs = [b for b in mech.bodies if b.role == "leg"]
    bodies = list(mech.bodies)
    body_imu = [rig.imu_index(b.name) for b in bodies]
    imus = [rig.imus[i] for i in body_imu]
    up = -np.asarray(rig.gravity_base, dtype=float)
    up = up / np.linalg.norm(up)
    accel_axes, gyro_axes, leg_obs, frames = [], [], [], []
    for b, imu in zip(legs, imus):
        U, L = ujoint_frame(mech, b.leg)
        M = L @ imu.R_body_sensor  # observe._cross_frame: the reading in the U joint's cross frame
        accel_axes.append(signed_axes(M, f"{rig.source_path}: IMU {imu.name}"))
        gyro_axes.append(accel_axes[-1])
        up_u = snap(U.T @ up)
        rho = math.hypot(up_u[1], up_u[2])
        if rho < MIN_SINE:
            raise SystemExit(f"{rig.source_path}: leg {b.name}: a vertical U-joint axis leaves u1 unobservable")
        beta = math.atan2(up_u[2], up_u[1])
        side = -1.0 if up_u[2] >= 0.0 else 1.0  # observe.ujoint_angles: the half-turn holding u1 = 0
        leg_obs.append(up_u + snap([1.0 / rho]) + [beta] + snap([math.cos(beta), math.sin(beta)]) + [side])
        frames.append(snap(U @ L))  # R0_k = U L, the kind's zero leg frame, row-major
    plat_imu = imus[len(legs)]
    sign = up_sign(rig.gravity_base)
    accel_axes.append([(a, s * int(sign)) for a, s in signed_axes(plat_imu.R_body_sensor, f"{rig.source_path}: IMU {plat_imu.name}")])
    gyro_axes.append(signed_axes(plat_imu.R_body_sensor, f"{rig.source_path}: IMU {plat_imu.name}"))
    # per angle column, its body's gains (the host filters every column with its body's)
    col_body = [j for j, b in enumerate(bodies) for _ in b.angles]
    min_counts2 = [(config.accel_min_g / (imu.accel_lsb_mps2 / 9.80665)) ** 2 for imu in imus]
    pose_legs = max(config.lls_leg_sets, key=len)  # the fusion over the most legs (eqs. 21-22)
    mask = sum(1 << (k - 1) for k in pose_legs)
    params = inspect.signature(mech.forward_orientation).parameters
    guess = config.initial_guess_pose(mech)
    names = [c.name for c in mech.pose_coordinates]
    p = np.asarray(mech.platform_joints_mm, dtype=float)
    char_mm = float(np.sqrt(np.mean(np.sum(p * p, axis=1))))  # the kind's length scale of the Newton system
    limits = rig.length_limits_mm()
    return [
        "/* the 6-UPS's on-board estimators (Table 2 rows 5-7): estimators_6ups.c, behind onboard.h */",
        "#define RIG_ONBOARD_ESTIMATORS 1",
        "#define RIG_ONBOARD_KIND_6UPS 1",
        f"#define RIG_ONBOARD_ANGLE_COUNT {len(col_body)}u /* (u1, u2) per leg, then the platform's roll, pitch */",
        f"#define RIG_ONBOARD_POSE_COUNT {len(names)}u /* {', '.join(c.edge_name for c in mech.pose_coordinates)} */",
        "",
        "/* Bodies leg1..leg6, platform: the index (AD0 line) of each body's IMU; per body x, y, z the",
        " * (sensor axis, sign) of L R_body_sensor for a leg (observe.ujoint_angles' cross frame) or of",
        " * R_body_sensor for the platform, its accelerometer's also times the up sign of the base z",
        " * axis (observe.platform_tilt); the gyro LSB; the accel_min_g threshold in counts squared. */",
        f"#define RIG_UPS_BODY_IMU {array(body_imu, lambda v: f'{int(v)}u')}",
        f"#define RIG_UPS_ACCEL_AXES {array(accel_axes, lambda v: str(int(v)))}",
        f"#define RIG_UPS_GYRO_AXES {array(gyro_axes, lambda v: str(int(v)))}",
        f"#define RIG_UPS_GYRO_LSB_DPS {array([imu.gyro_lsb_dps for imu in imus])}",
        f"#define RIG_UPS_ACCEL_MIN_COUNTS2 {array(min_counts2)}",
        "/* Per leg: up in its U-joint frame (U^T up, x y z), 1 / rho with rho = |(up_y, up_z)|, beta = atan2(up_z, up_y),",
        " * cos beta, sin beta and the side (-1 or +1) of the half-turn holding u1 = 0 (observe.ujoint_angles) */",
        f"#define RIG_UPS_LEG_OBSERVATION {array(leg_obs)}",
        "/* Per leg its zero frame R0_k (row-major; leg direction R0_k (cos u1 cos u2, sin u1 cos u2, -sin u2)),",
        " * base joint b_k and platform joint p_k, mm */",
        f"#define RIG_UPS_LEG_FRAMES {array(frames)}",
        f"#define RIG_UPS_BASE_JOINTS_MM {array(np.asarray(mech.base_joints_mm).tolist())}",
        f"#define RIG_UPS_PLATFORM_JOINTS_MM {array(p.tolist())}",
        "/* the actuators' range per leg, squared (low^2, high^2), mm^2 */",
        f"#define RIG_UPS_LENGTH_LIMITS_MM2 {array((np.asarray(limits, dtype=float) ** 2).tolist())}",
        "",
        *column_filters(config, col_body),
        "",
        f"/* Orientation-based pose over legs {list(pose_legs)} (bit k-1 = leg k), the kind's forward_orientation:",
        " * branches within ambiguity_mm per leg are told apart by the yaw warm start */",
        f"#define RIG_UPS_POSE_LEG_MASK 0x{mask:02X}u",
        f"#define RIG_UPS_POSE_LEG_COUNT {len(pose_legs)}u",
        f"#define RIG_UPS_AMBIGUITY_MM {f32(params['ambiguity_mm'].default)}",
        f"#define RIG_UPS_YAW_GUESS_RAD {f32(guess[names.index('yaw')])}",
        "",
        "/* Newton-Raphson on the six lengths: initial guess (x, y, z mm, roll, pitch, yaw rad), fixed",
        " * iterations per sample (the first sample's from the initial guess), warm start kept while the",
        " * result's length error is below the reuse limit; length scale of the angular columns */",
        f"#define RIG_NR_INITIAL_GUESS {array([float(v) for v in guess])}",
        f"#define RIG_NR_ITERATIONS {int(config.nr_iterations)}u",
        f"#define RIG_NR_INITIAL_ITERATIONS {int(config.nr_initial_iterations)}u",
        f"#define RIG_NR_TOL_MM {f32(max(config.nr_tol_mm, FLOAT_NR_TOL_MM))}",
        f"#define RIG_NR_REUSE_LIMIT_MM {f32(config.nr_reuse_limit_mm)}",
        f"#define RIG_UPS_CHAR_MM {f32(char_mm)}",
        "",
    ]
