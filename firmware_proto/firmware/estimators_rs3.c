#include "estimators_rs3.h"

#include <math.h>
#include <stddef.h>

#include "filters.h"
#include "onboard.h"
#include "rig_config.h"
#include "ups_angle.h"
#include "ups_math.h"

#if defined(RIG_ONBOARD_KIND_RS3)

/* Every float operation is a library call on the AVR, so unrolling the three-leg loops (what
 * -O2 does with their constant trip counts) buys little speed for kilobytes of flash: this
 * module is optimised for size. */
#pragma GCC optimize("Os")

#if RIG_ONBOARD_POSE_COUNT != RS3_POSE_COUNT || RIG_ACTUATOR_COUNT != RS3_LEG_COUNT
#error "rig_config.h does not describe the generalised 3-RPS / 3-RRS scheme"
#endif

#define RAD_TO_DEG 57.29577951308232f
#define DEG_TO_RAD 0.017453292519943295f
/* The host's limits (tests/firmware checks them): observe.MIN_SINE; the Newton system's
 * singular determinant relative to its rows' norms and the orientation height's sum of squared
 * leg sines (_rs3_forward.py's _nr_angles and forward_orientation); complete_pose's null vector
 * scale. */
#define MIN_SINE 1e-6f
#define NR_SINGULAR_LIMIT 1e-12f
#define HEIGHT_SINE2_LIMIT 1e-8f
#define NULL_SCALE_LIMIT 1e-12f

static const uint8_t body_imu[RS3_SENSED_COUNT] = RIG_RS3_BODY_IMU;
static const uint8_t body_column[RS3_SENSED_COUNT] = RIG_RS3_BODY_COLUMN;
static const int8_t accel_axes[RS3_SENSED_COUNT][3][2] = RIG_RS3_ACCEL_AXES;
static const int8_t gyro_axes[RS3_SENSED_COUNT][3][2] = RIG_RS3_GYRO_AXES;
static const float gyro_lsb_dps[RS3_SENSED_COUNT] = RIG_RS3_GYRO_LSB_DPS;
static const float accel_min_counts2[RS3_SENSED_COUNT] = RIG_RS3_ACCEL_MIN_COUNTS2;
static const float up_cos[RS3_LEG_COUNT] = RIG_RS3_UP_COS;
static const float up_sin[RS3_LEG_COUNT] = RIG_RS3_UP_SIN;
static const float complementary_tau[ONBOARD_ANGLE_COUNT] = RIG_COMPLEMENTARY_TAU;
static const float kalman_q_angle[ONBOARD_ANGLE_COUNT] = RIG_KALMAN_Q_ANGLE;
static const float kalman_q_bias[ONBOARD_ANGLE_COUNT] = RIG_KALMAN_Q_BIAS;
static const float kalman_r[ONBOARD_ANGLE_COUNT] = RIG_KALMAN_R;
static const float base_mm[RS3_LEG_COUNT][3] = RIG_RS3_BASE_JOINTS_MM;
static const float radial[RS3_LEG_COUNT][3] = RIG_RS3_RADIAL;
static const float axis_t[RS3_LEG_COUNT][3] = RIG_RS3_AXES;
static const float plat_mm[RS3_LEG_COUNT][3] = RIG_RS3_PLATFORM_JOINTS_MM;
static const float pair_d2[3] = RIG_RS3_PAIR_D2_MM2;
static const float pair_d[3] = RIG_RS3_PAIR_D_MM;
static const float plat_frame[3][3] = RIG_RS3_PLATFORM_FRAME;
static const float plat_centre[3] = RIG_RS3_PLATFORM_CENTRE_MM;
static const uint8_t pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};

/* out = M raw for a signed axis permutation M ((axis, sign) per row) */
static void mapped(const int8_t axes[3][2], const int16_t raw[3], float out[3])
{
    for (uint8_t i = 0; i < 3u; i++) {
        float v = (float)raw[axes[i][0]];
        out[i] = axes[i][1] < 0 ? -v : v;
    }
}

