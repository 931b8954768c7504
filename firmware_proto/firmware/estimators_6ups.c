#include "estimators_6ups.h"

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "estimators_6ups_pose.h"
#include "filters.h"
#include "onboard.h"
#include "rig_config.h"
#include "ups_angle.h"
#include "ups_math.h"

#if defined(RIG_ONBOARD_KIND_6UPS)

/* Every float operation is a library call on the AVR, so unrolling the six-leg loops (what -O2
 * does with their constant trip counts and tables) buys little speed for ~20 KiB of flash:
 * this module is optimised for size. */
#pragma GCC optimize("Os")

#if RIG_ONBOARD_ANGLE_COUNT != UPS_ANGLE_COUNT || RIG_ONBOARD_POSE_COUNT != UPS_POSE_COUNT || \
    RIG_ACTUATOR_COUNT != UPS_LEG_COUNT
#error "rig_config.h does not describe a 6-UPS"
#endif

#define RAD_TO_DEG 57.29577951308232f
#define DEG_TO_RAD 0.017453292519943295f
/* The host's limits: _PIVOT_LIMIT of hil/core/kinematics/_stewart_6ups_terms.py, observe.MIN_SINE
 * (tests/firmware checks them; the pose's are in estimators_6ups_pose.c). */
#define PIVOT_LIMIT 1e-10f
#define MIN_SINE 1e-6f

static const uint8_t body_imu[UPS_BODY_COUNT] = RIG_UPS_BODY_IMU;
static const int8_t accel_axes[UPS_BODY_COUNT][3][2] = RIG_UPS_ACCEL_AXES;
static const int8_t gyro_axes[UPS_BODY_COUNT][3][2] = RIG_UPS_GYRO_AXES;
static const float gyro_lsb_dps[UPS_BODY_COUNT] = RIG_UPS_GYRO_LSB_DPS;
static const float accel_min_counts2[UPS_BODY_COUNT] = RIG_UPS_ACCEL_MIN_COUNTS2;
/* per leg: up_x, up_y, up_z in the U frame, 1 / rho, beta, cos beta, sin beta, side */
static const float leg_obs[UPS_LEG_COUNT][8] = RIG_UPS_LEG_OBSERVATION;
static const float complementary_tau[UPS_ANGLE_COUNT] = RIG_COMPLEMENTARY_TAU;
static const float kalman_q_angle[UPS_ANGLE_COUNT] = RIG_KALMAN_Q_ANGLE;
static const float kalman_q_bias[UPS_ANGLE_COUNT] = RIG_KALMAN_Q_BIAS;
static const float kalman_r[UPS_ANGLE_COUNT] = RIG_KALMAN_R;

/* out = M raw for a signed axis permutation M ((axis, sign) per row) */
static void mapped(const int8_t axes[3][2], const int16_t raw[3], float out[3])
{
    for (uint8_t i = 0; i < 3u; i++) {
        float v = (float)raw[axes[i][0]];
        out[i] = axes[i][1] < 0 ? -v : v;
    }
}

static uint16_t obs_kinds[UPS_LEG_COUNT]; /* leg_obs[k][i]: bits 2i, 2i + 1 */
static bool geometry_ready;

/* obs_kinds from the generated table (once) */
static void prepare_geometry(void)
{
    for (uint8_t k = 0; k < UPS_LEG_COUNT; k++) {
        uint16_t kinds = 0;
        for (uint8_t i = 0; i < 8u; i++) {
            kinds |= (uint16_t)((uint16_t)kind_of(leg_obs[k][i]) << (2u * i));
        }
        obs_kinds[k] = kinds;
    }
    geometry_ready = true;
}

