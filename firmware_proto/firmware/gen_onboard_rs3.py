"""The 3-RPS's and 3-RRS's part of rig_config.h (gen_rig_config.py): the constants of
estimators_rs3.c, the on-board form of the host's chain for the generalised scheme of
dynamics-3rps-3rrs (hil.core.estimation: observe.hinge_angle / hinge_rate for each leg body with
an IMU, platform_tilt / platform_rates, one filter per angle column, the kind's
forward_orientation over the configuration's fullest leg set, forward_nr in the leg angles).

Everything comes from the rig (geometry through the kind's hinge frames, IMU mounting and
scales, actuator range) and the estimator configuration of the rig's kind
(EstimatorConfig.for_rig): one source of truth, nothing typed in twice. The two kinds share the
on-board maths except the orientation-based height: a prismatic leg's angle gives its line
(least squares over the legs), a rotary knee's crank angle gives the knee, and the coupler's
length the height (the kind's forward_orientation, hil/core/kinematics/rrs3.py)."""

from __future__ import annotations

import math

import numpy as np

from gen_common import FLOAT_NR_TOL_MM, column_filters, signed_axes
from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.observe import MIN_SINE, up_sign

N_LEGS = 3
POSE = ("x", "y", "z", "roll", "pitch", "yaw")


def serves(mech) -> bool:
    """Whether estimators_rs3.c computes this mechanism's on-board work: written for what the
    generalised scheme declares through the interface (three legs whose bodies each turn about a
    base revolute axis, observed as one angle through the kind's `hinge_frame`, a platform
    observed as roll and pitch, the pose x, y, z, roll, pitch, yaw with the dependent ones
    completed by `complete_pose`, an orientation-based direct kinematics), not for a kind's
    name; the actuators all prismatic (the leg lengths) or all rotary (knees, eq. 1)."""
    legs = [b for b in mech.bodies if b.role == "leg"]
    platforms = [b for b in mech.bodies if b.role == "platform"]
    kinds = {a.kind for a in mech.actuators}
    return (len(mech.actuators) == N_LEGS and kinds in ({"prismatic"}, {"rotary"})
            and legs and all(b.angles == ("theta",) for b in legs) and {b.leg for b in legs} == set(range(N_LEGS))
            and len(platforms) == 1 and platforms[0].angles == ("roll", "pitch") and mech.bodies[-1] is platforms[0]
            and tuple(c.name for c in mech.pose_coordinates) == POSE
            and "forward_orientation" in getattr(mech, "capabilities", ())
            and all(hasattr(mech, n) for n in ("hinge_frame", "complete_pose", "leg_angles", "body_legs")))


def _first_leg_body(mech, leg: int) -> int:
    """The body whose angle is leg `leg`'s θ in the orientation DK: the first leg body on it (a
    3-RPS's leg, a 3-RRS's crank; the kinds' forward_orientation read those columns)."""
    return next(j for j, b in enumerate(mech.bodies) if b.role == "leg" and b.leg == leg)


