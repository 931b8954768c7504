#include "estimators_6ups.h"

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "filters.h"
#include "onboard.h"
#include "rig_config.h"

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
#define PI_F 3.14159265358979f
#define TWO_PI_F 6.28318530717959f
/* The host's limits: _RANK_LIMIT, _PIVOT_LIMIT and _SECULAR_STEPS of
 * hil/core/kinematics/_stewart_6ups_terms.py, observe.MIN_SINE (tests/firmware checks them). */
#define RANK_LIMIT 1e-10f
#define PIVOT_LIMIT 1e-10f
#define SECULAR_STEPS 12u
#define MIN_SINE 1e-6f
#define TINY FLT_MIN /* the host's 1e-300 floor, in float */
/* Newton on the secular equations (the host runs its 12 steps, which converge quadratically to
 * a fixed point) stops once a step was so small that the error it leaves, K step^2, is within
 * float resolution: no step that only confirms convergence. For the minimum K ~ 1e-3 on the
 * bench rig (a relative step of 1.2e-3 leaves 1.6e-9), so 2e-3 keeps 25x margin below 1e-7
 * and one step from the first-order start settles most samples; the rarely run second branch,
 * nearer its bracket's ends, keeps a tighter test. */
#define SECULAR_QUAD_TOL 2e-3f
#define SECULAR_QUAD_TOL_SECOND 3e-4f

static const uint8_t body_imu[UPS_BODY_COUNT] = RIG_UPS_BODY_IMU;
static const int8_t accel_axes[UPS_BODY_COUNT][3][2] = RIG_UPS_ACCEL_AXES;
static const int8_t gyro_axes[UPS_BODY_COUNT][3][2] = RIG_UPS_GYRO_AXES;
static const float gyro_lsb_dps[UPS_BODY_COUNT] = RIG_UPS_GYRO_LSB_DPS;
static const float accel_min_counts2[UPS_BODY_COUNT] = RIG_UPS_ACCEL_MIN_COUNTS2;
/* per leg: up_x, up_y, up_z in the U frame, 1 / rho, beta, cos beta, sin beta, side */
static const float leg_obs[UPS_LEG_COUNT][8] = RIG_UPS_LEG_OBSERVATION;
static const float leg_frame[UPS_LEG_COUNT][9] = RIG_UPS_LEG_FRAMES;
static const float base_mm[UPS_LEG_COUNT][3] = RIG_UPS_BASE_JOINTS_MM;
static const float plat_mm[UPS_LEG_COUNT][3] = RIG_UPS_PLATFORM_JOINTS_MM;
static const float limit_mm2[UPS_LEG_COUNT][2] = RIG_UPS_LENGTH_LIMITS_MM2;
static const float complementary_tau[UPS_ANGLE_COUNT] = RIG_COMPLEMENTARY_TAU;
static const float kalman_q_angle[UPS_ANGLE_COUNT] = RIG_KALMAN_Q_ANGLE;
static const float kalman_q_bias[UPS_ANGLE_COUNT] = RIG_KALMAN_Q_BIAS;
static const float kalman_r[UPS_ANGLE_COUNT] = RIG_KALMAN_R;

static inline float max_f(float a, float b) { return a > b ? a : b; } /* b when a is NaN */
static inline float min_f(float a, float b) { return a < b ? a : b; }

static float wrap_rad(float angle_rad)
{
    /* [-pi, pi), as hil.core.kinematics.interface.wrap_angle; the angles here lie within a turn or two */
    while (angle_rad >= PI_F) {
        angle_rad -= TWO_PI_F;
    }
    while (angle_rad < -PI_F) {
        angle_rad += TWO_PI_F;
    }
    return angle_rad;
}

/* sin and cos of an angle in [-pi, pi) with one library call: the one of the two that is the
 * smaller in magnitude (|.| <= 0.71) is computed, the other is sqrt(1 - it^2) with its sign,
 * which loses no precision there; a sinf costs about eight square roots on the AVR. */
