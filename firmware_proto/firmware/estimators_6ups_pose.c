#include "estimators_6ups_pose.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "rig_config.h"
#include "ups_angle.h"
#include "ups_math.h"

#if defined(RIG_ONBOARD_KIND_6UPS)

/* As estimators_6ups.c: every float operation is a library call on the AVR, so this is built for
 * size (unrolling buys little speed for many KiB of flash). */
#pragma GCC optimize("Os")

/* The host's limits: _RANK_LIMIT and _SECULAR_STEPS of hil/core/kinematics/_stewart_6ups_terms.py
 * (tests/firmware checks them). */
#define RANK_LIMIT 1e-10f
#define SECULAR_STEPS 12u
/* Newton on the secular equations (the host runs its 12 steps, which converge quadratically to
 * a fixed point) stops once a step was so small that the error it leaves, K step^2, is within
 * float resolution: no step that only confirms convergence. For the minimum K ~ 1e-3 on the
 * bench rig (a relative step of 1.2e-3 leaves 1.6e-9), so 2e-3 keeps 25x margin below 1e-7
 * and one step from the first-order start settles most samples; the rarely run second branch,
 * nearer its bracket's ends, keeps a tighter test. */
#define SECULAR_QUAD_TOL 2e-3f
#define SECULAR_QUAD_TOL_SECOND 3e-4f

const float ups_base_mm[UPS_LEG_COUNT][3] = RIG_UPS_BASE_JOINTS_MM;
const float ups_plat_mm[UPS_LEG_COUNT][3] = RIG_UPS_PLATFORM_JOINTS_MM;
static const float leg_frame[UPS_LEG_COUNT][9] = RIG_UPS_LEG_FRAMES;
static const float limit_mm2[UPS_LEG_COUNT][2] = RIG_UPS_LENGTH_LIMITS_MM2;

static uint8_t frame_kinds[UPS_LEG_COUNT][3]; /* leg_frame[k] row i, entry j: bits 2j, 2j + 1 */
static uint8_t flat_p, flat_b;                /* bit k: p_k (b_k) has z = 0 */
static bool geometry_ready;

/* frame_kinds, flat_p, flat_b from the generated tables (once) */
static void prepare_geometry(void)
{
    for (uint8_t k = 0; k < UPS_LEG_COUNT; k++) {
        for (uint8_t i = 0; i < 3u; i++) {
            uint8_t row = 0;
            for (uint8_t j = 0; j < 3u; j++) {
                row |= (uint8_t)(kind_of(leg_frame[k][3u * i + j]) << (2u * j));
            }
            frame_kinds[k][i] = row;
        }
        if (ups_plat_mm[k][2] == 0.0f) {
            flat_p |= (uint8_t)(1u << k);
        }
        if (ups_base_mm[k][2] == 0.0f) {
            flat_b |= (uint8_t)(1u << k);
        }
    }
    geometry_ready = true;
}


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
        const float *p = ups_plat_mm[k], *b = ups_base_mm[k];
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
        float d0 = t[0] + c * qv[k][0] - s * qv[k][1] - ups_base_mm[k][0];
        float d1 = t[1] + s * qv[k][0] + c * qv[k][1] - ups_base_mm[k][1];
        float d2 = flat_b & (1u << k) ? t[2] + qv[k][2] : t[2] + qv[k][2] - ups_base_mm[k][2];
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

/* After eliminating t: f(w) = w^T Hr w - 2 g^T w (+ const), Hr = H - K^T S^-1 K, g = yw - K^T S^-1 y,
 * and t = S^-1 (y - K w), with S = L D L^T (L unit lower triangular): the quadratic forms are
 * (L^-1 K)^T D^-1 (L^-1 K), and so on, from the forward substitutions wA = L^-1 KA, wB, wy. */
typedef struct {
    float h00, h01, h11, g0, g1;
    float l10, l20, l21, inv_d[3];
    float wA[3], wB[3], wy[3];
    float h_scale; /* trace of H before the elimination: the scale "the yaw does not enter" is judged on */
} yaw_problem_t;

static void forward(const yaw_problem_t *yp, const float v[3], float w[3])
{
    w[0] = v[0];
    w[1] = v[1] - yp->l10 * w[0];
    w[2] = v[2] - yp->l20 * w[0] - yp->l21 * w[1];
}