def lines(rig, f32, array) -> list[str]:
    """The #defines of the generalised scheme's on-board estimators; f32 / array format C literals.
    A rig without an IMU on every body the orientation-based pose needs gets none (rows 5-7 are
    then refused by its firmware, as for a kind without on-board estimators)."""
    mech = rig.mechanism
    config = EstimatorConfig.for_rig(rig).bound(rig)
    where = str(rig.source_path)
    bodies = list(mech.bodies)
    carried = {imu.body for imu in rig.imus}
    hinge = [_first_leg_body(mech, k) for k in range(N_LEGS)]
    plat_j = len(bodies) - 1
    missing = [bodies[j].name for j in hinge + [plat_j] if bodies[j].name not in carried]
    if missing:
        # the host's chain refuses such a rig too (chain._layout); its firmware still serves rows 1-4
        return [f"/* {mech.kind}: no IMU on {', '.join(missing)}, which the orientation-based pose needs: no on-board",
                " * estimators (Table 2 rows 5-7 are refused) */", "#define RIG_ONBOARD_ESTIMATORS 0", ""]
    # angle columns: one per leg body (a body without an IMU, which the kind does not need,
    # stays NaN as on the host), then roll, pitch
    col_body = [j for j, b in enumerate(bodies) for _ in b.angles]
    leg_col = [col_body.index(j) for j in hinge]
    plat_col = col_body.index(plat_j)
    up = -np.asarray(rig.gravity_base, dtype=float)
    sensed = hinge + [plat_j]
    imus = [rig.imus[rig.imu_index(bodies[j].name)] for j in sensed]
    body_imu = [rig.imu_index(bodies[j].name) for j in sensed]
    axes, up_angle = [], []
    for j, imu in zip(hinge, imus):
        F = np.asarray(mech.hinge_frame(j), dtype=float)
        u = F.T @ up  # observe.hinge_angle: up in the hinge's own frame
        if math.hypot(u[0], u[1]) < MIN_SINE * float(np.linalg.norm(u)):
            raise SystemExit(f"{where}: body {bodies[j].name}: a vertical hinge axis leaves its angle unobservable")
        axes.append(signed_axes(imu.R_body_sensor, f"{where}: IMU {imu.name}"))
        up_angle.append(math.atan2(u[1], u[0]))
    plat_imu = imus[-1]
    sign = int(up_sign(rig.gravity_base))
    plat_axes = signed_axes(plat_imu.R_body_sensor, f"{where}: IMU {plat_imu.name}")
    accel_axes = axes + [[(a, s * sign) for a, s in plat_axes]]  # platform_tilt reads m = f_b · up sign
    gyro_axes = axes + [plat_axes]
    min_counts2 = [(config.accel_min_g / (imu.accel_lsb_mps2 / 9.80665)) ** 2 for imu in imus]
    pose_legs = max(config.lls_leg_sets, key=len)  # the fusion over the most legs
    mask = sum(1 << (k - 1) for k in pose_legs)
    guess = np.asarray(config.initial_guess_pose(mech), dtype=float)
    theta0 = np.asarray(mech.leg_angles(guess), dtype=float)  # forward_nr starts from the guess's leg angles
    a = np.asarray(mech.base_joints_mm, dtype=float)
    p = np.asarray(mech.platform_joints_mm, dtype=float)
    # each leg's hinge frame [e_z, e_k, t_k]: its radial direction e_k and revolute axis t_k
    frames = [np.asarray(mech.hinge_frame(j), dtype=float) for j in hinge]
    e = np.array([F[:, 1] for F in frames])
    t = np.array([F[:, 2] for F in frames])
    if np.any(np.abs(t[:, 2]) > 1e-12) or np.any(np.abs(np.sum(t * a, axis=1)) > 1e-9 * (1 + np.abs(a).max())):
        raise SystemExit(f"{where}: the revolute axes are not tangential and horizontal: estimators_rs3.c's "
                         "complete_pose needs t_i . a_i = 0 and t_iz = 0")
    pairs = ((0, 1), (0, 2), (1, 2))
    d2 = [float(np.sum((p[i] - p[j]) ** 2)) for i, j in pairs]
    fx = (p[1] - p[0]) / np.linalg.norm(p[1] - p[0])
    fz = np.cross(p[1] - p[0], p[2] - p[0])
    fz /= np.linalg.norm(fz)
    frame_p = np.column_stack([fx, np.cross(fz, fx), fz])  # _rs3_forward._triangle_frame of the platform joints
    rotary = all(act.kind == "rotary" for act in mech.actuators)
    out = [
        "/* the generalised 3-RPS / 3-RRS scheme's on-board estimators (Table 2 rows 5-7): estimators_rs3.c,",
        " * behind onboard.h */",
        "#define RIG_ONBOARD_ESTIMATORS 1",
        "#define RIG_ONBOARD_KIND_RS3 1",
        f"#define RIG_ONBOARD_ANGLE_COUNT {len(col_body)}u /* {', '.join(b.name for b in bodies[:-1])}, roll, pitch */",
        f"#define RIG_ONBOARD_POSE_COUNT {len(POSE)}u /* {', '.join(c.edge_name for c in mech.pose_coordinates)} */",
        "",
        "/* Sensed bodies (each leg's hinged body, then the platform): the index (AD0 line) of its IMU, its angle",
        " * column; per body x, y, z the (sensor axis, sign) of R_body_sensor (the platform's accelerometer's",
        " * also times the up sign of the base z axis, observe.platform_tilt); the gyro LSB; the",
        " * accel_min_g threshold in counts squared; per leg the cosine and sine of the angle of up in its",
        " * hinge frame, atan2(up_y, up_x) (observe.hinge_angle: theta = that - atan2(f_y, f_x)) */",
        f"#define RIG_RS3_BODY_IMU {array(body_imu, lambda v: f'{int(v)}u')}",
        f"#define RIG_RS3_BODY_COLUMN {array(leg_col + [plat_col], lambda v: f'{int(v)}u')}",
        f"#define RIG_RS3_ACCEL_AXES {array(accel_axes, lambda v: str(int(v)))}",
        f"#define RIG_RS3_GYRO_AXES {array(gyro_axes, lambda v: str(int(v)))}",
        f"#define RIG_RS3_GYRO_LSB_DPS {array([imu.gyro_lsb_dps for imu in imus])}",
        f"#define RIG_RS3_ACCEL_MIN_COUNTS2 {array(min_counts2)}",
        f"#define RIG_RS3_UP_COS {array([math.cos(v) for v in up_angle])}",
        f"#define RIG_RS3_UP_SIN {array([math.sin(v) for v in up_angle])}",
        "",
        *column_filters(config, col_body),
        "",
        "/* Geometry (mm): base joints a_i, radial directions e_i, revolute axes t_i, platform joints p_i",
        " * (platform frame), |p_i - p_j|^2 and |p_i - p_j| of the pairs (1,2), (1,3), (2,3), the platform joints' triangle",
        " * frame F_p (row-major, columns x, y, z) and centroid */",
        f"#define RIG_RS3_BASE_JOINTS_MM {array(a.tolist())}",
        f"#define RIG_RS3_RADIAL {array(e.tolist())}",
        f"#define RIG_RS3_AXES {array(t.tolist())}",
        f"#define RIG_RS3_PLATFORM_JOINTS_MM {array(p.tolist())}",
        f"#define RIG_RS3_PAIR_D2_MM2 {array(d2)}",
        f"#define RIG_RS3_PAIR_D_MM {array([math.sqrt(v) for v in d2])}",
        f"#define RIG_RS3_PLATFORM_FRAME {array(frame_p.tolist())}",
        f"#define RIG_RS3_PLATFORM_CENTRE_MM {array(p.mean(axis=0).tolist())}",
    ]
    if rotary:
        m, n = float(mech.link1_length_mm), float(mech.link2_length_mm)
        out += [
            "/* Rotary knees (eqs. 1 and 8): crank M and coupler N, mm; the orientation-based height from",
            " * the crank angles' knees and |B_i - K_i| = N */",
            "#define RIG_RS3_KNEES 1",
            f"#define RIG_RS3_CRANK_MM {f32(m)}",
            f"#define RIG_RS3_COUPLER_MM {f32(n)}",
        ]
    out += [
        "",
        f"/* Orientation-based pose over legs {list(pose_legs)} (bit k-1 = leg k), the kind's forward_orientation */",
        f"#define RIG_RS3_POSE_LEG_MASK 0x{mask:02X}u",
        "",
        "/* Newton-Raphson in the leg angles on the three platform-side distances (eq. 4): the initial",
        " * guess's leg angles (rad), fixed iterations per sample (the first sample's from the initial",
        " * guess), warm start kept while the result's distance error is below the reuse limit */",
        f"#define RIG_RS3_NR_INITIAL_THETA {array(theta0.tolist())}",
        f"#define RIG_NR_ITERATIONS {int(config.nr_iterations)}u",
        f"#define RIG_NR_INITIAL_ITERATIONS {int(config.nr_initial_iterations)}u",
        f"#define RIG_NR_TOL_MM {f32(max(config.nr_tol_mm, FLOAT_NR_TOL_MM))}",
        f"#define RIG_NR_REUSE_LIMIT_MM {f32(config.nr_reuse_limit_mm)}",
        "",
    ]
    return out