static void sin_cos(float x, float *s, float *c)
{
    float ax = fabsf(x);
    if (ax <= 0.785398163f || ax >= 2.35619449f) {
        *s = sinf(x);
        float root = sqrtf(max_f(1.0f - *s * *s, 0.0f));
        *c = ax > 1.57079633f ? -root : root;
    } else {
        *c = cosf(x);
        float root = sqrtf(max_f(1.0f - *c * *c, 0.0f));
        *s = x < 0.0f ? -root : root;
    }
}

/* out = M raw for a signed axis permutation M ((axis, sign) per row) */
static void mapped(const int8_t axes[3][2], const int16_t raw[3], float out[3])
{
    for (uint8_t i = 0; i < 3u; i++) {
        float v = (float)raw[axes[i][0]];
        out[i] = axes[i][1] < 0 ? -v : v;
    }
}

/* The generated constants by kind, classified once: on the AVR a product with 0 or +-1 is a float
 * call like any other, a two-bit test is nothing (a U joint's frames and its "up" have several) */
#define K_ZERO 0u
#define K_PLUS 1u
#define K_MINUS 2u
#define K_ANY 3u

static uint16_t obs_kinds[UPS_LEG_COUNT];       /* leg_obs[k][i]: bits 2i, 2i + 1 */
static uint8_t frame_kinds[UPS_LEG_COUNT][3];   /* leg_frame[k] row i, entry j: bits 2j, 2j + 1 */
static uint8_t flat_p, flat_b;                  /* bit k: p_k (b_k) has z = 0 */
static bool geometry_ready;

static uint8_t kind_of(float v) { return v == 0.0f ? K_ZERO : v == 1.0f ? K_PLUS : v == -1.0f ? K_MINUS : K_ANY; }

/* k x for a constant k of kind `kind` (its low two bits) */
static inline __attribute__((always_inline)) float kterm(uint8_t kind, float k, float x)
{
    switch (kind & 3u) {
    case K_ZERO:
        return 0.0f;
    case K_PLUS:
        return x;
    case K_MINUS:
        return -x;
    default:
        return k * x;
    }
}

/* sum k_i v_i over the n constants of `kinds` (two bits each) that are not 0 */
static inline __attribute__((always_inline)) float kdot(uint8_t kinds, const float *k, const float *v, uint8_t n)
{
    float sum = 0.0f;
    bool any = false;
    for (uint8_t i = 0; i < n; i++, kinds = (uint8_t)(kinds >> 2)) {
        if (kinds & 3u) {
            float term = kterm(kinds, k[i], v[i]);
            sum = any ? sum + term : term;
            any = true;
        }
    }
    return sum;
}