bool rs3_hinge_angle(uint8_t leg, const int16_t accel_raw[3], float *theta_rad, float sc[2])
{
    float m[3];
    mapped(accel_axes[leg], accel_raw, m);
    float xy = m[0] * m[0] + m[1] * m[1];
    *theta_rad = sc[0] = sc[1] = NAN;
    if (!(xy + m[2] * m[2] >= accel_min_counts2[leg])) {
        return false; /* the host's accel_invalid: below accel_min_g */
    }
    if (xy > 0.0f) {
        /* eq. (3) in the hinge's plane: theta = atan2(up_y, up_x) - atan2(f_y, f_x), as the
         * angle of the unit vector (cos, sin)(up) conj((f_x, f_y) / |.|), whose entries the
         * pose takes as theta's cosine and sine */
        float inv = 1.0f / sqrtf(xy), ux = m[0] * inv, uy = m[1] * inv;
        sc[0] = up_sin[leg] * ux - up_cos[leg] * uy;
        sc[1] = up_cos[leg] * ux + up_sin[leg] * uy;
        *theta_rad = wrap_rad(ups_angle(sc[0], sc[1]));
    }
    return true;
}

/* observe.platform_tilt: (roll, pitch) and their sines and cosines sc = (sin r, cos r, sin p,
 * cos p); false below accel_min_g; roll NaN at gimbal lock */
static bool platform_tilt(const int16_t accel_raw[3], float angle_rad[2], float sc[4])
{
    const uint8_t j = RS3_SENSED_COUNT - 1u;
    float m[3];
    mapped(accel_axes[j], accel_raw, m);
    float yz2 = m[1] * m[1] + m[2] * m[2], n2 = m[0] * m[0] + yz2;
    angle_rad[0] = angle_rad[1] = NAN;
    sc[0] = sc[1] = sc[2] = sc[3] = NAN;
    if (!(n2 >= accel_min_counts2[j])) {
        return false;
    }
    float inv_norm = 1.0f / sqrtf(n2), yz = sqrtf(yz2);
    /* atan2(-m_x, |(m_y, m_z)|) and atan2(m_y, m_z) as the angles of unit vectors (ups_angle.h) */
    sc[2] = -m[0] * inv_norm;
    sc[3] = yz * inv_norm;
    angle_rad[1] = ups_angle(sc[2], sc[3]);
    if (sc[3] >= MIN_SINE) {
        float inv_yz = 1.0f / yz;
        sc[0] = m[1] * inv_yz;
        sc[1] = m[2] * inv_yz;
        angle_rad[0] = ups_angle(sc[0], sc[1]);
    }
    return true;
}

/* observe.platform_rates: roll' and pitch' (deg/s), the Euler rates of Rz(yaw) Ry(pitch) Rx(roll) */
static void platform_rates(const int16_t gyro_raw[3], const float sc[4], float rate_dps[2])
{
    const uint8_t j = RS3_SENSED_COUNT - 1u;
    float w[3];
    mapped(gyro_axes[j], gyro_raw, w);
    float lsb = gyro_lsb_dps[j];
    w[0] *= lsb;
    w[1] *= lsb;
    w[2] *= lsb;
    float sr = sc[0], cr = sc[1], sp = sc[2], cp = sc[3];
    float yaw_rate = (sr * w[1] + cr * w[2]) / cp;
    rate_dps[0] = w[0] + sp * yaw_rate;
    rate_dps[1] = cr * w[1] - sr * w[2];
}

/* --- the orientation-based pose --------------------------------------------------------------- */

static float det3(float a0, float a1, float a2, float b0, float b1, float b2, float c0, float c1, float c2)
{
    return a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0);
}