bool ups_accel_angles(uint8_t body, const int16_t accel_raw[3], float angle_rad[2], float sc[4])
{
    if (!geometry_ready) {
        prepare_geometry();
    }
    float m[3];
    mapped(accel_axes[body], accel_raw, m);
    float xx = m[0] * m[0], yy = m[1] * m[1], zz = m[2] * m[2];
    angle_rad[0] = angle_rad[1] = NAN;
    sc[0] = sc[1] = sc[2] = sc[3] = NAN;
    if (body < UPS_LEG_COUNT) {
        float xz = xx + zz, n2 = xz + yy;
        if (!(n2 >= accel_min_counts2[body])) {
            return false; /* the host's accel_invalid: below accel_min_g */
        }
        const float *o = leg_obs[body];
        uint16_t kinds = obs_kinds[body];
        /* up_x = 0 (a horizontal first axis, the usual U joint): rho = 1, 1 - ratio^2 = |m_xz|^2 / |m|^2
         * and (re, im) below = wz (m_z, -m_x), so u2's sine and cosine come with one root less */
        bool horizontal = (kinds & 3u) == K_ZERO;
        float inv_n = 1.0f / sqrtf(n2);
        /* observe.ujoint_angles: m_y = rho cos(u1 - beta), u1 on the half-turn holding u1 = 0 */
        float ratio = max_f(min_f(kterm((uint8_t)(kinds >> 6), o[3], m[1] * inv_n), 1.0f), -1.0f);
        /* sin u1, cos u1 from cos(u1 - beta) = ratio, sin(u1 - beta) = side sqrt(1 - ratio^2);
         * u1 = beta + side acos(ratio) is their angle, wrapped */
        float sxz = horizontal ? sqrtf(xz) : 0.0f;
        float root = horizontal ? min_f(sxz * inv_n, 1.0f) : sqrtf(max_f(1.0f - ratio * ratio, 0.0f));
        float ss = kterm((uint8_t)(kinds >> 14), o[7], root);
        const float v_c[2] = {ratio, -ss}, v_s[2] = {ss, ratio};
        float cu1 = kdot((uint8_t)(kinds >> 10), &o[5], v_c, 2u), su1 = kdot((uint8_t)(kinds >> 10), &o[5], v_s, 2u);
        angle_rad[0] = wrap_rad(ups_angle(su1, cu1));
        sc[0] = su1;
        sc[1] = cu1;
        const float v_w[2] = {-su1, cu1};
        float wz = kdot((uint8_t)(kinds >> 2), &o[1], v_w, 2u);
        if (!(xz >= MIN_SINE * MIN_SINE * n2)) {
            return true; /* the second axis is along gravity: u2 unobservable */
        }
        if (horizontal) {
            if (wz != 0.0f) {
                float re = wz > 0.0f ? m[2] : -m[2], im = wz > 0.0f ? -m[0] : m[0];
                float inv = 1.0f / sxz;
                sc[2] = im * inv;
                sc[3] = re * inv;
                angle_rad[1] = ups_angle(sc[2], sc[3]);
            }
            return true;
        }
        /* u2 = atan2(wx, wz) - atan2(m_x, m_z), as one atan2 of (wz + i wx) conj(m_z + i m_x), wx = up_x */
        float re = wz * m[2] + kterm((uint8_t)kinds, o[0], m[0]), im = kterm((uint8_t)kinds, o[0], m[2]) - wz * m[0];
        float mag2 = re * re + im * im;
        if (mag2 > 0.0f) {
            float inv_mag = 1.0f / sqrtf(mag2);
            sc[2] = im * inv_mag;
            sc[3] = re * inv_mag;
            angle_rad[1] = ups_angle(sc[2], sc[3]);
        } /* else (re, im) = 0: u2 unobservable */
        return true;
    }
    float yz2 = yy + zz, n2 = xx + yz2;
    if (!(n2 >= accel_min_counts2[body])) {
        return false;
    }
    /* observe.platform_tilt: roll = atan2(m_y, m_z), pitch = atan2(-m_x, |(m_y, m_z)|) */
    float inv_norm = 1.0f / sqrtf(n2), yz = sqrtf(yz2);
    sc[2] = -m[0] * inv_norm;
    sc[3] = yz * inv_norm;
    angle_rad[1] = ups_angle(sc[2], sc[3]);
    if (sc[3] >= MIN_SINE) {
        float inv_yz = 1.0f / yz;
        sc[0] = m[1] * inv_yz;
        sc[1] = m[2] * inv_yz;
        angle_rad[0] = ups_angle(sc[0], sc[1]);
    } /* else gimbal lock: roll unobservable */
    return true;
}

void ups_angle_rates(uint8_t body, const int16_t gyro_raw[3], const float sc[4], float rate_dps[2])
{
    float w[3];
    mapped(gyro_axes[body], gyro_raw, w);
    float lsb = gyro_lsb_dps[body];
    w[0] *= lsb;
    w[1] *= lsb;
    w[2] *= lsb;
    if (body < UPS_LEG_COUNT) {
        /* observe.ujoint_rates: omega = u1' (cos u2, 0, sin u2) + u2' (0, 1, 0) in the cross frame */
        rate_dps[0] = sc[3] * w[0] + sc[2] * w[2];
        rate_dps[1] = w[1];
        return;
    }
    /* observe.platform_rates: the Euler rates of Rz(yaw) Ry(pitch) Rx(roll) */
    float sr = sc[0], cr = sc[1], sp = sc[2], cp = sc[3];
    float yaw_rate = (sr * w[1] + cr * w[2]) / cp;
    rate_dps[0] = w[0] + sp * yaw_rate;
    rate_dps[1] = cr * w[1] - sr * w[2];
}