static void prepare_geometry(void)
{
    for (uint8_t k = 0; k < UPS_LEG_COUNT; k++) {
        uint16_t kinds = 0;
        for (uint8_t i = 0; i < 8u; i++) {
            kinds |= (uint16_t)((uint16_t)kind_of(leg_obs[k][i]) << (2u * i));
        }
        obs_kinds[k] = kinds;
        for (uint8_t i = 0; i < 3u; i++) {
            uint8_t row = 0;
            for (uint8_t j = 0; j < 3u; j++) {
                row |= (uint8_t)(kind_of(leg_frame[k][3u * i + j]) << (2u * j));
            }
            frame_kinds[k][i] = row;
        }
        if (plat_mm[k][2] == 0.0f) {
            flat_p |= (uint8_t)(1u << k);
        }
        if (base_mm[k][2] == 0.0f) {
            flat_b |= (uint8_t)(1u << k);
        }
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
        float u1 = kterm((uint8_t)(kinds >> 14), o[7], acosf(ratio));
        angle_rad[0] = wrap_rad((kinds >> 8) & 3u ? o[4] + u1 : u1);
        /* sin u1, cos u1 from cos(u1 - beta) = ratio, sin(u1 - beta) = side sqrt(1 - ratio^2) */
        float sxz = horizontal ? sqrtf(xz) : 0.0f;
        float root = horizontal ? min_f(sxz * inv_n, 1.0f) : sqrtf(max_f(1.0f - ratio * ratio, 0.0f));
        float ss = kterm((uint8_t)(kinds >> 14), o[7], root);
        const float v_c[2] = {ratio, -ss}, v_s[2] = {ss, ratio};
        float cu1 = kdot((uint8_t)(kinds >> 10), &o[5], v_c, 2u), su1 = kdot((uint8_t)(kinds >> 10), &o[5], v_s, 2u);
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
                angle_rad[1] = atan2f(im, re);
                float inv = 1.0f / sxz;
                sc[2] = im * inv;
                sc[3] = re * inv;
            }
            return true;
        }
        /* u2 = atan2(wx, wz) - atan2(m_x, m_z), as one atan2 of (wz + i wx) conj(m_z + i m_x), wx = up_x */
        float re = wz * m[2] + kterm((uint8_t)kinds, o[0], m[0]), im = kterm((uint8_t)kinds, o[0], m[2]) - wz * m[0];
        float mag2 = re * re + im * im;
        if (mag2 > 0.0f) {
            angle_rad[1] = atan2f(im, re);
            float inv_mag = 1.0f / sqrtf(mag2);
            sc[2] = im * inv_mag;
            sc[3] = re * inv_mag;
        } /* else (re, im) = 0: u2 unobservable */
        return true;
    }
    float yz2 = yy + zz, n2 = xx + yz2;
    if (!(n2 >= accel_min_counts2[body])) {
        return false;
    }
    /* observe.platform_tilt: roll = atan2(m_y, m_z), pitch = atan2(-m_x, |(m_y, m_z)|) */
    float inv_norm = 1.0f / sqrtf(n2), yz = sqrtf(yz2);
    angle_rad[1] = atan2f(-m[0], yz);
    sc[2] = -m[0] * inv_norm;
    sc[3] = yz * inv_norm;
    if (sc[3] >= MIN_SINE) {
        angle_rad[0] = atan2f(m[1], m[2]);
        float inv_yz = 1.0f / yz;
        sc[0] = m[1] * inv_yz;
        sc[1] = m[2] * inv_yz;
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

/* --- orientation-based pose (Stewart6UPS.forward_orientation) ------------------------------- */

/* Per leg set, the sums of the constant terms of the normal equations: they are linear in
 * q_k = Q p_k, so Q times a constant sum (assemble). */
typedef struct {
    uint8_t mask; /* the leg set of the sums (0: none yet) */
    uint8_t n_legs;
    bool flat;            /* every p_k of the set in z = 0: the sums of p_k have z = 0 */
    float p[3], b[3], pp; /* sum p_k, sum b_k, sum |p_k|^2 */
    float bxp[3], byp[3]; /* sum b_kx p_k, sum b_ky p_k */
} leg_sums_t;

static leg_sums_t leg_sums;

static void prepare_sums(uint8_t leg_mask)
{
    memset(&leg_sums, 0, sizeof leg_sums);
    for (uint8_t k = 0; k < UPS_LEG_COUNT; k++) {
        if (!(leg_mask & (1u << k))) {
            continue;
        }
        leg_sums.n_legs++;
        const float *p = plat_mm[k], *b = base_mm[k];
        for (uint8_t i = 0; i < 3u; i++) {
            leg_sums.p[i] += p[i];
            leg_sums.b[i] += b[i];
            leg_sums.pp += p[i] * p[i];
            leg_sums.bxp[i] += b[0] * p[i];
            leg_sums.byp[i] += b[1] * p[i];
        }
    }
    leg_sums.mask = leg_mask;
    leg_sums.flat = (leg_mask & (uint8_t)~flat_p) == 0u;
}

/* out = Ry(pitch) Rx(roll) v, trig = (sin roll, cos roll, sin pitch, cos pitch): the rotation's
 * zero entry and a shared product leave 12 float operations of 15, 8 when v_z = 0 */
static void tilt(const float trig[4], const float v[3], bool flat, float out[3])
{
    float sr = trig[0], cr = trig[1], sp = trig[2], cp = trig[3];
    float w = flat ? sr * v[1] : sr * v[1] + cr * v[2];
    out[0] = cp * v[0] + sp * w;
    out[1] = flat ? cr * v[1] : cr * v[1] - sr * v[2];
    out[2] = cp * w - sp * v[0];
}

/* Every leg length of the pose (t, Rz(yaw) q_k) within the actuators' range (_reachable) */
static bool reachable(const float qv[UPS_LEG_COUNT][3], const float t[3], float c, float s)
{
    for (uint8_t k = 0; k < UPS_LEG_COUNT; k++) {
        float d0 = t[0] + c * qv[k][0] - s * qv[k][1] - base_mm[k][0];
        float d1 = t[1] + s * qv[k][0] + c * qv[k][1] - base_mm[k][1];
        float d2 = flat_b & (1u << k) ? t[2] + qv[k][2] : t[2] + qv[k][2] - base_mm[k][2];
        float dd = d0 * d0 + d1 * d1 + d2 * d2;
        if (!(limit_mm2[k][0] <= dd && dd <= limit_mm2[k][1])) {
            return false;
        }
    }
    return true;
}

/* _second_minimum: the other local minimum of f on the unit circle in H's eigenbasis, where
 * |g1|^(2/3) + |g2|^(2/3) < delta^(2/3) (inside the astroid); Newton on its secular equation
 * from nu = |g1|, bracketed by [nu0, nu_m]. */
static bool second_minimum(float ga, float gb, float delta, float *v1, float *v2)
{
    /* |g_i|^(2/3) < delta^(2/3) needs |g_i| < delta: most samples are settled without a cube root */
    if (!(fabsf(ga) < delta && fabsf(gb) < delta)) {
        return false;
    }
    float pa = cbrtf(ga * ga), pb = cbrtf(gb * gb);
    if (!(pa + pb < cbrtf(max_f(delta, 0.0f) * max_f(delta, 0.0f)))) {
        return false;
    }
    float nu_m = delta * pa / max_f(pa + pb, TINY);
    float nu0 = min_f(fabsf(ga), nu_m), nu = nu0;
    for (uint8_t i = 0; i < SECULAR_STEPS; i++) {
        /* reciprocals: a division costs three products */
        float ia = 1.0f / max_f(nu, TINY), ib = 1.0f / max_f(delta - nu, TINY);
        float t1 = ga * ia, t2 = gb * ib;
        float qn = t1 * t1 + t2 * t2;
        float dq = 2.0f * (t1 * t1 * ia - t2 * t2 * ib);
        float next = nu + 2.0f * qn * (sqrtf(qn) - 1.0f) / max_f(dq, TINY);
        next = max_f(min_f(next, nu_m), nu0);
        bool done = fabsf(next - nu) <= SECULAR_QUAD_TOL_SECOND * next;
        nu = next;
        if (done) {
            break;
        }
    }
    float w2 = max_f(min_f(gb / max_f(delta - nu, TINY), 1.0f), -1.0f);
    float root = sqrtf(max_f(1.0f - w2 * w2, 0.0f));
    *v1 = -copysignf(root, ga);
    *v2 = w2;
    return true;
}

static void sym_mul(const float m[6], const float v[3], float out[3])
{
    /* a symmetric 3x3 (00 01 02 11 12 22) times a 3-vector */
    out[0] = m[0] * v[0] + m[1] * v[1] + m[2] * v[2];
    out[1] = m[1] * v[0] + m[3] * v[1] + m[4] * v[2];
    out[2] = m[2] * v[0] + m[4] * v[1] + m[5] * v[2];
}

static float dot3(const float a[3], const float b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

/* The normal equations in (t, w), w = (cos yaw, sin yaw), of one sample: S = sum P,
 * K = sum P [A B] (its columns KA, KB), H = sum [A B]^T P [A B] (00 01 11), y = sum P h,
 * yw = sum [A B]^T P h, with P = I - r r^T, A = (qx, qy, 0), B = (-qy, qx, 0), h = b - (0, 0, qz).
 * (The host's sum h^T P h only shifts f by a constant: the fits are compared by differences.)
 * Kept in memory and reached through pointers: the AVR's float calls leave few registers, and
 * one function holding all these terms spends more time spilling them than computing. */
typedef struct {
    float rr[6]; /* sum r r^T: S = n I - rr */
    float KA[3], KB[3], H[3], y[3], yw[2];
} normal_eq_t;

/* The per-leg sums of the terms that involve r (with P v = v - r (r . v)); the rest of the
 * normal equations is sum A, sum B, sum h, sum |A|^2, sum A . h, sum B . h, which A . B = 0,
 * |B| = |A| and q_k = Q p_k make constants of the leg set times Q (leg_sums, assemble). */
typedef struct {
    float rr[6];
    float rA[3], rB[3], rh[3]; /* sum r (r . A), sum r (r . B), sum r (r . h) */
    float AA, AB, BB, Ah, Bh;  /* sum (r . A)^2, (r . A)(r . B), (r . B)^2, (r . A)(r . h), (r . B)(r . h) */
    float qz2;                 /* sum qz^2: sum |A|^2 = sum |p|^2 - sum qz^2 */
} leg_terms_t;

static void add_leg(leg_terms_t *s, const float r[3], const float q[3], const float b[3], bool flat_base)
{
    float a = r[0] * q[0] + r[1] * q[1];                    /* r . A */
    float c = r[1] * q[0] - r[0] * q[1];                    /* r . B */
    float rb = r[0] * b[0] + r[1] * b[1];
    float h = (flat_base ? rb : rb + r[2] * b[2]) - r[2] * q[2]; /* r . h */
    s->rr[0] += r[0] * r[0];
    s->rr[1] += r[0] * r[1];
    s->rr[2] += r[0] * r[2];
    s->rr[3] += r[1] * r[1];
    s->rr[4] += r[1] * r[2];
    s->rr[5] += r[2] * r[2];
    for (uint8_t i = 0; i < 3u; i++) {
        s->rA[i] += r[i] * a;
        s->rB[i] += r[i] * c;
        s->rh[i] += r[i] * h;
    }
    s->AA += a * a;
    s->AB += a * c;
    s->BB += c * c;
    s->Ah += a * h;
    s->Bh += c * h;
    s->qz2 += q[2] * q[2];
}

static void assemble(const leg_terms_t *s, const float trig[4], normal_eq_t *ne)
{
    float q[3], qbx[3], qby[3]; /* sum q_k, Q sum b_kx p_k, Q sum b_ky p_k */
    tilt(trig, leg_sums.p, leg_sums.flat, q);
    tilt(trig, leg_sums.bxp, leg_sums.flat, qbx);
    tilt(trig, leg_sums.byp, leg_sums.flat, qby);
    memcpy(ne->rr, s->rr, sizeof ne->rr);
    ne->KA[0] = q[0] - s->rA[0];
    ne->KA[1] = q[1] - s->rA[1];
    ne->KA[2] = -s->rA[2];
    ne->KB[0] = -q[1] - s->rB[0];
    ne->KB[1] = q[0] - s->rB[1];
    ne->KB[2] = -s->rB[2];
    ne->y[0] = leg_sums.b[0] - s->rh[0];
    ne->y[1] = leg_sums.b[1] - s->rh[1];
    ne->y[2] = leg_sums.b[2] - q[2] - s->rh[2];
    float AA = leg_sums.pp - s->qz2;
    ne->H[0] = AA - s->AA;
    ne->H[1] = -s->AB;
    ne->H[2] = AA - s->BB;
    ne->yw[0] = qbx[0] + qby[1] - s->Ah; /* sum A . h = sum b_x q_x + b_y q_y */
    ne->yw[1] = qby[0] - qbx[1] - s->Bh; /* sum B . h = sum b_y q_x - b_x q_y */
}

/* After eliminating t: f(w) = w^T Hr w - 2 g^T w (+ const), and t = (z - X w) / det with
 * X = det S^-1 K, z = det S^-1 y (S^-1 by its adjugate). */
typedef struct {
    float h00, h01, h11, g0, g1;
    float XA[3], XB[3], z[3];
    float inv_det;
    float h_scale; /* trace of H before the elimination: the scale "the yaw does not enter" is judged on */
} yaw_problem_t;

static bool eliminate_t(const normal_eq_t *ne, uint8_t n_legs, yaw_problem_t *yp)
{
    const float n = (float)n_legs, *rr = ne->rr;
    const float S[6] = {n - rr[0], -rr[1], -rr[2], n - rr[3], -rr[4], n - rr[5]};
    /* det / (tr S / 3)^3 -> 0 when every leg line is parallel */
    const float adj[6] = {S[3] * S[5] - S[4] * S[4], S[2] * S[4] - S[1] * S[5], S[1] * S[4] - S[2] * S[3],
                          S[0] * S[5] - S[2] * S[2], S[1] * S[2] - S[0] * S[4], S[0] * S[3] - S[1] * S[1]};
    float det = S[0] * adj[0] + S[1] * adj[1] + S[2] * adj[2];
    float tr3 = (S[0] + S[3] + S[5]) * (1.0f / 3.0f);
    if (!(det > RANK_LIMIT * tr3 * tr3 * tr3)) {
        return false;
    }
    sym_mul(adj, ne->KA, yp->XA);
    sym_mul(adj, ne->KB, yp->XB);
    sym_mul(adj, ne->y, yp->z);
    float inv_det = 1.0f / det;
    yp->inv_det = inv_det;
    yp->h_scale = ne->H[0] + ne->H[2];
    yp->h00 = ne->H[0] - dot3(ne->KA, yp->XA) * inv_det;
    yp->h01 = ne->H[1] - dot3(ne->KA, yp->XB) * inv_det;
    yp->h11 = ne->H[2] - dot3(ne->KB, yp->XB) * inv_det;
    yp->g0 = ne->yw[0] - dot3(ne->KA, yp->z) * inv_det;
    yp->g1 = ne->yw[1] - dot3(ne->KB, yp->z) * inv_det;
    return true;
}

static void translation(const yaw_problem_t *yp, float c, float s, float t[3])
{
    for (uint8_t i = 0; i < 3u; i++) {
        t[i] = (yp->z[i] - yp->XA[i] * c - yp->XB[i] * s) * yp->inv_det;
    }
}

static float fit(const yaw_problem_t *yp, float c, float s)
{
    return yp->h00 * c * c + 2.0f * yp->h01 * c * s + yp->h11 * s * s - 2.0f * (yp->g0 * c + yp->g1 * s);
}

/* (cos b, sin b) of b = atan2(s2, c2) / 2 in (-pi/2, pi/2] from (c2, s2) = rad (cos 2b, sin 2b),
 * by the half-angle formulas (the one of the two away from 0 by a root, the other from
 * sin 2b = 2 sin b cos b): no atan2f, cosf, sinf (~400 us on the AVR) */
static void half_angle(float c2, float s2, float rad, float *cb, float *sb)
{
    if (!(rad > 0.0f)) {
        *cb = 1.0f; /* atan2(0, 0) = 0 */
        *sb = 0.0f;
        return;
    }
    float inv = 1.0f / rad;
    float c = c2 * inv, s = s2 * inv;
    if (c >= 0.0f) {
        *cb = sqrtf(0.5f * (1.0f + c));
        *sb = 0.5f * s / *cb;
    } else {
        *sb = copysignf(sqrtf(0.5f * (1.0f - c)), s); /* atan2(+-0, c < 0) = +-pi */
        *cb = 0.5f * s / *sb;
    }
}

/* The minimum of f on |w| = 1. In Hr's eigenbasis (e2 = (cos b, sin b) the largest eigenvalue's)
 * it has w_i = g_i / (h_i - lambda); mu = h1 - lambda >= 0 is the root of 1/|w(mu)| = 1, a concave
 * increasing function: Newton from mu_lo <= mu* climbs monotonically. With the second branch
 * (second_minimum) when there is one; false when the yaw does not enter. */
static bool minimise_on_circle(const yaw_problem_t *yp, float w[2], bool *second, float wm[2])
{
    float mean = 0.5f * (yp->h00 + yp->h11), half = 0.5f * (yp->h00 - yp->h11);
    float rad = sqrtf(half * half + yp->h01 * yp->h01);
    *second = false;
    if (!(2.0f * rad + max_f(mean - rad, 0.0f) > 1e-9f * yp->h_scale)) {
        return false;
    }
    float cb, sb;
    half_angle(half, yp->h01, rad, &cb, &sb);
    float ga = -sb * yp->g0 + cb * yp->g1, gb = cb * yp->g0 + sb * yp->g1;
    float delta = 2.0f * rad;
    float mu_lo = max_f(max_f(fabsf(ga), fabsf(gb) - delta), TINY);
    /* Start at |g| - delta gb^2 / |g|^2, the root to first order in delta / |g|: a start above
     * the root is no harm (Newton on a concave function lands below it, then climbs), and each
     * Newton step saved is three divisions and a root */
    float g2 = ga * ga + gb * gb;
    float mu = g2 > 0.0f ? max_f(sqrtf(g2) - delta * gb * gb / g2, mu_lo) : mu_lo;
    for (uint8_t i = 0; i < SECULAR_STEPS; i++) {
        float i1 = 1.0f / mu, i2 = 1.0f / (mu + delta);
        float t1 = ga * i1, t2 = gb * i2;
        float qn = t1 * t1 + t2 * t2;
        float dq = 2.0f * (t1 * t1 * i1 + t2 * t2 * i2);
        float next = max_f(mu + 2.0f * qn * (sqrtf(qn) - 1.0f) / max_f(dq, TINY), mu_lo);
        /* converged to single precision: the host's later steps move mu by less than float resolves */
        bool done = fabsf(next - mu) <= SECULAR_QUAD_TOL * next;
        mu = next;
        if (done) {
            break;
        }
    }
    float w2 = max_f(min_f(gb / (mu + delta), 1.0f), -1.0f);
    float wa = copysignf(sqrtf(max_f(1.0f - w2 * w2, 0.0f)), ga);
    w[0] = -sb * wa + cb * w2;
    w[1] = cb * wa + sb * w2;
    float v1, v2;
    if (second_minimum(ga, gb, delta, &v1, &v2)) {
        *second = true;
        wm[0] = -sb * v1 + cb * v2;
        wm[1] = cb * v1 + sb * v2;
    }
    return true;
}

static leg_terms_t leg_terms;
static normal_eq_t normal_eq;
static yaw_problem_t yaw_problem;
static float leg_q[UPS_LEG_COUNT][3]; /* q_k = Ry(pitch) Rx(roll) p_k of the current sample */

bool ups_orientation_pose(const float angle_rad[UPS_ANGLE_COUNT], const float sc[UPS_BODY_COUNT][4], uint8_t leg_mask,
                          float yaw_guess_rad, float pose[UPS_POSE_COUNT], bool *reach)
{
    float roll = angle_rad[12], pitch = angle_rad[13];
    if (roll != roll || pitch != pitch) {
        return false;
    }
    if (!geometry_ready) {
        prepare_geometry();
    }
    if (leg_sums.mask != leg_mask) {
        prepare_sums(leg_mask);
    }
    float trig[4]; /* sin roll, cos roll, sin pitch, cos pitch */
    if (sc != NULL) {
        memcpy(trig, sc[UPS_LEG_COUNT], sizeof trig);
    } else {
        sin_cos(roll, &trig[0], &trig[1]);
        sin_cos(pitch, &trig[2], &trig[3]);
    }
    /* R p_k = Rz(yaw) q_k */
    for (uint8_t k = 0; k < UPS_LEG_COUNT; k++) {
        tilt(trig, plat_mm[k], flat_p & (1u << k), leg_q[k]);
    }
    memset(&leg_terms, 0, sizeof leg_terms);
    for (uint8_t k = 0; k < UPS_LEG_COUNT; k++) {
        if (!(leg_mask & (1u << k))) {
            continue;
        }
        float u1 = angle_rad[2 * k], u2 = angle_rad[2 * k + 1];
        if (u1 != u1 || u2 != u2) {
            return false;
        }
        float c1, s1, c2, s2;
        if (sc != NULL) {
            s1 = sc[k][0];
            c1 = sc[k][1];
            s2 = sc[k][2];
            c2 = sc[k][3];
        } else {
            sin_cos(u1, &s1, &c1);
            sin_cos(u2, &s2, &c2);
        }
        /* the measured leg line's direction r_k = R0_k (cos u1 cos u2, sin u1 cos u2, -sin u2) */
        const float l[3] = {c1 * c2, s1 * c2, -s2};
        const float *f = leg_frame[k];
        const uint8_t *fk = frame_kinds[k];
        const float r[3] = {kdot(fk[0], &f[0], l, 3u), kdot(fk[1], &f[3], l, 3u), kdot(fk[2], &f[6], l, 3u)};
        add_leg(&leg_terms, r, leg_q[k], base_mm[k], flat_b & (1u << k));
    }
    assemble(&leg_terms, trig, &normal_eq);
    yaw_problem_t *yp = &yaw_problem;
    float w[2], wm[2];
    bool second;
    if (!eliminate_t(&normal_eq, leg_sums.n_legs, yp) || !minimise_on_circle(yp, w, &second, wm)) {
        return false;
    }
    float t[3];
    if (second) {
        /* Two branches: one the actuators cannot reach is no fit; two that fit within
         * ambiguity_mm^2 per leg are told apart by the yaw nearest the guess. */
        float tm[3];
        translation(yp, w[0], w[1], t);
        translation(yp, wm[0], wm[1], tm);
        bool ok1 = reachable(leg_q, t, w[0], w[1]), ok2 = reachable(leg_q, tm, wm[0], wm[1]);
        bool ambiguous = ok1 == ok2 && fit(yp, wm[0], wm[1]) - fit(yp, w[0], w[1]) <=
                                           (float)leg_sums.n_legs * RIG_UPS_AMBIGUITY_MM * RIG_UPS_AMBIGUITY_MM;
        float sg, cg;
        sin_cos(wrap_rad(yaw_guess_rad), &sg, &cg);
        if ((ok2 && !ok1) || (ambiguous && wm[0] * cg + wm[1] * sg > w[0] * cg + w[1] * sg)) {
            w[0] = wm[0];
            w[1] = wm[1];
        }
    }
    translation(yp, w[0], w[1], t);
    pose[0] = t[0];
    pose[1] = t[1];
    pose[2] = t[2];
    pose[3] = wrap_rad(roll);
    pose[4] = wrap_rad(pitch);
    pose[5] = atan2f(w[1], w[0]);
    *reach = reachable(leg_q, t, w[0], w[1]);
    return true;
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
            const float *p = plat_mm[k];
            float r0 = R0 * p[0] + R1 * p[1] + R2 * p[2];
            float r1 = R3 * p[0] + R4 * p[1] + R5 * p[2];
            float r2 = R6 * p[0] + R7 * p[1] + R8 * p[2];
            float d0 = q[0] + r0 - base_mm[k][0], d1 = q[1] + r1 - base_mm[k][1], d2 = q[2] + r2 - base_mm[k][2];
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