bool rs3_orientation_pose(const float theta[RS3_LEG_COUNT], float roll, float pitch, const float sc[][2],
                          uint8_t leg_mask, float pose[RS3_POSE_COUNT])
{
    if (roll != roll || pitch != pitch) {
        return false;
    }
    /* ThreeLegRS.complete_pose at z = 0: with q_k = Ry(pitch) Rx(roll) p_k, the constraints
     * t_k . (r0 + Rz(yaw) q_k - a_k) = 0 are t_kx x + t_ky y + A_k cos yaw + B_k sin yaw = 0
     * (t_k . a_k = 0 and t_kz = 0 for tangential axes): the 3x4 system's null vector by minors */
    float sr, cr, sp, cp;
    if (sc) {
        sr = sc[RS3_LEG_COUNT][0], cr = sc[RS3_LEG_COUNT][1], sp = sc[RS3_LEG_COUNT + 1u][0];
        cp = sc[RS3_LEG_COUNT + 1u][1];
    } else {
        sin_cos(roll, &sr, &cr);
        sin_cos(pitch, &sp, &cp);
    }
    float q[RS3_LEG_COUNT][3], n[RS3_LEG_COUNT][4];
    for (uint8_t k = 0; k < RS3_LEG_COUNT; k++) {
        const float *p = plat_mm[k];
        q[k][0] = cp * p[0] + sp * sr * p[1] + sp * cr * p[2];
        q[k][1] = cr * p[1] - sr * p[2];
        q[k][2] = -sp * p[0] + cp * sr * p[1] + cp * cr * p[2];
        const float *t = axis_t[k];
        n[k][0] = t[0];
        n[k][1] = t[1];
        n[k][2] = t[0] * q[k][0] + t[1] * q[k][1];
        n[k][3] = t[1] * q[k][0] - t[0] * q[k][1];
    }
    float v[4];
    for (uint8_t j = 0; j < 4u; j++) {
        float col[3][3];
        for (uint8_t k = 0; k < RS3_LEG_COUNT; k++) {
            for (uint8_t c = 0, o = 0; c < 4u; c++) {
                if (c != j) {
                    col[k][o++] = n[k][c];
                }
            }
        }
        float d = det3(col[0][0], col[0][1], col[0][2], col[1][0], col[1][1], col[1][2], col[2][0], col[2][1],
                       col[2][2]);
        v[j] = (j & 1u) ? -d : d;
    }
    float big = max_f(max_f(fabsf(v[0]), fabsf(v[1])), max_f(fabsf(v[2]), fabsf(v[3])));
    float scale = sqrtf(v[2] * v[2] + v[3] * v[3]);
    if (!(scale > NULL_SCALE_LIMIT * big)) {
        return false;
    }
    /* of the two solutions (yaw, yaw + pi) the one nearest yaw 0: cos yaw = v2 / scale >= 0 */
    float inv = (v[2] < 0.0f ? -1.0f : 1.0f) / scale;
    float x = v[0] * inv, y = v[1] * inv, cy = v[2] * inv, sy = v[3] * inv;
    float yaw = ups_angle(sy, cy); /* cos yaw >= 0: inside [-pi/2, pi/2] */
    /* the platform joints at z = 0, J_k = r0 + Rz(yaw) q_k; the height from the leg angles */
    float sum = 0.0f, weight = 0.0f;
    for (uint8_t k = 0; k < RS3_LEG_COUNT; k++) {
        if (!(leg_mask & (1u << k))) {
            continue;
        }
        float j0 = x + cy * q[k][0] - sy * q[k][1], j1 = y + sy * q[k][0] + cy * q[k][1], j2 = q[k][2];
        float s, c;
        if (sc) {
            s = sc[k][0], c = sc[k][1];
        } else {
            sin_cos(theta[k], &s, &c);
        }
#if defined(RIG_RS3_KNEES)
        /* rrs3.forward_orientation: the knee K_k = a_k + M (sin e_k + cos e_z) at the crank angle,
         * w = J_k - K_k, |w + z e_z| = N: the upper root z = -w_z + sqrt(N^2 - w_x^2 - w_y^2) */
        float w0 = j0 - base_mm[k][0] - RIG_RS3_CRANK_MM * s * radial[k][0];
        float w1 = j1 - base_mm[k][1] - RIG_RS3_CRANK_MM * s * radial[k][1];
        float w2 = j2 - base_mm[k][2] - RIG_RS3_CRANK_MM * c;
        float disc = RIG_RS3_COUPLER_MM * RIG_RS3_COUPLER_MM - w0 * w0 - w1 * w1;
        if (!(disc >= 0.0f)) {
            return false; /* the host's NaN residual: no height closes this leg */
        }
        sum += sqrtf(disc) - w2;
        weight += 1.0f;
#else
        /* _rs3_forward.forward_orientation: the joint's distance from leg k's line,
         * h c - (d_z + z) s with d = J_k - a_k, h = d . e_k, is linear in z: least squares */
        float d0 = j0 - base_mm[k][0], d1 = j1 - base_mm[k][1], d2 = j2 - base_mm[k][2];
        float h = d0 * radial[k][0] + d1 * radial[k][1] + d2 * radial[k][2];
        sum += (h * c - d2 * s) * s;
        weight += s * s;
#endif
    }
#if !defined(RIG_RS3_KNEES)
    if (!(weight > HEIGHT_SINE2_LIMIT)) {
        return false; /* every used leg vertical: z unobservable from angles */
    }
#endif
    float z = sum / weight;
    if (z != z || yaw != yaw || x != x || y != y) {
        return false;
    }
    pose[0] = x;
    pose[1] = y;
    pose[2] = z;
    pose[3] = roll;
    pose[4] = pitch;
    pose[5] = yaw;
    return true;
}