/* --- Newton-Raphson on the six lengths (Stewart6UPS.forward_nr_float) ------------------------ */

float ups_nr_steps(const float length_mm[UPS_LEG_COUNT], float q[UPS_POSE_COUNT], uint8_t iterations)
{
    const float scale = 1.0f / RIG_UPS_CHAR_MM;
    for (uint8_t step = 0;; step++) {
        /* _nr_system: F_k = (|d_k|^2 - L_k^2) / 2, gradient (d_k, ((R p_k) x d_k) . E),
         * E = [u_x, u_y, e_z], the angular columns times 1 / char_mm */
        float cr = cosf(q[3]), sr = sinf(q[3]), cp = cosf(q[4]), sp = sinf(q[4]), cy = cosf(q[5]), sy = sinf(q[5]);
        float R0 = cy * cp, R1 = cy * sp * sr - sy * cr, R2 = cy * sp * cr + sy * sr;
        float R3 = sy * cp, R4 = sy * sp * sr + cy * cr, R5 = sy * sp * cr - cy * sr;
        float R6 = -sp, R7 = cp * sr, R8 = cp * cr;
        float a[UPS_LEG_COUNT][UPS_LEG_COUNT + 1];
        float err = 0.0f;
        for (uint8_t k = 0; k < UPS_LEG_COUNT; k++) {
            const float *p = ups_plat_mm[k];
            float r0 = R0 * p[0] + R1 * p[1] + R2 * p[2];
            float r1 = R3 * p[0] + R4 * p[1] + R5 * p[2];
            float r2 = R6 * p[0] + R7 * p[1] + R8 * p[2];
            float d0 = q[0] + r0 - ups_base_mm[k][0], d1 = q[1] + r1 - ups_base_mm[k][1], d2 = q[2] + r2 - ups_base_mm[k][2];
            float m0 = r1 * d2 - r2 * d1, m1 = r2 * d0 - r0 * d2, m2 = r0 * d1 - r1 * d0;
            a[k][0] = d0;
            a[k][1] = d1;
            a[k][2] = d2;
            a[k][3] = (m0 * R0 + m1 * R3 + m2 * R6) * scale;
            a[k][4] = (m1 * cy - m0 * sy) * scale;
            a[k][5] = m2 * scale;
            float dd = d0 * d0 + d1 * d1 + d2 * d2;
            a[k][6] = 0.5f * (dd - length_mm[k] * length_mm[k]);
            float e = fabsf(sqrtf(dd) - length_mm[k]);
            if (!(e <= err)) {
                err = e; /* a NaN stays */
            }
        }
        if (step >= iterations || err != err) {
            return err;
        }
        /* _solve6: Gaussian elimination with partial pivoting */
        float pmin = INFINITY, pmax = 0.0f;
        for (uint8_t k = 0; k < UPS_LEG_COUNT; k++) {
            uint8_t best = k;
            for (uint8_t i = k + 1; i < UPS_LEG_COUNT; i++) {
                if (fabsf(a[i][k]) > fabsf(a[best][k])) {
                    best = i;
                }
            }
            if (best != k) {
                for (uint8_t j = k; j <= UPS_LEG_COUNT; j++) {
                    float tmp = a[k][j];
                    a[k][j] = a[best][j];
                    a[best][j] = tmp;
                }
            }
            float piv = fabsf(a[k][k]);
            pmin = min_f(pmin, piv);
            pmax = max_f(pmax, piv);
            float inv = 1.0f / a[k][k];
            for (uint8_t i = k + 1; i < UPS_LEG_COUNT; i++) {
                float m = a[i][k] * inv;
                for (uint8_t j = k + 1; j <= UPS_LEG_COUNT; j++) {
                    a[i][j] -= m * a[k][j];
                }
            }
        }
        if (!(pmin > PIVOT_LIMIT * pmax)) {
            return NAN; /* singular */
        }
        float x[UPS_LEG_COUNT];
        for (int8_t k = UPS_LEG_COUNT - 1; k >= 0; k--) {
            float sum = a[k][UPS_LEG_COUNT];
            for (uint8_t j = (uint8_t)(k + 1); j < UPS_LEG_COUNT; j++) {
                sum -= a[k][j] * x[j];
            }
            x[k] = sum / a[k][k];
        }
        q[0] -= x[0];
        q[1] -= x[1];
        q[2] -= x[2];
        q[3] = wrap_rad(q[3] - x[3] * scale);
        q[4] = wrap_rad(q[4] - x[4] * scale);
        q[5] = wrap_rad(q[5] - x[5] * scale);
    }
}