static bool eliminate_t(const normal_eq_t *ne, uint8_t n_legs, yaw_problem_t *yp)
{
    const float n = (float)n_legs, *rr = ne->rr;
    const float S[6] = {n - rr[0], -rr[1], -rr[2], n - rr[3], -rr[4], n - rr[5]};
    /* S is a sum of projections, positive definite unless the leg lines leave a translation
     * free: LDL^T without pivoting, three divisions, about 20 products fewer than the
     * adjugate's solve of three right-hand sides */
    float d0 = S[0];
    float i0 = 1.0f / d0;
    float l10 = S[1] * i0, l20 = S[2] * i0;
    float d1 = S[3] - l10 * S[1];
    float e = S[4] - l20 * S[1];
    float i1 = 1.0f / d1;
    float l21 = e * i1;
    float d2 = S[5] - l20 * S[2] - l21 * e;
    /* det S = d0 d1 d2; det / (tr S / 3)^3 -> 0 when every leg line is parallel (a NaN fails) */
    float tr3 = (S[0] + S[3] + S[5]) * (1.0f / 3.0f);
    if (!(d0 > 0.0f && d1 > 0.0f && d0 * d1 * d2 > RANK_LIMIT * tr3 * tr3 * tr3)) {
        return false;
    }
    yp->l10 = l10;
    yp->l20 = l20;
    yp->l21 = l21;
    yp->inv_d[0] = i0;
    yp->inv_d[1] = i1;
    yp->inv_d[2] = 1.0f / d2;
    forward(yp, ne->KA, yp->wA);
    forward(yp, ne->KB, yp->wB);
    forward(yp, ne->y, yp->wy);
    float uA[3], uB[3]; /* D^-1 wA, D^-1 wB */
    for (uint8_t i = 0; i < 3u; i++) {
        uA[i] = yp->wA[i] * yp->inv_d[i];
        uB[i] = yp->wB[i] * yp->inv_d[i];
    }
    yp->h_scale = ne->H[0] + ne->H[2];
    yp->h00 = ne->H[0] - dot3(uA, yp->wA);
    yp->h01 = ne->H[1] - dot3(uA, yp->wB);
    yp->h11 = ne->H[2] - dot3(uB, yp->wB);
    yp->g0 = ne->yw[0] - dot3(uA, yp->wy);
    yp->g1 = ne->yw[1] - dot3(uB, yp->wy);
    return true;
}

/* t = L^-T D^-1 L^-1 (y - K w) */
static void translation(const yaw_problem_t *yp, float c, float s, float t[3])
{
    float u[3];
    for (uint8_t i = 0; i < 3u; i++) {
        u[i] = (yp->wy[i] - yp->wA[i] * c - yp->wB[i] * s) * yp->inv_d[i];
    }
    t[2] = u[2];
    t[1] = u[1] - yp->l21 * t[2];
    t[0] = u[0] - yp->l10 * t[1] - yp->l20 * t[2];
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
        tilt(trig, ups_plat_mm[k], flat_p & (1u << k), leg_q[k]);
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
        add_leg(&leg_terms, r, leg_q[k], ups_base_mm[k], flat_b & (1u << k));
    }
    assemble(&leg_terms, trig, &normal_eq);
    yaw_problem_t *yp = &yaw_problem;
    float w[2], wm[2];
    bool second;
    if (!eliminate_t(&normal_eq, leg_sums.n_legs, yp) || !minimise_on_circle(yp, w, &second, wm)) {
        return false;
    }
    float t[3];
    translation(yp, w[0], w[1], t);
    bool ok1 = reachable(leg_q, t, w[0], w[1]);
    if (second) {
        /* Two branches: one the actuators cannot reach is no fit; two that fit within
         * ambiguity_mm^2 per leg are told apart by the yaw nearest the guess. */
        float tm[3];
        translation(yp, wm[0], wm[1], tm);
        bool ok2 = reachable(leg_q, tm, wm[0], wm[1]);
        bool ambiguous = ok1 == ok2 && fit(yp, wm[0], wm[1]) - fit(yp, w[0], w[1]) <=
                                           (float)leg_sums.n_legs * RIG_UPS_AMBIGUITY_MM * RIG_UPS_AMBIGUITY_MM;
        float sg, cg;
        sin_cos(wrap_rad(yaw_guess_rad), &sg, &cg);
        if ((ok2 && !ok1) || (ambiguous && wm[0] * cg + wm[1] * sg > w[0] * cg + w[1] * sg)) {
            /* the chosen branch's translation and reach are already known */
            w[0] = wm[0];
            w[1] = wm[1];
            memcpy(t, tm, sizeof t);
            ok1 = ok2;
        }
    }
    pose[0] = t[0];
    pose[1] = t[1];
    pose[2] = t[2];
    pose[3] = wrap_rad(roll);
    pose[4] = wrap_rad(pitch);
    pose[5] = ups_angle(w[1], w[0]); /* w is a unit vector */
    *reach = ok1;
    return true;
}

#endif /* RIG_ONBOARD_KIND_6UPS */