/* --- Newton-Raphson in the leg angles (_rs3_forward.DirectKinematicsRS._nr_angles) ------------ */

/* The pose of the platform whose joints are at B (_pose_of_joints): R = F_B F_p^T with F the
 * frame of a triangle (x along joint 1 -> 2, z its normal), t = centroid(B) - R centroid(p) */
static void pose_of_joints(const float B[RS3_LEG_COUNT][3], float pose[RS3_POSE_COUNT])
{
    float u[3], w[3], x[3], z[3], y[3];
    for (uint8_t i = 0; i < 3u; i++) {
        u[i] = B[1][i] - B[0][i];
        w[i] = B[2][i] - B[0][i];
    }
    float inv_u = 1.0f / sqrtf(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    z[0] = u[1] * w[2] - u[2] * w[1];
    z[1] = u[2] * w[0] - u[0] * w[2];
    z[2] = u[0] * w[1] - u[1] * w[0];
    float inv_z = 1.0f / sqrtf(z[0] * z[0] + z[1] * z[1] + z[2] * z[2]);
    for (uint8_t i = 0; i < 3u; i++) {
        x[i] = u[i] * inv_u;
        z[i] *= inv_z;
    }
    y[0] = z[1] * x[2] - z[2] * x[1];
    y[1] = z[2] * x[0] - z[0] * x[2];
    y[2] = z[0] * x[1] - z[1] * x[0];
    float R[3][3];
    for (uint8_t r = 0; r < 3u; r++) {
        for (uint8_t c = 0; c < 3u; c++) {
            R[r][c] = x[r] * plat_frame[c][0] + y[r] * plat_frame[c][1] + z[r] * plat_frame[c][2];
        }
        pose[r] = (B[0][r] + B[1][r] + B[2][r]) * (1.0f / 3.0f) -
                  (R[r][0] * plat_centre[0] + R[r][1] * plat_centre[1] + R[r][2] * plat_centre[2]);
    }
    /* interface.rpy_of_rotation */
    pose[4] = asinf(max_f(min_f(-R[2][0], 1.0f), -1.0f));
    pose[3] = atan2f(R[2][1], R[2][2]);
    pose[5] = atan2f(R[1][0], R[0][0]);
}

float rs3_nr_steps(const float length_mm[RS3_LEG_COUNT], float theta[RS3_LEG_COUNT], uint8_t iterations,
                   float pose[RS3_POSE_COUNT])
{
    for (uint8_t step = 0;; step++) {
        float ls[RS3_LEG_COUNT], lc[RS3_LEG_COUNT], B[RS3_LEG_COUNT][3], F[3], D[3][3];
        for (uint8_t k = 0; k < RS3_LEG_COUNT; k++) {
            float s, c;
            sin_cos(wrap_rad(theta[k]), &s, &c);
            ls[k] = length_mm[k] * s;
            lc[k] = length_mm[k] * c;
            B[k][0] = base_mm[k][0] + ls[k] * radial[k][0];
            B[k][1] = base_mm[k][1] + ls[k] * radial[k][1];
            B[k][2] = base_mm[k][2] + lc[k];
        }
        bool last = step >= iterations;
        float err = 0.0f;
        for (uint8_t m = 0; m < 3u; m++) {
            const uint8_t i = pairs[m][0], j = pairs[m][1];
            D[m][0] = B[i][0] - B[j][0];
            D[m][1] = B[i][1] - B[j][1];
            D[m][2] = B[i][2] - B[j][2];
            float dd = D[m][0] * D[m][0] + D[m][1] * D[m][1] + D[m][2] * D[m][2];
            F[m] = dd - pair_d2[m];
            /* the distance error in mm; the steps before the last (there is no early stop) only
             * need to know that it is finite, which F tells without the square roots */
            float e = last ? fabsf(sqrtf(dd) - pair_d[m]) : F[m] - F[m];
            if (!(e <= err)) {
                err = e; /* a NaN stays */
            }
        }
        if (last || err != err) {
            pose_of_joints(B, pose);
            return err;
        }
        /* rows: pair (1,2) -> (A, Bq, 0), (1,3) -> (C, 0, Dq), (2,3) -> (0, E, G), with
         * dB_k/dtheta_k = (L c e_kx, L c e_ky, -L s); solved by the adjugate */
        float dB[RS3_LEG_COUNT][3];
        for (uint8_t k = 0; k < RS3_LEG_COUNT; k++) {
            dB[k][0] = lc[k] * radial[k][0];
            dB[k][1] = lc[k] * radial[k][1];
            dB[k][2] = -ls[k];
        }
#define DOT3(u, v) ((u)[0] * (v)[0] + (u)[1] * (v)[1] + (u)[2] * (v)[2])
        float A = 2.0f * DOT3(D[0], dB[0]), Bq = -2.0f * DOT3(D[0], dB[1]);
        float C = 2.0f * DOT3(D[1], dB[0]), Dq = -2.0f * DOT3(D[1], dB[2]);
        float E = 2.0f * DOT3(D[2], dB[1]), G = -2.0f * DOT3(D[2], dB[2]);
#undef DOT3
        float det = -A * Dq * E - Bq * C * G;
        /* |det| > limit |(A, Bq)| |(C, Dq)| |(E, G)|, squared: no square roots (the squares of
         * mm^2-sized terms stay far inside float's range) */
        float scale2 = (A * A + Bq * Bq) * (C * C + Dq * Dq) * (E * E + G * G);
        if (!(det * det > NR_SINGULAR_LIMIT * NR_SINGULAR_LIMIT * scale2)) {
            return NAN;
        }
        float inv = 1.0f / det;
        theta[0] -= (-Dq * E * F[0] - Bq * G * F[1] + Bq * Dq * F[2]) * inv;
        theta[1] -= (-C * G * F[0] + A * G * F[1] - A * Dq * F[2]) * inv;
        theta[2] -= (C * E * F[0] - A * E * F[1] - Bq * C * F[2]) * inv;
    }
}

/* --- onboard.h ------------------------------------------------------------------------------- */

static orientation_filter_t filters[ONBOARD_ANGLE_COUNT];
static float nr_theta[RS3_LEG_COUNT];
static bool nr_cold;

void onboard_reset(void)
{
    static const float initial[RS3_LEG_COUNT] = RIG_RS3_NR_INITIAL_THETA;
    for (uint8_t i = 0; i < ONBOARD_ANGLE_COUNT; i++) {
        orientation_filter_reset(&filters[i]);
    }
    for (uint8_t k = 0; k < RS3_LEG_COUNT; k++) {
        nr_theta[k] = initial[k];
    }
    nr_cold = true;
}

static void pose_out(const float q[RS3_POSE_COUNT], float pose[ONBOARD_POSE_COUNT])
{
    for (uint8_t i = 0; i < 3u; i++) {
        pose[i] = q[i];
        pose[3u + i] = q[3u + i] * RAD_TO_DEG;
    }
}

void onboard_orientation(work_filter_t filter, bool with_pose, const int16_t *imu, float dt_s,
                         float angle_deg[ONBOARD_ANGLE_COUNT], float pose[ONBOARD_POSE_COUNT])
{
    float raw_rad[RS3_LEG_COUNT + 2u]; /* the raw angles as computed (no degree round trip) */
    float raw_sc[RS3_LEG_COUNT + 2u][2]; /* and their sines and cosines, which the pose needs */
    for (uint8_t j = 0; j < RS3_SENSED_COUNT; j++) {
        const int16_t *reg = &imu[6u * body_imu[j]];
        float acc[2] = {NAN, NAN}, rate[2] = {NAN, NAN}, sc[4];
        uint8_t n = 1u;
        if (j < RS3_LEG_COUNT) {
            bool valid = rs3_hinge_angle(j, reg, &acc[0], raw_sc[j]);
            if (valid && filter != WORK_FILTER_RAW) {
                /* observe.hinge_rate: the rate about the body's z axis */
                const int8_t *axis = gyro_axes[j][2];
                float w = (float)reg[3 + axis[0]] * gyro_lsb_dps[j];
                rate[0] = axis[1] < 0 ? -w : w;
            }
        } else {
            n = 2u;
            bool valid = platform_tilt(reg, acc, sc);
            if (valid && filter != WORK_FILTER_RAW) {
                platform_rates(reg + 3, sc, rate);
            }
            for (uint8_t i = 0; i < 4u; i++) {
                raw_sc[j + i / 2u][i % 2u] = sc[i];
            }
        }
        for (uint8_t i = 0; i < n; i++) {
            uint8_t col = (uint8_t)(body_column[j] + i);
            float a = acc[i] * RAD_TO_DEG;
            orientation_filter_t *f = &filters[col];
            raw_rad[j + i] = acc[i];
            if (filter == WORK_FILTER_RAW) {
                angle_deg[col] = a;
            } else if (a != a || rate[i] != rate[i]) {
                /* a sample the host flags is skipped: the state holds */
                angle_deg[col] = f->initialised ? filter_wrap_deg(f->angle_deg) : NAN;
            } else if (filter == WORK_FILTER_COMPLEMENTARY) {
                angle_deg[col] = filter_complementary(f, complementary_tau[col], a, rate[i], dt_s);
            } else {
                const kalman_gains_t gains = {kalman_q_angle[col], kalman_q_bias[col], kalman_r[col],
                                              RIG_KALMAN_P0_ANGLE, RIG_KALMAN_P0_BIAS};
                angle_deg[col] = filter_kalman(f, &gains, a, rate[i], dt_s);
            }
        }
    }
    if (!with_pose) {
        return;
    }
    if (filter != WORK_FILTER_RAW) {
        for (uint8_t j = 0; j < RS3_SENSED_COUNT; j++) {
            raw_rad[j] = angle_deg[body_column[j]] * DEG_TO_RAD;
        }
        raw_rad[RS3_SENSED_COUNT] = angle_deg[body_column[RS3_SENSED_COUNT - 1u] + 1u] * DEG_TO_RAD;
    }
    float q[RS3_POSE_COUNT];
    /* raw angles: their sines and cosines are the observation's; filtered ones need their own */
    if (rs3_orientation_pose(raw_rad, raw_rad[RS3_LEG_COUNT], raw_rad[RS3_LEG_COUNT + 1u],
                             filter == WORK_FILTER_RAW ? (const float(*)[2])raw_sc : NULL, RIG_RS3_POSE_LEG_MASK, q)) {
        pose_out(q, pose);
    }
}

void onboard_nr(const uint16_t *pot, float pose[ONBOARD_POSE_COUNT])
{
    static const float min_mm[RS3_LEG_COUNT] = RIG_ACTUATOR_MIN_LENGTH_MM;
    static const float mm_per_count[RS3_LEG_COUNT] = RIG_ACTUATOR_MM_PER_COUNT;
    float length_mm[RS3_LEG_COUNT], theta[RS3_LEG_COUNT], q[RS3_POSE_COUNT];
    for (uint8_t k = 0; k < RS3_LEG_COUNT; k++) {
        length_mm[k] = min_mm[k] + (float)pot[k] * mm_per_count[k]; /* as hil.core.rig.pot_to_length_mm */
#if defined(RIG_RS3_KNEES)
        /* eq. (8) needs |M - N| <= L <= M + N (then eq. (1) gives L back): else no knee angle */
        if (!(length_mm[k] >= fabsf(RIG_RS3_CRANK_MM - RIG_RS3_COUPLER_MM) &&
              length_mm[k] <= RIG_RS3_CRANK_MM + RIG_RS3_COUPLER_MM)) {
            return;
        }
#endif
        if (!(length_mm[k] > 0.0f)) {
            return; /* the host's invalid input: pose NaN, the warm start kept */
        }
        theta[k] = nr_theta[k];
    }
    float err = rs3_nr_steps(length_mm, theta, nr_cold ? RIG_NR_INITIAL_ITERATIONS : RIG_NR_ITERATIONS, q);
    if (err == err) {
        pose_out(q, pose);
    }
    /* chain._nr_track_step: a result that nearly closes the loops is the next guess, so one
     * corrupt sample cannot drag the track into another assembly mode */
    if (err < RIG_NR_REUSE_LIMIT_MM) {
        for (uint8_t k = 0; k < RS3_LEG_COUNT; k++) {
            nr_theta[k] = wrap_rad(theta[k]);
        }
    }
    if (err < RIG_NR_TOL_MM) {
        nr_cold = false;
    }
}

#endif /* RIG_ONBOARD_KIND_RS3 */