/* --- onboard.h ----------------------------------------------------------------------------- */

static orientation_filter_t filters[UPS_ANGLE_COUNT];
static float yaw_guess_rad;
static float nr_guess[UPS_POSE_COUNT];
static bool nr_cold;

void onboard_reset(void)
{
    static const float initial[UPS_POSE_COUNT] = RIG_NR_INITIAL_GUESS;
    for (uint8_t i = 0; i < UPS_ANGLE_COUNT; i++) {
        orientation_filter_reset(&filters[i]);
    }
    yaw_guess_rad = RIG_UPS_YAW_GUESS_RAD;
    for (uint8_t i = 0; i < UPS_POSE_COUNT; i++) {
        nr_guess[i] = initial[i];
    }
    nr_cold = true;
}

static void pose_out(const float q[UPS_POSE_COUNT], float pose[ONBOARD_POSE_COUNT])
{
    for (uint8_t i = 0; i < 3u; i++) {
        pose[i] = q[i];
        pose[3u + i] = q[3u + i] * RAD_TO_DEG;
    }
}

void onboard_orientation(work_filter_t filter, bool with_pose, const int16_t *imu, float dt_s,
                         float angle_deg[ONBOARD_ANGLE_COUNT], float pose[ONBOARD_POSE_COUNT])
{
    static float sc[UPS_BODY_COUNT][4]; /* the raw angles' sines and cosines */
    float angle_rad[UPS_ANGLE_COUNT]; /* the raw angles as computed (no degree round trip) */
    for (uint8_t j = 0; j < UPS_BODY_COUNT; j++) {
        const int16_t *raw = &imu[6u * body_imu[j]];
        float acc[2], rate[2] = {NAN, NAN};
        bool valid = ups_accel_angles(j, raw, acc, sc[j]);
        if (valid && filter != WORK_FILTER_RAW) {
            ups_angle_rates(j, raw + 3, sc[j], rate);
        }
        for (uint8_t i = 0; i < 2u; i++) {
            uint8_t col = (uint8_t)(2u * j + i);
            float a = acc[i] * RAD_TO_DEG;
            orientation_filter_t *f = &filters[col];
            if (filter == WORK_FILTER_RAW) {
                angle_deg[col] = a;
                angle_rad[col] = acc[i];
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
    float q[UPS_POSE_COUNT];
    if (filter != WORK_FILTER_RAW) {
        for (uint8_t c = 0; c < UPS_ANGLE_COUNT; c++) {
            angle_rad[c] = angle_deg[c] * DEG_TO_RAD;
        }
    }
    bool reach;
    /* raw angles: their sines and cosines are the observation's; filtered ones need their own */
    if (ups_orientation_pose(angle_rad, filter == WORK_FILTER_RAW ? sc : NULL, RIG_UPS_POSE_LEG_MASK, yaw_guess_rad, q,
                             &reach)) {
        pose_out(q, pose);
        if (reach) {
            /* the warm start: the last pose the actuators can reach (hil.core.estimation.streaming) */
            yaw_guess_rad = q[5];
        }
    }
}

void onboard_nr(const uint16_t *pot, float pose[ONBOARD_POSE_COUNT])
{
    static const float min_mm[UPS_LEG_COUNT] = RIG_ACTUATOR_MIN_LENGTH_MM;
    static const float mm_per_count[UPS_LEG_COUNT] = RIG_ACTUATOR_MM_PER_COUNT;
    float length_mm[UPS_LEG_COUNT], q[UPS_POSE_COUNT];
    for (uint8_t i = 0; i < UPS_LEG_COUNT; i++) {
        length_mm[i] = min_mm[i] + (float)pot[i] * mm_per_count[i]; /* as hil.core.rig.pot_to_length_mm */
        q[i] = nr_guess[i];
    }
    float err = ups_nr_steps(length_mm, q, nr_cold ? RIG_NR_INITIAL_ITERATIONS : RIG_NR_ITERATIONS);
    if (err == err) {
        pose_out(q, pose);
    }
    /* chain._nr_track_step: a result that nearly closes the loops is the next guess, so one
     * corrupt sample cannot drag the track into another assembly mode */
    if (err < RIG_NR_REUSE_LIMIT_MM) {
        for (uint8_t i = 0; i < UPS_POSE_COUNT; i++) {
            nr_guess[i] = q[i];
        }
    }
    if (err < RIG_NR_TOL_MM) {
        nr_cold = false;
    }
}

#endif /* RIG_ONBOARD_KIND_6UPS */
